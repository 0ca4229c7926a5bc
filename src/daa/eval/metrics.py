"""Success rates with honest uncertainty, and the per-task / per-variation tables of a run.

A success rate from 10 or 30 trials is a noisy number; every rate the project reports
carries its 95% Wilson score interval, which (unlike the normal approximation) stays
inside [0, 1] and does not collapse to a zero width at 0 or N successes.

The tables group `EpisodeResult`s by any of their fields (task, task group, object set,
lighting, background) and by agent, so the same code gives the multi-task table, the
seen/novel comparison and the lighting and tablecloth robustness tables.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field

from daa.errors import ConfigError
from daa.sim.variations import Variation

Z_95 = 1.959963984540054
"""Standard normal quantile for a two-sided 95% interval."""

VARIATION_KEYS = Variation.keys()
"""The variation's fields, kept flat in results.json."""
GROUP_KEYS = ("task", "task_group", *VARIATION_KEYS)
"""Fields of an `EpisodeResult` that results can be tabulated by."""


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval (low, high) of a binomial proportion.

    centre = (p + z^2/2n) / (1 + z^2/n), half = z sqrt(p(1-p)/n + z^2/4n^2) / (1 + z^2/n).
    No trials gives the uninformative (0, 1).
    """
    if trials < 0 or successes < 0 or successes > trials:
        raise ConfigError(f"need 0 <= successes <= trials, got {successes} of {trials}")
    if trials == 0:
        return 0.0, 1.0
    n, p = float(trials), successes / trials
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    # Exact bounds at the extremes (the formula gives them up to rounding).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


@dataclass
class EpisodeResult:
    """One evaluation episode, as the runner records it and the report reads it."""

    agent: str
    """Who acted: `daa` (the trained policy), `expert` (the scripted reference), a baseline."""
    task: str
    """Simulator task name (a key of `daa.sim.TASKS`)."""
    task_group: str
    """The paper's task group of the task (grasp, place, pick, ...)."""
    seed: int
    """Evaluation seed (from the evaluation range, never a training-data seed)."""
    success: bool
    """Whether the task's success check held by the end of the episode."""
    steps: int
    """Control steps taken (10 Hz)."""
    variation: Variation = field(default_factory=Variation)
    """The scene's objects, lighting and tablecloth (flat keys in results.json, as in a
    dataset's episode metadata)."""
    experiment: str = "default"
    """Named experiment the episode belongs to (default, objects, lighting, background)."""
    instruction: str = ""
    """The language instruction of the episode."""
    local_steps: int = 0
    """Steps executed in local (reactive) mode; the rest were global."""
    replans: int = 0
    """Times the policy predictor was queried for a new plan."""
    latency_s: float = 0.0
    """Total wall time spent in policy inference (gaze + policy + mode), seconds."""
    video: str = ""
    """Path of the rollout video relative to the results directory, or empty."""
    extra: dict = field(default_factory=dict)
    """Anything else (error text of a crashed episode, object names, ...)."""

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(d.pop("variation"))
        return d

    @staticmethod
    def from_dict(d: dict) -> EpisodeResult:
        known = (set(EpisodeResult.__dataclass_fields__) - {"variation"}) | set(VARIATION_KEYS)
        unknown = set(d) - known
        if unknown:
            raise ConfigError(f"episode result has unknown fields {sorted(unknown)}")
        fields_ = {k: v for k, v in d.items() if k not in VARIATION_KEYS}
        return EpisodeResult(**fields_, variation=Variation(**{k: d[k] for k in VARIATION_KEYS if k in d}))


@dataclass(frozen=True)
class Rate:
    """Successes out of trials, with the rate and its 95% Wilson interval."""

    successes: int
    trials: int

    @property
    def rate(self) -> float:
        return self.successes / self.trials if self.trials else float("nan")

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.trials)

    def to_dict(self) -> dict:
        low, high = self.interval
        return {
            "successes": self.successes,
            "trials": self.trials,
            "rate": None if self.trials == 0 else self.rate,
            "ci95": [low, high],
        }

    def __str__(self) -> str:
        if not self.trials:
            return "-"
        low, high = self.interval
        return f"{100 * self.rate:.0f}% ({self.successes}/{self.trials}, {100 * low:.0f}-{100 * high:.0f})"


def rate_of(results: Iterable[EpisodeResult]) -> Rate:
    results = list(results)
    return Rate(sum(bool(r.success) for r in results), len(results))


def value_of(r: EpisodeResult, key: str) -> str:
    """The episode's value of a GROUP_KEYS key (a variation's field or the result's own)."""
    return str(getattr(r.variation if key in VARIATION_KEYS else r, key))


def group_rates(results: Sequence[EpisodeResult], key: str) -> dict[str, Rate]:
    """Rates per value of `key` (one of GROUP_KEYS), values in first-seen order."""
    if key not in GROUP_KEYS:
        raise ConfigError(f"cannot group results by {key!r}; valid: {', '.join(GROUP_KEYS)}")
    groups: dict[str, list[EpisodeResult]] = {}
    for r in results:
        groups.setdefault(value_of(r, key), []).append(r)
    return {k: rate_of(v) for k, v in groups.items()}


def agents_of(results: Sequence[EpisodeResult]) -> list[str]:
    """Agent names in first-seen order."""
    return list(dict.fromkeys(r.agent for r in results))


def summarize_agent(results: Sequence[EpisodeResult]) -> dict:
    """The JSON summary of one agent's episodes: overall and per-group rates, latency, modes."""
    steps = sum(r.steps for r in results)
    local = sum(r.local_steps for r in results)
    latency = sum(r.latency_s for r in results)
    out = {
        "overall": rate_of(results).to_dict(),
        "mean_latency_ms_per_step": 1000.0 * latency / steps if steps else None,
        "mode_share": {
            "global": (steps - local) / steps if steps else None,
            "local": local / steps if steps else None,
        },
        "steps": steps,
        "replans_per_episode": sum(r.replans for r in results) / len(results) if results else None,
        "errors": sum(1 for r in results if r.extra.get("error")),
    }
    for key in GROUP_KEYS:
        out[f"by_{key}"] = {k: v.to_dict() for k, v in group_rates(results, key).items()}
    experiments: dict[str, list[EpisodeResult]] = {}
    for r in results:
        experiments.setdefault(r.experiment, []).append(r)
    out["by_experiment"] = {
        name: {
            "overall": rate_of(rs).to_dict(),
            **{f"by_{key}": {k: v.to_dict() for k, v in group_rates(rs, key).items()} for key in GROUP_KEYS},
        }
        for name, rs in experiments.items()
    }
    return out


def summarize(results: Sequence[EpisodeResult]) -> dict[str, dict]:
    """`summarize_agent` for each agent, by agent name."""
    return {a: summarize_agent([r for r in results if r.agent == a]) for a in agents_of(results)}


def sign_test(gained: int, lost: int) -> float:
    """Two-sided sign test p-value of `gained` against `lost` paired outcomes (ties left
    out): how often a coin would split the changed episodes at least this unevenly."""
    m = gained + lost
    if not m:
        return 1.0
    return min(1.0, 2 * sum(math.comb(m, i) for i in range(min(gained, lost) + 1)) / 2**m)


def episode_key(r: EpisodeResult) -> tuple:
    """What makes two agents' episodes the same episode: task, seed and variation."""
    return (r.task, r.seed, r.experiment, r.variation)


@dataclass(frozen=True)
class Paired:
    """Agent B against agent A on the episodes both ran (same task, seed and variation)."""

    episodes: int
    """Episodes both ran."""
    gained: int
    """Episodes B succeeded in and A failed."""
    lost: int
    """Episodes A succeeded in and B failed."""

    @property
    def p(self) -> float:
        """Two-sided sign test of gained against lost."""
        return sign_test(self.gained, self.lost)

    def to_dict(self) -> dict:
        return {"episodes": self.episodes, "gained": self.gained, "lost": self.lost, "p": self.p}


def paired(a: Iterable[EpisodeResult], b: Iterable[EpisodeResult],
           key: Callable[[EpisodeResult], tuple] = episode_key) -> Paired:
    """B's episodes against A's, matched by `key` (the same episode: `episode_key`)."""
    first = {key(r): bool(r.success) for r in a}
    second = {key(r): bool(r.success) for r in b}
    both = first.keys() & second.keys()
    return Paired(len(both), sum(second[k] and not first[k] for k in both),
                  sum(first[k] and not second[k] for k in both))
