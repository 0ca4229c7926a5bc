"""Where a failed episode failed, measured against the expert on the same seed.

"0 of 6" says nothing about what to fix. Each failed episode of an agent is put at the
first stage of the task where it parted from the scripted expert on the same scene
(same task, seed and variation), using what the runner records for every episode:

1. `gaze`: the first step's gaze is farther from the expert's first gaze than half the
   fovea side: the policy looked at the wrong place and everything downstream follows;
2. `reach`: it never switched to local action, or switched with its end effectors more
   than `reach_m` from where the expert's were when the expert switched;
3. `grasp`: the expert's gripper held an object and the agent's never did;
4. `task`: it got that far and still failed the task's success check.

A crashed episode is `crash`. Without a reference episode (no expert row) the stages
that compare to it are skipped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from daa.eval.metrics import EpisodeResult, episode_key
from daa.fovea import SIDE_FRAC

STAGES = ("crash", "gaze", "reach", "grasp", "task")
STAGE_TEXT = {
    "crash": "crashed",
    "gaze": "looked elsewhere at the first step",
    "reach": "did not reach the expert's switch point",
    "grasp": "reached but missed the grasp",
    "task": "held on but failed the task check",
}


@dataclass(frozen=True)
class StageSettings:
    """Thresholds of the stages."""

    width: int
    """Image width in pixels (gaze errors are reported in pixels)."""
    height: int
    """Image height in pixels."""
    side_frac: float = SIDE_FRAC
    """Fovea side as a fraction of the width: a gaze off by more than half of it misses."""
    reach_m: float = 0.03
    """End-effector distance (m) to the expert's switch point that still counts as reached."""


def gaze_error_px(r: EpisodeResult, ref: EpisodeResult, s: StageSettings) -> float | None:
    """Pixel distance between the first-step gazes of `r` and `ref` (None if either lacks it)."""
    a, b = r.extra.get("gaze0"), ref.extra.get("gaze0")
    if a is None or b is None or not np.all(np.isfinite(a + b)):
        return None
    d = (np.asarray(a) - np.asarray(b)) * (s.width, s.height)
    return float(np.hypot(*d))


def switch_distance_m(r: EpisodeResult, ref: EpisodeResult) -> float | None:
    """Distance of the farther arm at the agent's first local step from the same arm of the
    expert at the expert's (None if either never switched). The farther: an idle arm sits
    at home in both episodes, so the distance is the acting arm's (or the worse of two)."""
    a, b = r.extra.get("eef_at_local"), ref.extra.get("eef_at_local")
    if a is None or b is None:
        return None
    return float(np.max(np.linalg.norm(np.asarray(a) - np.asarray(b), axis=1)))


def episode_stage(r: EpisodeResult, ref: EpisodeResult | None, s: StageSettings) -> str | None:
    """The stage at which episode `r` failed (None when it succeeded)."""
    if r.success:
        return None
    if r.extra.get("error"):
        return "crash"
    if ref is not None:
        err = gaze_error_px(r, ref, s)
        if err is not None and err > s.side_frac * s.width / 2:
            return "gaze"
    if "local_at" not in r.extra:
        return "reach"
    if ref is not None:
        d = switch_distance_m(r, ref)
        if d is not None and d > s.reach_m:
            return "reach"
        if ref.extra.get("held") and not r.extra.get("held"):
            return "grasp"
    return "task"


def failure_stages(results: Sequence[EpisodeResult], s: StageSettings,
                   reference: str = "expert") -> dict[str, dict[str, dict]]:
    """agent -> task -> {stage: count, ..., gaze_error_px, switch_distance_mm} for every
    agent but the reference; the two means are over all the task's episodes that have them."""
    refs = {episode_key(r): r for r in results if r.agent == reference}
    out: dict[str, dict[str, dict]] = {}
    for r in results:
        if r.agent == reference:
            continue
        ref = refs.get(episode_key(r))
        row = out.setdefault(r.agent, {}).setdefault(r.task, {
            **dict.fromkeys(STAGES, 0), "episodes": 0, "_gaze": [], "_switch": []})
        row["episodes"] += 1
        stage = episode_stage(r, ref, s)
        if stage is not None:
            row[stage] += 1
        if ref is not None:
            if (g := gaze_error_px(r, ref, s)) is not None:
                row["_gaze"].append(g)
            if (d := switch_distance_m(r, ref)) is not None:
                row["_switch"].append(1000 * d)
    for tasks in out.values():
        for row in tasks.values():
            g, d = row.pop("_gaze"), row.pop("_switch")
            row["gaze_error_px"] = float(np.mean(g)) if g else None
            row["switch_distance_mm"] = float(np.mean(d)) if d else None
    return out


def stage_table(stages: dict[str, dict[str, dict]]) -> list[str]:
    """Markdown rows: per agent and task, the failures at each stage and the two means."""
    head = " | ".join(STAGE_TEXT[s] for s in STAGES)
    lines = [f"| agent | task | episodes | {head} | first-step gaze error vs expert | "
             "switch point distance vs expert |",
             "|---|---|---|" + "---|" * len(STAGES) + "---|---|"]
    for agent, tasks in stages.items():
        for task, row in tasks.items():
            g = "-" if row["gaze_error_px"] is None else f"{row['gaze_error_px']:.1f} px"
            d = "-" if row["switch_distance_mm"] is None else f"{row['switch_distance_mm']:.0f} mm"
            counts = " | ".join(str(row[s]) for s in STAGES)
            lines.append(f"| {agent} | {task} | {row['episodes']} | {counts} | {g} | {d} |")
    return lines
