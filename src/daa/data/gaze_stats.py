"""How a dataset's gaze behaves: fixation lengths and how far the gaze leads the hand.

Human eyes fixate the thing the hand is about to act on and get there first (Land and
Hayhoe's eye-hand latency); the scripted expert's gaze model imitates that with a fixed
lead. These measures tell a recorded person's gaze from the script's, per source:

- a *fixation* is a run of frames whose left gaze stays within `radius` of the fovea side
  of the run's first point (the controller's fixation-hold rule); a lost gaze ends one;
- the *lead* is the shift k (control steps) that brings the gaze at t closest to the acting
  hand's image position at t + k (median distance over the episode): how far ahead the
  eyes are. A hand that never comes near the gaze gives a meaningless lead; the distance
  at the best shift says how near it came.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from daa.data.schema import ARMS, GAZE, STATE
from daa.fovea import SIDE_FRAC, end_effector_xy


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


def gaze_lead(gaze_px: np.ndarray, hand_px: np.ndarray, max_lag: int) -> tuple[int, float]:
    """(k, distance): the shift k in 0..max_lag minimising the median distance (pixels)
    between the gaze [T, 2] at t and the hand [T, H, 2] (H hands: the nearer counts) at
    t + k, and that median distance. (0, nan) when no frame pairs up."""
    gaze_px, hand_px = np.asarray(gaze_px, np.float64), np.asarray(hand_px, np.float64)
    best = (0, float("nan"))
    for k in range(min(max_lag, len(gaze_px) - 1) + 1):
        g, h = gaze_px[: len(gaze_px) - k], hand_px[k:]
        d = np.min(np.linalg.norm(h - g[:, None, :], axis=-1), axis=1)
        d = d[np.isfinite(d)]
        if d.size and not np.median(d) >= best[1]:  # NaN compares False: the first wins
            best = (k, float(np.median(d)))
    return best


@dataclass
class GazeBehaviour:
    """The gaze measures of one group of episodes (a source and task group)."""

    episodes: int = 0
    frames: int = 0
    lost: int = 0
    """Frames whose gaze is lost (NaN)."""
    fixation_frames: list[int] = field(default_factory=list)
    """The length (frames) of every fixation."""
    leads: list[float] = field(default_factory=list)
    """Each episode's gaze lead (s)."""
    distances: list[float] = field(default_factory=list)
    """Each episode's median gaze-hand distance (px) at its lead."""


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
        b.fixation_frames += [n for _, n in fixations(left, radius_frac * side)]
        k, d = gaze_lead(left * (W, H), hands * (W, H), int(round(max_lead_s * fps)))
        if np.isfinite(d):
            b.leads.append(k / fps)
            b.distances.append(d)
    return dict(out)


def format_gaze_table(stats: dict[tuple[str, str], GazeBehaviour], fps: int) -> str:
    """A markdown table of `gaze_behaviour`'s result."""
    head = ("| source | task group | episodes | fixation (s), median | fixations / s | gaze lead (s), "
            "median | gaze-hand distance at the lead (px), median | gaze lost |")
    lines = [head, "|---|---|---|---|---|---|---|---|"]
    for (source, group), b in sorted(stats.items()):
        fix = np.median(b.fixation_frames) / fps if b.fixation_frames else float("nan")
        rate = len(b.fixation_frames) / (b.frames / fps) if b.frames else float("nan")
        lead = np.median(b.leads) if b.leads else float("nan")
        dist = np.median(b.distances) if b.distances else float("nan")
        lost = b.lost / b.frames if b.frames else float("nan")
        lines.append(f"| {source} | {group} | {b.episodes} | {fix:.1f} | {rate:.2f} | {lead:.1f} | "
                     f"{dist:.0f} | {lost:.0%} |")
    return "\n".join(lines)
