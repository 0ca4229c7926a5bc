"""What an evaluation renders and on which seeds, from what its agents learned.

Every evaluation (`daa eval`, `daa demo`, `daa experiment`) asks the same questions before
the first episode: at which image size and arm stiffness do the agents act (the ones their
runs learned from, kept in `run.json`), how long may each task's episode last (from the
demonstrations' lengths), and which seeds are held out (never a training seed). The
answers come from the runs; a dataset is opened only for its seeds, for the facts of a run
that predates `run.json`, and for the oracle's recordings.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

from daa.data.facts import TrainingFacts, run_facts, training_facts
from daa.errors import ConfigError
from daa.eval.agents import AgentSpec
from daa.eval.controller import ControllerConfig
from daa.eval.experiments import (
    EVAL_SEED_BASE,
    EpisodeSpec,
    check_disjoint,
    episode_specs,
    replay_specs,
    task_horizons,
)
from daa.eval.runner import RunnerConfig
from daa.sim.tasks import get_task

LEARNED = ("daa", "expert-gaze")
"""Agent kinds that act from a daa training run (and take a mode source)."""


@dataclass
class EvaluationPlan:
    """The episodes and the runner settings of one evaluation."""

    specs: list[EpisodeSpec]
    """Every episode, on held-out seeds (or the oracle's recorded ones)."""
    runner: RunnerConfig
    """Image size and arm stiffness of the agents' training, and how to run."""
    facts: TrainingFacts | None = None
    """What the agents learned from (None: nothing records it, defaults used)."""
    meta: dict = field(default_factory=dict)
    """What the results' header says of it."""


def learned_facts(agents: list[AgentSpec], data_facts: TrainingFacts | None = None,
                  data_dir: str | Path | None = None) -> TrainingFacts | None:
    """The facts of what the agents learned from: their runs' own (`run.json`'s `data`, a
    shipped model's `provenance.json`, a LeRobot policy's image size), one for all of them;
    `data_facts` (of `data_dir`) where no run records its own (then a warning where neither
    does: the default size may not be the policy's)."""
    learned = {}
    for a in agents:
        if a.kind in LEARNED:
            f = run_facts(a.run_dir)
        elif a.kind == "lerobot":
            from daa.eval.lerobot_agent import trained_size

            size = trained_size(a.run_dir)
            f = TrainingFacts(size, frozenset(), {}) if size else None
        else:
            continue
        if f is not None:
            learned[a.run_dir] = f
    if len({f.size for f in learned.values()}) > 1:
        listed = ", ".join(f"{run} {f.size[1]}x{f.size[0]}" for run, f in learned.items())
        raise ConfigError(f"the agents were trained at different image sizes ({listed}): "
                          "evaluate them apart")
    if not learned:
        if data_facts is None and any(a.kind in (*LEARNED, "remote") for a in agents):
            print("warning: no run here records the image size it was trained at (runs trained "
                  "before run.json kept it): rendering 640x360; give --data DATA it learned from",
                  file=sys.stderr)
        return data_facts
    run, facts = next(iter(learned.items()))
    if data_facts is not None and data_facts.size != facts.size:
        raise ConfigError(f"--data {data_dir} holds {data_facts.size[1]}x{data_facts.size[0]} images, "
                          f"but {run} was trained at {facts.size[1]}x{facts.size[0]}: give the data it "
                          "learned from")
    if data_facts is not None and not facts.lengths:  # a shipped model keeps no seeds, an old one no lengths
        facts = replace(facts, seeds=data_facts.seeds, lengths=data_facts.lengths,
                        controller_kp=facts.controller_kp or data_facts.controller_kp)
    return facts


def plan_evaluation(
    agents: list[AgentSpec],
    tasks: list[str] | tuple[str, ...],
    episodes: int,
    *,
    experiments: list[str] | tuple[str, ...] = ("default",),
    seed_base: int = EVAL_SEED_BASE,
    horizon: int | None = None,
    data: str | Path | None = None,
    workers: int = 1,
    threads: int = 0,
    videos: int = 2,
    device: str = "cpu",
    controller: ControllerConfig | None = None,
    ray_address: str | None = None,
) -> EvaluationPlan:
    """The episodes and runner settings for `agents` on `tasks`: `episodes` seeds per task
    and variation of the named `experiments` from `seed_base`, each as long as `horizon`
    control steps (None: 1.5 x the task's longest training episode), at the size and
    stiffness the agents learned at, in `workers` processes (or Ray workers at
    `ray_address`, "" for `ray.init()`'s). With an `oracle` agent the episodes are `data`'s
    first recordings per task instead."""
    data_facts = training_facts(data) if data is not None else None
    replaying = any(a.kind == "oracle" for a in agents)
    facts = data_facts if replaying else learned_facts(agents, data_facts, data)
    horizons = task_horizons(facts.lengths) if facts is not None and facts.lengths else {}
    if horizon is not None:
        horizons = dict.fromkeys(tasks, horizon)
    unknown = [t for t in tasks if t not in horizons]
    if unknown and not replaying and any(a.kind in (*LEARNED, "lerobot", "remote") for a in agents):
        print(f"warning: nothing here records how long {', '.join(unknown)} episodes last (no run's "
              f"data, no --data): they end after {RunnerConfig.max_steps} steps, which may cut a policy "
              "off; give --data DATA it learned from, or --horizon STEPS", file=sys.stderr)
    if replaying:
        from daa.data.reader import DaaDataset

        specs = replay_specs(DaaDataset(data), tasks, episodes)
    else:
        specs = episode_specs(tasks, episodes, experiments, seed_base, horizons)
        for f in (facts, data_facts):
            if f is not None:
                check_disjoint(specs, f.seeds)
    size = facts.size if facts is not None else (RunnerConfig.height, RunnerConfig.width)
    kp = facts.controller_kp if facts is not None and facts.controller_kp else RunnerConfig.controller_kp
    controller = controller or ControllerConfig()
    antialias = facts.rendered_antialiased if facts is not None else RunnerConfig.antialias
    runner = RunnerConfig(height=size[0], width=size[1], controller_kp=kp, antialias=antialias, workers=workers,
                          torch_threads=threads, videos_per_task=videos, device=device,
                          controller=controller, ray_address=ray_address)
    robots = {get_task(t).robot_type for t in tasks}
    meta = {"arm stiffness (kp)": kp if "dual_ur5e" in robots else f"none ({', '.join(sorted(robots))}: joint servos)",
            "fixation hold": controller.fixation_frac,
            "global steps per plan": controller.max_horizon or "all"}
    if data is not None:
        meta["training data"] = str(data)
    return EvaluationPlan(specs, runner, facts, meta)
