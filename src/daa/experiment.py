"""`daa experiment NAME --budget smoke|cpu|gpu --out DIR`: one of the paper's comparisons, end to end.

An experiment is the runs it trains (`RunPlan`: a config on top of the budget's recipe,
the task groups it learns, a run it starts from), the agents it compares (`AgentPlan`:
which run acts on which task) and the variations it evaluates on. A `Budget` says how
much: demonstrations, epochs, evaluation episodes. Four resumable stages:

1. demonstrations: `daa.sim.generate.generate` into `DIR/data` (existing episodes kept);
2. training: one gaze predictor (`DIR/runs/gaze`, shared by every agent, so the
   comparison is between policies) and every run's policy (`DIR/runs/NAME`), as
   processes beside each other (one torch thread each). A run's `plan.json` records its
   config and the data it learns from: a finished run with the same plan is reused, an
   unfinished one resumes, one planned differently is refused (never retrained over);
3. evaluation: every agent on the same held-out seeds through the same controller, and
   the scripted expert beside them, one folder each (`DIR/eval/NAME`, reused when done);
4. `DIR/NAME/results.json` (every episode), `DIR/NAME/table.md` (success per task group,
   paired gains and losses against the first agent with the sign test) and
   `DIR/NAME/report.md` with its figures (one bar per agent and task group, 95% Wilson
   intervals), NAME the experiment's: experiments sharing one `DIR` share its data, runs
   and evaluations (`multitask`'s multi-task model is `ablation`'s `daa`), not their tables.

The experiments follow the paper's Section IV: `ablation` (DAA, No-gaze, No-dual, RT-1,
RT-1 with gaze: the model's switches and the baseline network, `daa.config.ABLATIONS`),
`multitask` (one multi-task model against one model per task group, each trained for the
same epochs on its group's demonstrations),
`novel` / `lighting` / `background` (the multi-task model on seen and novel objects, three
lightings, four tablecloths; the gray one and the novel objects never in training) and
`threading` (the thread group fine-tuned from a model trained on every other group,
against the same training from scratch).
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

from daa.config import ABLATIONS, REFERENCE_RECIPE, DaaConfig, preset
from daa.errors import ConfigError, UnknownNameError


@dataclass(frozen=True)
class Budget:
    """How much an experiment generates, trains and evaluates."""

    train_episodes: int
    """Expert demonstrations per task."""
    eval_episodes: int
    """Evaluation episodes per task and variation (seeds from 2^31, paired across agents)."""
    height: int
    """Rendered image height of data and evaluation."""
    width: int
    """Rendered image width."""
    preset: str
    """Model preset every run starts from."""
    epochs: int
    """Policy training epochs of every run (a task-specific run: epochs over its group)."""
    gaze_epochs: int
    """Gaze predictor training epochs."""
    tasks: tuple[str, ...] = ()
    """Simulator tasks (empty = the six base groups, `daa.sim.BASE_TASKS`)."""
    train_steps: int | None = None
    """Stop every training after this many steps (None = all epochs); the smoke budget's."""
    max_steps: int | None = None
    """Control steps per evaluation episode (None = 1.5 x the task's longest demonstration)."""
    noise: float = 0.01
    """DART-style command noise (m) while the expert records."""
    overrides: tuple[str, ...] = REFERENCE_RECIPE
    """Config overrides applied to the preset before each run's own."""
    peer_save_every: int = 100
    """Steps between the checkpoints of a LeRobot peer trained for `train_steps` (the smoke
    budget); a peer trained for DAA's seconds checkpoints every tenth of its steps."""


BUDGETS: dict[str, Budget] = {
    "smoke": Budget(train_episodes=2, eval_episodes=1, height=72, width=128, preset="tiny",
                    epochs=1, gaze_epochs=1, tasks=("grasp", "thread"), train_steps=2, max_steps=6,
                    overrides=(*REFERENCE_RECIPE, "train.batch_size=4"), peer_save_every=1),
    "cpu": Budget(train_episodes=48, eval_episodes=20, height=180, width=320, preset="tiny",
                  epochs=10, gaze_epochs=6, tasks=("grasp", "bottle")),
    "gpu": Budget(train_episodes=96, eval_episodes=30, height=180, width=320, preset="small",
                  epochs=20, gaze_epochs=6),
}
"""`smoke`: every stage in a few minutes (what the tests run; its numbers mean nothing).
`cpu`: the shipped reference's recipe (48 demonstrations per task, `tiny`, the policy 10
epochs, the gaze predictor 6) on two task groups, 20 evaluation episodes per task: the
ablation's five policies fit in under 2.5 h on 2 cores (docs/evaluation.md; every group
is `--tasks bottle grasp move-bowl pick place thread`, about three times longer). `gpu`:
twice the data, the `small` preset, 20 epochs, 30 episodes per task, every group."""


@dataclass(frozen=True)
class RunPlan:
    """One policy run an experiment trains."""

    name: str
    """Folder under `DIR/runs/`."""
    overrides: tuple[str, ...] = ()
    """Config overrides on top of the budget's (e.g. an ablation's)."""
    task_groups: tuple[str, ...] = ()
    """Task groups it learns from (empty = every one)."""
    init_from: str = ""
    """Name of the run whose weights it starts from (fine-tuning; trained first)."""
    trainer: str = "daa"
    """`daa` (`daa train`), or a LeRobot policy type (`act`, `diffusion`) that LeRobot's
    `lerobot-train` trains for as long as the DAA side took (`daa.peers`)."""


@dataclass(frozen=True)
class AgentPlan:
    """One row of the comparison: which run acts on which tasks."""

    name: str
    """Agent name in the results and the figures."""
    runs: tuple[tuple[str, str], ...]
    """(task, run name) pairs; task "*" = every task the experiment evaluates."""


@dataclass(frozen=True)
class Experiment:
    """What an experiment trains, compares and evaluates on."""

    runs: tuple[RunPlan, ...]
    agents: tuple[AgentPlan, ...]
    variations: tuple[str, ...] = ("default",)
    """Named variations of `daa.eval.experiments.EXPERIMENTS` every agent runs."""
    tasks: tuple[str, ...] = ()
    """Tasks evaluated (empty = the budget's)."""


VARIATION_EXPERIMENTS = {"novel": "objects", "lighting": "lighting", "background": "background"}
"""Experiment name -> the evaluation variation (`daa.eval.experiments.EXPERIMENTS`) it runs."""
EXPERIMENT_NAMES = ("ablation", "multitask", *VARIATION_EXPERIMENTS, "threading", "peers")


def _every(name: str) -> AgentPlan:
    return AgentPlan(name, (("*", name),))


def _multi_and_specific(tasks: tuple[str, ...], variations: tuple[str, ...] = ("default",)) -> Experiment:
    """One model of every group against one model per group (the paper's multi-task
    comparison, on the default scenes or a variation's). The multi-task run is the
    ablation's `daa` and the per-group runs are `multitask`'s: one --out trains each once."""
    specific = tuple(RunPlan(f"task-specific-{t}", task_groups=(t,)) for t in tasks)
    return Experiment(
        (RunPlan("daa"), *specific),
        (AgentPlan("multi-task", (("*", "daa"),)),
         AgentPlan("task-specific", tuple((t, f"task-specific-{t}") for t in tasks))),
        variations,
    )


def experiment(name: str, tasks: tuple[str, ...]) -> Experiment:
    """The named experiment over `tasks` (the budget's)."""
    if name == "ablation":
        runs = (RunPlan("daa"), *(RunPlan(k, v) for k, v in ABLATIONS.items()))
        return Experiment(runs, tuple(_every(r.name) for r in runs))
    if name == "multitask":
        return _multi_and_specific(tasks)
    if name in VARIATION_EXPERIMENTS:  # the paper's robustness tests compare the two as well
        return _multi_and_specific(tasks, (VARIATION_EXPERIMENTS[name],))
    if name == "threading":
        if "thread" not in tasks:
            raise ConfigError("the threading experiment needs the thread task: add --tasks ... thread")
        others = tuple(t for t in tasks if t != "thread")
        if not others:
            raise ConfigError("the threading experiment needs another task to pretrain on")
        runs = (RunPlan("pretrained", task_groups=others),
                RunPlan("fine-tuned", task_groups=("thread",), init_from="pretrained"),
                RunPlan("scratch", task_groups=("thread",)))
        return Experiment(runs, (_every("fine-tuned"), _every("scratch")), tasks=("thread",))
    if name == "peers":
        runs = (RunPlan("daa"), RunPlan("act", trainer="act"), RunPlan("diffusion", trainer="diffusion"))
        return Experiment(runs, tuple(_every(r.name) for r in runs))
    raise UnknownNameError("experiment", name, EXPERIMENT_NAMES)


@dataclass
class ExperimentConfig:
    """One `daa experiment` invocation."""

    name: str
    """A key of `EXPERIMENT_NAMES`."""
    budget: str = "smoke"
    """A key of `BUDGETS`."""
    out: Path = Path("experiment")
    """Folder of everything it writes: data/, runs/, eval/, results.json, table.md, report.md."""
    tasks: tuple[str, ...] = ()
    """Simulator tasks it generates, trains on and evaluates (empty = the budget's)."""
    eval_episodes: int | None = None
    """Evaluation episodes per task and variation (None = the budget's)."""
    seed_base: int | None = None
    """First evaluation seed (None = 2^31)."""
    seed: int = 0
    """Data generation seed."""
    variations: tuple[str, ...] = ()
    """The training data's variations, as `daa generate --variations` takes them (e.g.
    `background=green,yellow,complex,random`; empty = generate's defaults)."""
    train_seed: int = 0
    """Training seed of every run (initialisation and data order; DAA's `train.seed`,
    `lerobot-train --seed`): the same data, trained again, to measure training's spread."""
    workers: int = 2
    """Processes for generation, training (runs at once) and evaluation."""
    expert: bool = True
    """Evaluate the scripted expert on the same seeds (the reference row; needed for the
    failure stages)."""
    videos: int = 1
    """Rollout videos per agent and task."""
    device: str = "cpu"
    """Torch device of training and evaluation."""

    def __post_init__(self):
        self.out = Path(self.out)
        if self.name not in EXPERIMENT_NAMES:
            raise UnknownNameError("experiment", self.name, EXPERIMENT_NAMES)
        if self.budget not in BUDGETS:
            raise UnknownNameError("budget", self.budget, BUDGETS)
        if self.workers < 1:
            raise ConfigError(f"experiment workers must be >= 1, got {self.workers}")
        if self.eval_episodes is not None and self.eval_episodes < 1:
            raise ConfigError(f"experiment eval_episodes must be >= 1, got {self.eval_episodes}")


# --- stage 2: training ----------------------------------------------------------------------


def run_config(budget: Budget, plan: RunPlan | None, runs_dir: Path, train_seed: int = 0) -> DaaConfig:
    """The full config of one run (None: the shared gaze predictor), epochs and filters in it."""
    cfg = preset(budget.preset).override([*budget.overrides, *(plan.overrides if plan else ())])
    cfg.train.epochs = budget.gaze_epochs if plan is None else budget.epochs
    cfg.train.seed = train_seed
    if plan is not None:
        cfg.data.task_groups = tuple(plan.task_groups)
        cfg.train.init_from = str(runs_dir / plan.init_from) if plan.init_from else ""
    return DaaConfig.from_dict(cfg.to_dict())  # validated again


def _plan_doc(cfg: DaaConfig, part: str, data_facts: dict, train_steps: int | None) -> dict:
    return {"part": part, "config": cfg.to_dict(), "data": data_facts, "train_steps": train_steps}


def _train_job(doc: dict, data: str, run: str, device: str, progress: bool) -> dict:
    """One run in its own process (one torch thread): fresh, or resumed from its checkpoint."""
    import torch

    from daa.train.checkpoint import checkpoint_dir
    from daa.train.trainer import train

    torch.set_num_threads(1)
    cfg = DaaConfig.from_dict(doc["config"])
    resume = checkpoint_dir(run) is not None
    return train(cfg, data, run, doc["part"], resume=resume, max_steps=doc["train_steps"],
                 device=device, progress=progress, tensorboard=False).to_dict()


def check_plan(run: Path, doc: dict) -> str:
    """`new`, `resume` or `done` for a run folder and its plan; ConfigError where the folder
    holds a run planned otherwise (another config or other data)."""
    plan_file = run / "plan.json"
    if not plan_file.is_file():
        if run.exists() and any(run.iterdir()):
            raise ConfigError(f"{run}: holds files but no plan.json: not a run of this experiment; "
                              "delete it or use another --out")
        return "new"
    try:
        saved = json.loads(plan_file.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ConfigError(f"{plan_file}: unreadable ({e}); delete the run to retrain it") from e
    if saved != json.loads(json.dumps(doc)):
        differ = sorted(k for k in doc if saved.get(k) != json.loads(json.dumps(doc[k])))
        raise ConfigError(f"{run} was trained with another plan ({', '.join(differ)} differ): "
                          "delete it to retrain, or use another --out")
    return "done" if (run / "run.json").is_file() else "resume"


def train_runs(jobs: dict[str, tuple[Path, dict]], data: Path, device: str, workers: int,
               progress: bool) -> dict[str, dict]:
    """Train every job (name -> (run folder, plan)) not done yet, `workers` at a time, runs
    that start from another run's weights after it; returns each run's `run.json`."""
    from tqdm import tqdm

    from daa.data.reader import DaaDataset
    from daa.data.views import build_views
    from daa.train.trainer import view_settings

    status = {name: check_plan(run, doc) for name, (run, doc) in jobs.items()}
    for name, (run, doc) in jobs.items():
        if status[name] != "done":
            run.mkdir(parents=True, exist_ok=True)
            (run / "plan.json").write_text(json.dumps(doc, indent=1) + "\n")
    waves = [[n for n in jobs if not jobs[n][1]["config"]["train"]["init_from"]],
             [n for n in jobs if jobs[n][1]["config"]["train"]["init_from"]]]
    todo = [n for wave in waves for n in wave if status[n] != "done"]
    stores = []  # each view store once, here, rather than by every run that reads it
    for n in todo:
        settings = view_settings(DaaConfig.from_dict(jobs[n][1]["config"]))
        if settings not in stores:
            stores.append(settings)
            build_views(DaaDataset(data), settings, progress=progress, workers=workers)
    bar = tqdm(total=len(todo), desc="training runs", unit="run", disable=not progress)
    ctx = multiprocessing.get_context("spawn")  # no fork of a process holding torch threads
    for wave in waves:
        names = [n for n in wave if status[n] != "done"]
        if not names:
            continue
        with ProcessPoolExecutor(min(workers, len(names)), mp_context=ctx) as pool:
            futures = {n: pool.submit(_train_job, jobs[n][1], str(data), str(jobs[n][0]), device,
                                      progress and i == 0)  # one step bar: the first run's
                       for i, n in enumerate(names)}
            for n, f in futures.items():
                f.result()  # a failed run raises its own error here
                bar.update(1)
                bar.set_postfix_str(n, refresh=False)
    bar.close()
    return {n: json.loads((run / "run.json").read_text()) for n, (run, _doc) in jobs.items()}


# --- the whole experiment ---------------------------------------------------------------------


def run_experiment(cfg: ExperimentConfig, progress: bool = True) -> dict:
    """The four stages; returns (and writes to `out/NAME/experiment.json`) what they gave."""
    from daa.data.facts import training_facts
    from daa.eval.agents import AgentSpec
    from daa.eval.experiments import EVAL_SEED_BASE
    from daa.eval.setup import plan_evaluation
    from daa.pipeline import Pipeline, all_finished, generate_demonstrations
    from daa.sim import BASE_TASKS, TASKS

    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    budget = BUDGETS[cfg.budget]
    tasks = tuple(cfg.tasks or budget.tasks or BASE_TASKS)
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        raise UnknownNameError("task", unknown[0], TASKS)
    exp = experiment(cfg.name, tasks)
    out = cfg.out
    pipe = Pipeline(out / cfg.name, 4)
    data, runs_dir, eval_dir = out / "data", out / "runs", out / "eval"

    with pipe.stage("generate", f"{budget.train_episodes} expert demonstrations per task "
                    f"({', '.join(tasks)}) at {budget.width}x{budget.height}") as stage:
        generate_demonstrations(stage, data, list(tasks), budget.train_episodes, workers=cfg.workers,
                                seed=cfg.seed, height=budget.height, width=budget.width,
                                noise=budget.noise, command=" ".join(["daa", *sys.argv[1:]]),
                                progress=progress, variations=list(cfg.variations) or None)
    lengths = [n for group in training_facts(data).lengths.values() for n in group]
    data_facts = {"episodes": len(lengths), "frames": sum(lengths)}

    def plan_doc(plan: RunPlan | None) -> dict:
        return _plan_doc(run_config(budget, plan, runs_dir, cfg.train_seed),
                         "gaze" if plan is None else "policy", data_facts, budget.train_steps)

    jobs = {"gaze": (runs_dir / "gaze", plan_doc(None))}
    jobs |= {p.name: (runs_dir / p.name, plan_doc(p)) for p in exp.runs if p.trainer == "daa"}
    peers = {p.name: (runs_dir / p.name, p.trainer) for p in exp.runs if p.trainer != "daa"}
    with pipe.stage("train", f"training {len(exp.runs)} policies and the gaze predictor in {runs_dir}") as stage:
        if peers:
            from daa.peers import lerobot_bin

            lerobot_bin("lerobot-train")  # before any training: the peers need the side env
        if all_finished(run for run, _doc in jobs.values()) and all_finished(r for r, _k in peers.values()):
            stage.reused()
        trained = train_runs(jobs, data, cfg.device, cfg.workers, progress)
        from daa.train.checkpoint import link_gaze_run

        for run, doc in jobs.values():
            if doc["part"] == "policy":
                link_gaze_run(run, runs_dir / "gaze")
        if peers:
            trained |= _train_peers(peers, trained, budget, data, runs_dir, cfg.device, cfg.train_seed)

    with pipe.stage("eval", "evaluating every agent on the same held-out seeds") as stage:
        gaze_run = str(runs_dir / "gaze")
        agents = []  # (task, agent spec)
        for agent in exp.agents:
            for task, run in agent.runs:
                if run in peers:
                    from daa.peers import policy_dir

                    spec = AgentSpec(agent.name, "lerobot", str(policy_dir(runs_dir / run)))
                else:
                    spec = AgentSpec(agent.name, "daa", str(runs_dir / run), gaze_run=gaze_run)
                agents.append((task, spec))
        plan = plan_evaluation([a for _t, a in agents], exp.tasks or tasks,
                               cfg.eval_episodes or budget.eval_episodes, experiments=exp.variations,
                               seed_base=EVAL_SEED_BASE if cfg.seed_base is None else cfg.seed_base,
                               horizon=budget.max_steps, data=data, workers=cfg.workers,
                               videos=cfg.videos, device=cfg.device)
        parts = [(eval_dir / a.name / ("" if task == "*" else task), a,
                  [s for s in plan.specs if task in ("*", s.task)]) for task, a in agents]
        if cfg.expert:
            parts.append((eval_dir / "expert", AgentSpec("expert", "expert"), plan.specs))
        evaluated = [_evaluate_part(out / cfg.name, folder, agent, chosen, plan.runner, progress)
                     for folder, agent, chosen in parts]
        results = [r for found, _new in evaluated for r in found]
        if not any(new for _found, new in evaluated):
            stage.reused()  # every agent's episodes were there: its seconds are an earlier run's

    with pipe.stage("report", "writing results.json, table.md and report.md", resumes=False):
        doc = write_outputs(out / cfg.name, results, exp, cfg, budget, trained)
    print((out / cfg.name / "table.md").read_text())
    return doc


def _train_peers(peers: dict[str, tuple[Path, str]], trained: dict[str, dict], budget: Budget,
                 data: Path, runs_dir: Path, device: str, seed: int) -> dict[str, dict]:
    """LeRobot's policies, each for the seconds the DAA side (its gaze predictor and policy)
    trained, measured as steps x batch / samples per second (the smoke budget: its steps)."""
    from daa.peers import train_peers

    batch = run_config(budget, RunPlan("daa"), runs_dir).train.batch_size
    budget_s = None
    if budget.train_steps is None:
        budget_s = sum(t["steps"] * DaaConfig.from_dict(json.loads((runs_dir / n / "config.json")
                                                                   .read_text())).train.batch_size
                       / t["samples_per_s"] for n, t in trained.items() if n in ("gaze", "daa"))
    limit = f"{budget_s / 60:.0f} min of training each, DAA's" if budget_s else f"{budget.train_steps} steps"
    print(f"      LeRobot's {', '.join(k for _, k in peers.values())} with lerobot-train: {limit}", flush=True)
    return train_peers(peers, data, budget_s, budget.train_steps or 10**7, batch, budget.peer_save_every,
                       budget.height, budget.width, device, seed)


def _evaluate_part(report: Path, folder: Path, agent, specs: list, runner, progress: bool) -> tuple[list, bool]:
    """(one agent's episodes, whether they were run now rather than reused from `folder`,
    which holds them when it holds exactly these), video paths made relative to the
    folder of the experiment's report."""
    from daa.eval.results import load_results
    from daa.eval.runner import evaluate

    plan = {"agent": agent.name, "run": agent.run_dir, "gaze_run": agent.gaze_run,
            "episodes": [s.to_dict() for s in specs]}
    results = None
    if (folder / "results.json").is_file():
        done, meta = load_results(folder)
        if meta.get("plan") == plan:
            results = done
    ran = results is None
    if ran:
        results = evaluate([agent], specs, runner, folder, {"plan": plan}, progress=progress)
    prefix = Path(os.path.relpath(folder, report)).as_posix()
    return [replace(r, video=f"{prefix}/{r.video}") if r.video else r for r in results], ran


def write_outputs(out: Path, results: list, exp: Experiment, cfg: ExperimentConfig, budget: Budget,
                  trained: dict[str, dict]) -> dict:
    """results.json, table.md, report.md (with figures) and experiment.json in `out` (DIR/NAME)."""
    from dataclasses import asdict

    from daa.eval.metrics import group_rates, paired, rate_of, value_of
    from daa.eval.report import EXPERIMENT_KEY, render_report
    from daa.eval.results import save_results
    from daa.eval.stages import StageSettings, failure_stages

    meta = {"experiment": cfg.name, "budget": cfg.budget, "image size": f"{budget.height}x{budget.width}",
            "training data": str(out.parent / "data"), "gaze predictor": str(out.parent / "runs" / "gaze"),
            "agents": ", ".join(a.name for a in exp.agents), "training seed": cfg.train_seed}
    stages = failure_stages(results, StageSettings(budget.width, budget.height)) \
        if any(r.agent == "expert" for r in results) else {}
    save_results(out, results, meta, stages)
    render_report(out)
    agents = [a.name for a in exp.agents] + (["expert"] if cfg.expert else [])
    by_agent = {a: [r for r in results if r.agent == a] for a in agents}
    groups = list(dict.fromkeys(r.task_group for r in results))
    first = agents[0]
    seed = f" --train-seed {cfg.train_seed}" if cfg.train_seed else ""
    lines = [f"# `daa experiment {cfg.name} --budget {cfg.budget}{seed}`", "",
             "| agent | overall | " + " | ".join(groups) + f" | against {first} (gained / lost, sign test) |",
             "|---|---|" + "---|" * len(groups) + "---|"]
    comparison = {}
    for a in agents:
        rates = group_rates(by_agent[a], "task_group")
        versus = "-"
        if a != first:
            pair = paired(by_agent[first], by_agent[a])
            comparison[a] = pair.to_dict()
            versus = f"{pair.gained} / {pair.lost}, p = {pair.p:.2f} ({pair.episodes} episodes)"
        cells = [str(rates[g]) if g in rates else "-" for g in groups]
        lines.append(f"| {a} | {rate_of(by_agent[a])} | " + " | ".join(cells) + f" | {versus} |")
    for variation in exp.variations:
        if variation == "default":
            continue
        key = EXPERIMENT_KEY[variation]
        values = list(dict.fromkeys(value_of(r, key) for r in results if r.experiment == variation))
        lines += ["", f"| agent | {' | '.join(values)} |", "|---|" + "---|" * len(values)]
        for a in agents:
            rates = group_rates([r for r in by_agent[a] if r.experiment == variation], key)
            lines.append(f"| {a} | " + " | ".join(str(rates.get(v, "-")) for v in values) + " |")
    lines += ["", "Success rate (successes/trials, 95% Wilson interval); every agent on the same "
              "held-out seeds; the gained / lost column counts the episodes an agent succeeded "
              "in where the first failed and the reverse. Figures and videos: report.md.", ""]
    (out / "table.md").write_text("\n".join(lines))
    doc = {"config": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()},
           "budget": asdict(budget),
           "success": {a: rate_of(by_agent[a]).to_dict() for a in agents},
           "paired_against_first": comparison,
           "training": {n: {k: t.get(k) for k in ("steps", "epochs", "val_loss", "samples_per_s", "stopped")}
                        for n, t in trained.items()}}
    (out / "experiment.json").write_text(json.dumps(doc, indent=1) + "\n")
    return doc


# --- command line -------------------------------------------------------------------------------


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "experiment", help="one of the paper's comparisons: generate, train what is missing, evaluate, table",
        description="Train every agent of a named comparison (reusing finished runs), evaluate them "
        "on the same held-out seeds and write results.json, table.md and report.md.",
    )
    p.add_argument("name", choices=EXPERIMENT_NAMES, help="which comparison")
    p.add_argument("--budget", choices=tuple(BUDGETS), default="smoke",
                   help="smoke (minutes, numbers meaningless), cpu (the reference recipe, hours on "
                   "2 cores) or gpu (default smoke)")
    p.add_argument("--out", type=Path, required=True, help="experiment folder (created; re-run to resume)")
    p.add_argument("--tasks", nargs="+", default=(), metavar="TASK",
                   help="tasks to generate, train on and evaluate (default: the budget's; cpu: grasp bottle)")
    p.add_argument("--eval-episodes", type=int, default=None, help="evaluation episodes per task (default: the budget's)")
    p.add_argument("--seed-base", type=int, default=None, help="first evaluation seed (default 2^31)")
    p.add_argument("--seed", type=int, default=0, help="data generation seed (default 0)")
    p.add_argument("--variations", nargs="+", default=(), metavar="KEY=V1,V2",
                   help="the training data's variations, as daa generate takes them, e.g. "
                   "background=green,yellow,complex,random (default: generate's)")
    p.add_argument("--train-seed", type=int, default=0,
                   help="training seed of every run, DAA's and the peers' (default 0)")
    p.add_argument("--workers", type=int, default=2, help="processes at once (default 2)")
    p.add_argument("--videos", type=int, default=1, help="rollout videos per agent and task (default 1)")
    p.add_argument("--no-expert", action="store_true", help="skip the scripted expert's row")
    p.add_argument("--device", default="cpu", help="torch device (default cpu)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from daa.train.distributed import check_device

    check_device(args.device, "--device")
    cfg = ExperimentConfig(args.name, args.budget, args.out, tasks=tuple(args.tasks),
                           eval_episodes=args.eval_episodes, seed_base=args.seed_base, seed=args.seed,
                           variations=tuple(args.variations), train_seed=args.train_seed,
                           workers=args.workers, expert=not args.no_expert, videos=args.videos,
                           device=args.device)
    from daa.logs import Done

    doc = run_experiment(cfg, progress=not args.no_progress)
    return Done(str(cfg.out / cfg.name), Done.successes(doc["success"]))


__all__ = ["BUDGETS", "EXPERIMENT_NAMES", "Budget", "ExperimentConfig", "RunPlan", "experiment", "run_experiment"]
