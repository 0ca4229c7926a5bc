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

from dataclasses import asdict, dataclass

from daa.data.schema import BACKGROUNDS, LIGHTINGS, OBJECT_SETS
from daa.errors import ConfigError, UnknownNameError

EVAL_SEED_BASE = 2**31
"""First evaluation seed; every training-data seed is below it (31-bit)."""

EXPERIMENTS: dict[str, tuple[dict[str, str], ...]] = {
    "default": ({},),
    "objects": tuple({"object_set": v} for v in OBJECT_SETS),
    "lighting": tuple({"lighting": v} for v in LIGHTINGS),
    "background": tuple({"background": v} for v in BACKGROUNDS),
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
    object_set: str = "train"
    """`train` or `novel` objects."""
    lighting: str = "easy"
    """Lighting condition."""
    background: str = "green"
    """Tablecloth."""
    index: int = 0
    """Episode number within its task and variation (seed = seed_base + index)."""

    def sim_options(self) -> dict[str, str]:
        return {"object_set": self.object_set, "lighting": self.lighting, "background": self.background}

    def to_dict(self) -> dict:
        return asdict(self)


def episode_specs(
    tasks: list[str] | tuple[str, ...],
    episodes: int,
    experiments: list[str] | tuple[str, ...] = ("default",),
    seed_base: int = EVAL_SEED_BASE,
) -> list[EpisodeSpec]:
    """Every episode of the named experiments: tasks x variations x `episodes` seeds."""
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
                    specs.append(EpisodeSpec(task, seed_base + i, name, index=i, **variation))
    return specs


def check_disjoint(specs: list[EpisodeSpec], training_seeds: set[int]) -> None:
    """ConfigError if any evaluation seed was used for training data."""
    used = sorted({s.seed for s in specs} & set(training_seeds))
    if used:
        raise ConfigError(
            f"evaluation seeds {used[:5]}{'...' if len(used) > 5 else ''} were used for training "
            "data; choose another --seed-base"
        )
