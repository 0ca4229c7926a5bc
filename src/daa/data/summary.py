"""What a dataset holds, as the paper's Table III counts it: episodes, hours, instructions."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from daa.data.reader import DaaDataset


@dataclass(frozen=True)
class GroupRow:
    """One task group's line of the summary table."""

    task_group: str
    """The paper's task group (grasp, place, ...)."""
    episodes: int
    """Number of episodes of the group."""
    hours: float
    """Recorded time of the group in hours (frames / fps / 3600)."""
    instructions: int
    """Number of distinct language instructions of the group."""


def summarize(ds: DaaDataset) -> tuple[GroupRow, list[GroupRow]]:
    """(the whole dataset, one row per task group sorted by name)."""
    eps, frames, tasks = defaultdict(int), defaultdict(int), defaultdict(set)
    for ep in range(ds.num_episodes):
        group = ds.episode_meta(ep).task_group
        eps[group] += 1
        frames[group] += ds.episode_length(ep)
        tasks[group].add(ds.episode_task(ep))
    rows = [GroupRow(g, eps[g], frames[g] / ds.fps / 3600, len(tasks[g])) for g in sorted(eps)]
    all_tasks = set().union(*tasks.values()) if tasks else set()
    total = GroupRow("total", ds.num_episodes, ds.num_frames / ds.fps / 3600, len(all_tasks))
    return total, rows


def format_summary(ds: DaaDataset) -> str:
    total, rows = summarize(ds)
    s = ds.schema
    sources = defaultdict(int)
    for ep in range(ds.num_episodes):
        sources[ds.episode_meta(ep).source] += 1
    lines = [
        f"dataset   {ds.root}",
        f"robot     {ds.robot_type}   fps {ds.fps}   cameras {s.image_width}x{s.image_height} "
        f"({s.image_kind})   depth {'yes' if s.depth else 'no'}",
        f"episodes  {total.episodes}"
        + (f"   ({', '.join(f'{n} {k}' for k, n in sorted(sources.items()))})" if sources else ""),
        f"frames    {ds.num_frames}",
        f"hours     {total.hours:.4f}",
        f"instructions (distinct) {total.instructions}",
        "",
    ]
    w = max([16, *(len(r.task_group) + 2 for r in rows)])
    lines.append(f"{'task group':<{w}}{'# episodes':>12}{'time (h)':>12}{'# instructions':>16}")
    for r in [*rows, total]:
        lines.append(f"{r.task_group:<{w}}{r.episodes:>12}{r.hours:>12.4f}{r.instructions:>16}")
    return "\n".join(lines)
