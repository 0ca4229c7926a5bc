"""What a policy learned from, as evaluation needs it: the image size, the arm stiffness,
the renderer's antialiasing, the episodes' seeds and lengths. A training run keeps them in its `run.json` (`data`), so
evaluation renders at the size the policy saw without reopening the dataset."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from daa.errors import ConfigError

LEGACY_CONTROLLER_KP = 700.0
"""The arms' stiffness of simulated datasets written before episodes recorded it."""


def recorded_controller_kp(meta) -> float | None:
    """The arm stiffness a dataset episode (`EpisodeMeta`) was simulated with (by the
    scripted expert or a person at `daa teleop`); None if real, or simulated without
    robosuite's operational-space controller (gym-aloha's position-servoed arms)."""
    extra = meta.extra or {}
    if meta.source == "real" or str(extra.get("simulator", "robosuite")).startswith("gym-aloha"):
        return None
    return float(extra.get("controller_kp", LEGACY_CONTROLLER_KP))


def recorded_antialias(meta) -> bool | None:
    """Whether a dataset episode's images were rendered with multisampling
    (`SimConfig.antialias`; episodes written before it was recorded had it); None if real."""
    if meta.source == "real":
        return None
    return bool((meta.extra or {}).get("antialias", True))


@dataclass(frozen=True)
class TrainingFacts:
    """What an evaluation takes from the training dataset."""

    size: tuple[int, int]
    """(height, width) of its images: evaluation renders at the same size."""
    seeds: frozenset[int]
    """Its episodes' seeds, which evaluation must not reuse."""
    lengths: dict[str, list[int]]
    """Task group -> its expert episodes' lengths (for `task_horizons`)."""
    controller_kp: float | None = None
    """Stiffness of the simulated arms that recorded it (None: not simulated by daa)."""
    antialias: bool | None = None
    """Whether its images were rendered with multisampling: evaluation renders the same
    (None: not rendered by daa, or a run older than this record, whose data had it)."""

    def to_dict(self) -> dict:
        return {"size": list(self.size), "seeds": sorted(self.seeds), "lengths": self.lengths,
                "controller_kp": self.controller_kp, "antialias": self.antialias}

    @classmethod
    def from_dict(cls, d: dict) -> TrainingFacts:
        return cls((int(d["size"][0]), int(d["size"][1])), frozenset(int(s) for s in d.get("seeds", ())),
                   {k: [int(n) for n in v] for k, v in d.get("lengths", {}).items()},
                   None if d.get("controller_kp") is None else float(d["controller_kp"]),
                   None if d.get("antialias") is None else bool(d["antialias"]))

    @property
    def rendered_antialiased(self) -> bool:
        """How to render for a policy that learned from this data (runs older than the
        record learned from multisampled images)."""
        return True if self.antialias is None else self.antialias


def training_facts(root) -> TrainingFacts:
    """The `TrainingFacts` of the dataset at `root` (metadata only, no frames read)."""
    from daa.data.reader import DaaDataset

    ds = DaaDataset(root)
    seeds, lengths, kps, antialias = set(), {}, set(), set()
    for ep in range(ds.num_episodes):
        m = ds.episode_meta(ep)
        if m.seed is not None:
            seeds.add(int(m.seed))
        lengths.setdefault(m.task_group, []).append(ds.episode_length(ep))
        kps.add(recorded_controller_kp(m))
        antialias.add(recorded_antialias(m))
    kps.discard(None)
    antialias.discard(None)
    if len(kps) > 1:
        raise ConfigError(f"{ds.root}: episodes recorded with different arm stiffness {sorted(kps)}; "
                          "a policy cannot match both")
    if len(antialias) > 1:
        raise ConfigError(f"{ds.root}: some episodes were rendered with antialiasing and some without; "
                          "evaluation renders one way: keep one")
    return TrainingFacts((ds.schema.image_height, ds.schema.image_width), frozenset(seeds), lengths,
                         kps.pop() if kps else None, antialias.pop() if antialias else None)


def run_facts(run_dir: str | Path) -> TrainingFacts | None:
    """The facts a training run keeps of its data: `run.json`'s `data`, else a shipped
    model's `provenance.json` (image size, stiffness and, where it records them, each task's
    longest episode as `data.longest_episode`; its seeds are not kept), else None (a run
    trained before runs kept them)."""
    run = Path(run_dir)
    try:
        doc = json.loads((run / "run.json").read_text())
        if isinstance(doc.get("data"), dict):
            return TrainingFacts.from_dict(doc["data"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError):
        pass
    try:
        prov = json.loads((run / "provenance.json").read_text())
        data = prov.get("data") or {}
        kp, antialias = data.get("controller_kp"), data.get("antialias")
        longest = {str(task): [int(n)] for task, n in (data.get("longest_episode") or {}).items()}
        return TrainingFacts((int(prov["image_size"][0]), int(prov["image_size"][1])), frozenset(), longest,
                             None if kp is None else float(kp), None if antialias is None else bool(antialias))
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError, IndexError, AttributeError):
        return None
