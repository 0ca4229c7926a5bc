"""How a dataset's gaze behaves: fixation lengths and how far the gaze leads the hand.

Human eyes fixate the thing the hand is about to act on and get there first (Land and
Hayhoe's eye-hand latency); the scripted expert's gaze model imitates that with a fixed
lead. These measures tell a recorded person's gaze from the script's, per source:

- a *fixation* is a run of frames whose left gaze stays within `radius` of the fovea side
  of the run's first point (the controller's fixation-hold rule); a lost gaze ends one;
- the *lead* of a fixation is the time from its start until the acting hand's end
  effector enters the fovea around it (the window of the dual-action rule): how long the
  eyes were on the spot before the hand got there, negative when the hand was there
  first. Fixations the hand never reaches (looking at a goal, a glance) count nowhere;
  the share it does reach is reported beside the lead.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from daa.data.schema import ARMS, GAZE, STATE
from daa.fovea import SIDE_FRAC, end_effector_xy
from daa.geometry import inside_fovea


def fixations(left_xy: np.ndarray, radius: np.ndarray) -> list[tuple[int, int]]:
    """(first frame, length) of each fixation of a [T, 2] left gaze; `radius` (2,) in
    normalised units per axis."""
    out, start, anchor = [], None, None
    for t, xy in enumerate(np.asarray(left_xy, np.float64)):
        if not np.all(np.isfinite(xy)):
            if start is not None:
                out.append((start, t - start))
            start = anchor = None
            continue
        if anchor is None or np.any(np.abs(xy - anchor) > radius):
            if start is not None:
                out.append((start, t - start))
            start, anchor = t, xy
    if start is not None:
        out.append((start, len(left_xy) - start))
    return out


def hand_arrivals(fixes: list[tuple[int, int]], inside: np.ndarray, max_lag: int) -> list[int]:
    """For each fixation (first frame s) the hand reaches, the frames from s until a hand
    first enters the fovea around it (negative: the hand was there first, by that many
    frames). `inside` [F, T]: whether a hand is inside each fixation's fovea at each
    frame; a fixation the hand does not reach within `max_lag` frames counts nowhere."""
    out = []
    for (s, _), row in zip(fixes, inside, strict=True):
        if row[s]:
            e = s
            while e > 0 and row[e - 1]:
                e -= 1
            out.append(e - s)
            continue
        later = np.flatnonzero(row[s + 1 : s + 1 + max_lag])
        if later.size:
            out.append(int(later[0]) + 1)
    return out


@dataclass
class GazeBehaviour:
    """The gaze measures of one group of episodes (a source and task group)."""

    episodes: int = 0
    frames: int = 0
    lost: int = 0
    """Frames whose gaze is lost (NaN)."""
    fixation_frames: list[int] = field(default_factory=list)
    """The length (frames) of every fixation."""
    fixations_in_episodes: int = 0
    leads: list[float] = field(default_factory=list)
    """For each fixation a hand reached, how long (s) the eyes were there first."""


def source_of(meta) -> str:
    """`sim`, or `human (pointer)`-style with the episode's gaze source."""
    gaze = (meta.extra or {}).get("gaze_source")
    return f"{meta.source} ({gaze})" if gaze else meta.source


def gaze_behaviour(ds, episodes: list[int] | None = None, radius_frac: float = 0.25,
                   max_lead_s: float = 2.0) -> dict[tuple[str, str], GazeBehaviour]:
    """(source, task group) -> measures over the episodes of `ds` (a DaaDataset)."""
    cal, fps = ds.calibration, ds.schema.fps
    W, H = cal.left.width, cal.left.height
    side = SIDE_FRAC * np.array([1.0, W / H])
    out: dict[tuple[str, str], GazeBehaviour] = defaultdict(GazeBehaviour)
    for ep in range(ds.num_episodes) if episodes is None else episodes:
        meta = ds.episode_meta(ep)
        numeric = ds.numeric(ep)
        left = np.asarray(numeric[GAZE], np.float64)[:, :2]
        arm = (meta.extra or {}).get("arm")
        arms = (arm,) if arm in ARMS else ARMS
        hands = np.stack([end_effector_xy(s, cal, arms)[0] for s in numeric[STATE]])  # [T, H, 2]
        b = out[(source_of(meta), meta.task_group)]
        b.episodes += 1
        b.frames += len(left)
        b.lost += int(np.sum(~np.all(np.isfinite(left), axis=1)))
        fixes = fixations(left, radius_frac * side)
        b.fixation_frames += [n for _, n in fixes]
        b.fixations_in_episodes += len(fixes)
        if fixes:
            anchors = np.stack([left[f] for f, _ in fixes])  # [F, 2]
            inside = inside_fovea(hands[None], anchors[:, None, None, :], SIDE_FRAC, W / H)  # [F, T, H]
            arrivals = hand_arrivals(fixes, inside.any(-1), int(round(max_lead_s * fps)))
            b.leads += [a / fps for a in arrivals]
    return dict(out)


def format_gaze_table(stats: dict[tuple[str, str], GazeBehaviour], fps: int) -> str:
    """A markdown table of `gaze_behaviour`'s result."""
    head = ("| source | task group | episodes | fixation (s), median | fixations / s | gaze leads "
            "the hand (s), median [quartiles] | fixations the hand reaches | gaze lost |")
    lines = [head, "|---|---|---|---|---|---|---|---|"]
    for (source, group), b in sorted(stats.items()):
        fix = np.median(b.fixation_frames) / fps if b.fixation_frames else float("nan")
        rate = len(b.fixation_frames) / (b.frames / fps) if b.frames else float("nan")
        q = np.percentile(b.leads, [25, 50, 75]) if b.leads else np.full(3, np.nan)
        reached = len(b.leads) / b.fixations_in_episodes if b.fixations_in_episodes else float("nan")
        lost = b.lost / b.frames if b.frames else float("nan")
        lines.append(f"| {source} | {group} | {b.episodes} | {fix:.1f} | {rate:.2f} | {q[1]:.1f} "
                     f"[{q[0]:.1f}, {q[2]:.1f}] | {reached:.0%} | {lost:.0%} |")
    return "\n".join(lines)
