"""Named experiments: which scenes an evaluation runs, on which seeds.

The paper's comparisons are sets of variations of the same tasks, each run through the
same runner:

- `default`: training objects, easy lighting, green tablecloth (the multi-task table);
- `objects`: seen (train) versus novel objects;
- `lighting`: easy, medium, difficult;
- `background`: the four tablecloths green, yellow, complex, gray (gray never in training).

Seeds. Training data seeds are 31-bit: `daa generate` draws each candidate seed as a
hash masked to [0, 2^31) (`daa.sim.generate.candidate_seed`), and keeps every episode's
seed in its metadata. Evaluation uses `EVAL_SEED_BASE + i` = 2^31 + i for the i-th
episode of a task, so the two ranges are disjoint by construction; the same seeds serve
every variation of an experiment, so variations differ only in the variation (a paired
comparison). `check_disjoint` also verifies against a dataset's recorded seeds.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from daa.data.schema import CLUTTERS, LIGHTINGS, NAMED_BACKGROUNDS, OBJECT_SETS, TABLE_HEIGHTS
from daa.errors import ConfigError, UnknownNameError
from daa.sim.variations import Variation

EVAL_SEED_BASE = 2**31
"""First evaluation seed; every training-data seed is below it (31-bit)."""

EXPERIMENTS: dict[str, tuple[dict[str, str], ...]] = {
    "default": ({},),
    "objects": tuple({"object_set": v} for v in OBJECT_SETS),
    "lighting": tuple({"lighting": v} for v in LIGHTINGS),
    "background": tuple({"background": v} for v in NAMED_BACKGROUNDS),
    "clutter": tuple({"clutter": v} for v in CLUTTERS),
    "table": tuple({"table_height": v} for v in TABLE_HEIGHTS),
}
"""Experiment name -> the variations it runs (each a partial set of sim options)."""


@dataclass(frozen=True)
class EpisodeSpec:
    """One evaluation episode to run (for every agent)."""

    task: str
    """Simulator task."""
    seed: int
    """`env.reset(seed=...)`: the scene, objects and instruction."""
    experiment: str = "default"
    """Named experiment it belongs to."""
    variation: Variation = Variation()
    """The scene's objects, lighting and tablecloth."""
    index: int = 0
    """Episode number within its task and variation (seed = seed_base + index)."""
    max_steps: int = 0
    """Control steps before the episode counts as failed (0 = the runner's default)."""
    episode: int = -1
    """Dataset episode this spec replays (the oracle's; its seed and variation), or -1."""

    def sim_options(self) -> dict[str, str]:
        """The `env.reset` options that build this episode's variation."""
        return self.variation.to_dict()

    def to_dict(self) -> dict:
        return asdict(self)


HORIZON_FACTOR = 1.5
"""An evaluation episode lasts this many times the task's longest expert demonstration."""


def task_horizons(lengths_by_task: dict[str, list[int]], factor: float = HORIZON_FACTOR) -> dict[str, int]:
    """Control steps per evaluation episode of each task: `factor` x its longest expert
    episode, so a policy somewhat slower than the demonstrator is not cut off."""
    return {t: int(math.ceil(factor * max(n))) for t, n in lengths_by_task.items() if n}


def episode_specs(
    tasks: list[str] | tuple[str, ...],
    episodes: int,
    experiments: list[str] | tuple[str, ...] = ("default",),
    seed_base: int = EVAL_SEED_BASE,
    horizons: dict[str, int] | None = None,
) -> list[EpisodeSpec]:
    """Every episode of the named experiments: tasks x variations x `episodes` seeds, each
    with its task's horizon from `horizons` (missing: the runner's default)."""
    if episodes <= 0:
        raise ConfigError(f"episodes per task must be positive, got {episodes}")
    if not tasks:
        raise ConfigError("no tasks to evaluate")
    specs = []
    for name in experiments:
        if name not in EXPERIMENTS:
            raise UnknownNameError("experiment", name, tuple(EXPERIMENTS))
        for variation in EXPERIMENTS[name]:
            for task in tasks:
                for i in range(episodes):
                    specs.append(EpisodeSpec(task, seed_base + i, name, Variation(**variation), index=i,
                                             max_steps=(horizons or {}).get(task, 0)))
    return specs


def replay_specs(ds, tasks: list[str] | tuple[str, ...], episodes: int) -> list[EpisodeSpec]:
    """The first `episodes` recorded episodes of each task of dataset `ds` (a DaaDataset),
    on their own seed and variation: what the oracle replays (experiment `replay`).

    Each lasts its recording's length, the most the oracle has targets for."""
    if episodes <= 0:
        raise ConfigError(f"episodes per task must be positive, got {episodes}")
    specs, count = [], dict.fromkeys(tasks, 0)
    for ep in range(ds.num_episodes):
        m = ds.episode_meta(ep)
        if m.task_group not in count or count[m.task_group] >= episodes or m.seed is None:
            continue
        specs.append(EpisodeSpec(m.task_group, int(m.seed), "replay",
                                 Variation.of(m), index=count[m.task_group],
                                 max_steps=ds.episode_length(ep), episode=ep))
        count[m.task_group] += 1
    missing = [t for t, n in count.items() if n == 0]
    if missing:
        raise ConfigError(f"{ds.root}: no recorded episode with a seed of task(s) {', '.join(missing)}")
    return specs


def check_disjoint(specs: list[EpisodeSpec], training_seeds: set[int]) -> None:
    """ConfigError if any evaluation seed was used for training data."""
    used = sorted({s.seed for s in specs} & set(training_seeds))
    if used:
        raise ConfigError(
            f"evaluation seeds {used[:5]}{'...' if len(used) > 5 else ''} were used for training "
            "data; choose another --seed-base"
        )


