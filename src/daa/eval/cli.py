"""`daa eval` and `daa report`: parse, validate, call `daa.eval.runner.evaluate` / `render_report`."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from daa.cliargs import add_horizon_argument, renamed
from daa.errors import ConfigError, UnknownNameError
from daa.eval.experiments import EVAL_SEED_BASE, EXPERIMENTS


def register(subparsers: argparse._SubParsersAction) -> None:
    from daa.eval.agents import AGENT_SYNTAX

    p = subparsers.add_parser(
        "eval", help="evaluate trained runs (and the scripted expert) in the simulator",
        description="Roll out agents through the dual-action controller on evaluation seeds "
        "never used for training data, all on the same seeds; write results.json and "
        "report.md. Each agent renders at the image size and arm stiffness its run learned "
        "from (run.json).",
    )
    p.add_argument("--agent", action="append", default=[], metavar="KIND:NAME=WHAT",
                   help=f"who acts, repeatable: {AGENT_SYNTAX}. expert is the reference row "
                   "that failure stages are measured against; oracle replays --data's "
                   "recordings with their training targets (it must reproduce them)")
    for old, new in (("--run", "daa=RUN"), ("--expert-only", "expert"), ("--no-expert", "(leave out expert)"),
                     ("--oracle", "oracle"), ("--expert-gaze", "expert-gaze:NAME=RUN"),
                     ("--gaze-run", "NAME=RUN@GAZE_RUN"), ("--server", "remote:NAME=URL")):
        renamed(p, old, f"--agent {new}", "agents are chosen by --agent alone")
    for old in ("--height", "--width", "--kp"):
        renamed(p, old, "the run's own", "an agent renders at the size and stiffness its run.json records")
    for old, key in (("--fixation", "fixation_frac"), ("--max-horizon", "max_horizon"),
                     ("--annotator", "annotator")):
        renamed(p, old, f"--controller {key}=...", "the controller's settings")
    p.add_argument("--tasks", nargs="+", default=None, metavar="TASK",
                   help="simulator tasks (default: the six base groups, daa.sim.BASE_TASKS)")
    p.add_argument("--episodes", type=int, default=10, help="episodes per task and variation (default 10)")
    p.add_argument("--experiments", nargs="+", default=["default"], metavar="EXPERIMENT",
                   help=f"named evaluation experiments: {', '.join(EXPERIMENTS)} (default: default)")
    renamed(p, "--variations", "--experiments", "the named evaluation experiments; --variations "
            "KEY=V1,V2 chooses what daa generate draws")
    p.add_argument("--workers", type=int, default=1,
                   help="worker processes, or Ray workers with --ray (default 1)")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="run the episodes on a Ray cluster (pip install 'daa[ray]'): the one at "
                   "ADDRESS, else ray.init()'s (RAY_ADDRESS, or a new one on this machine); the "
                   "same seeds give the process pool's results")
    p.add_argument("--threads", type=int, default=0,
                   help="torch CPU threads per worker (default 0: the cores shared among workers)")
    p.add_argument("--out", type=Path, required=True, help="results folder (created)")
    p.add_argument("--data", type=Path, default=None,
                   help="the training dataset: its seeds are excluded (and the oracle replays it); "
                   "its image size and stiffness are used where no run records its own")
    add_horizon_argument(p, None, "1.5 x the task's longest training episode, else 80")
    p.add_argument("--seed-base", type=int, default=EVAL_SEED_BASE,
                   help=f"first evaluation seed (default {EVAL_SEED_BASE})")
    p.add_argument("--videos", type=int, default=2,
                   help="episodes per agent and task recorded as video (0 none, -1 all; default 2)")
    p.add_argument("--controller", nargs="+", default=[], metavar="KEY=VALUE",
                   help="the controller's settings: " + controller_help())
    p.add_argument("--device", default="cpu", help="torch device of the policy (default cpu)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_eval)

    r = subparsers.add_parser("report", help="(re)write the report of an evaluation folder")
    r.add_argument("dir", type=Path, help="folder holding results.json")
    r.add_argument("--videos", type=int, default=3, help="videos shown per agent and outcome (default 3)")
    r.set_defaults(func=run_report)

    c = subparsers.add_parser("card", help="write a shipped policy folder's model card (README.md)",
                              description="A YAML header, what the model takes and gives, its "
                              "provenance.json and its evaluations, pooled per label.")
    c.add_argument("folder", type=Path, help="a shipped run folder or an export")
    c.add_argument("--eval", action="append", default=[], metavar="LABEL=DIR[,DIR...]",
                   help="evaluation folders whose episodes one row of the table pools (repeatable)")
    c.set_defaults(func=run_card)


def run_card(args: argparse.Namespace) -> int:
    from pathlib import Path

    from daa.eval.card import write_card

    evaluations = {}
    for item in args.eval:
        label, sep, dirs = item.partition("=")
        if not sep or not label or not dirs:
            raise ConfigError(f"--eval {item!r}: expected LABEL=DIR[,DIR...]")
        evaluations[label] = [Path(d) for d in dirs.split(",")]
    print(write_card(args.folder, evaluations))
    return 0


CONTROLLER_KEYS = ("fixation_frac", "max_horizon", "mode_threshold", "ensemble_decay",
                   "fallback_depth", "stereo_matching")
"""The `ControllerConfig` fields `--controller` sets (the fovea side and the vergence hold
come from the policy's training)."""


def controller_help() -> str:
    from daa.eval.controller import ControllerConfig

    d = ControllerConfig()
    return ", ".join(f"{k}={json.dumps(getattr(d, k))}" for k in CONTROLLER_KEYS) + (
        " (fixation_frac=0 follows every gaze prediction and max_horizon=0 executes the whole "
        "global trajectory, as the paper does); annotator=CKPT takes the mode from that "
        "dual-action annotator instead of the fovea rule")


def controller_settings(items: list[str]):
    """`--controller KEY=VALUE ...` as a `ControllerConfig` and the annotator checkpoint
    (empty: the fovea rule); values are JSON, else strings."""
    from daa.config import dataclass_from_dict
    from daa.eval.controller import ControllerConfig

    values, annotator = {}, ""
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not raw:
            raise ConfigError(f"--controller {item!r}: expected KEY=VALUE, e.g. fixation_frac=0")
        if key == "annotator":
            annotator = raw
            continue
        if key not in CONTROLLER_KEYS:
            raise UnknownNameError("--controller key", key, [*CONTROLLER_KEYS, "annotator"])
        try:
            values[key] = json.loads(raw)
        except json.JSONDecodeError:
            values[key] = raw
    try:
        config = dataclass_from_dict(ControllerConfig, values, "--controller")
    except ConfigError as e:
        raise ConfigError(f"--controller: {e}") from None
    if annotator and not Path(annotator).exists():
        raise ConfigError(f"--controller annotator={annotator}: no such checkpoint")
    return config, annotator


def run_eval(args: argparse.Namespace) -> int:
    from daa.eval.agents import AGENT_SYNTAX, parse_agent
    from daa.eval.report import render_report
    from daa.eval.runner import acts_from, evaluate
    from daa.eval.setup import LEARNED, plan_evaluation
    from daa.outdir import prepare_out_dir
    from daa.sim import BASE_TASKS, TASKS
    from daa.train.distributed import check_device

    tasks = args.tasks or list(BASE_TASKS)
    for t in tasks:
        if t not in TASKS:
            raise UnknownNameError("task", t, TASKS)
    agents = [parse_agent(a, str(args.data or "")) for a in args.agent]
    if not agents:
        raise ConfigError(f"give at least one --agent ({AGENT_SYNTAX}), e.g. --agent "
                          "daa=models/reference --agent expert")
    names = [a.name for a in agents]
    if len(set(names)) < len(names):
        raise ConfigError(f"--agent: two agents are named {next(n for n in names if names.count(n) > 1)!r}")
    replaying = any(a.kind == "oracle" for a in agents)
    if replaying and any(a.kind not in ("oracle", "expert") for a in agents):
        raise ConfigError("--agent oracle runs on --data's recorded seeds; only the expert "
                          "can run beside it")
    controller, annotator = controller_settings(args.controller)
    if annotator and any(a.kind == "remote" for a in agents):
        raise ConfigError("--controller annotator: a served policy's controller takes its mode "
                          "from the fovea rule")
    agents = [replace(a, annotator=annotator) if a.kind in LEARNED else a for a in agents]
    for a in agents:
        if a.kind == "lerobot":
            from daa.eval.lerobot_agent import policy_folder

            policy_folder(a.run_dir)  # names the folder that is not one, before anything runs
        if a.kind in LEARNED:
            for run in (a.run_dir, *a.ensemble, *([a.gaze_run] if a.gaze_run else [])):
                if not (Path(run) / "config.json").is_file():
                    raise ConfigError(f"--agent {a.name}: {run}: not a training run folder (no config.json)")
    if args.horizon is not None and args.horizon < 1:
        raise ConfigError(f"--horizon must be >= 1, got {args.horizon}")
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if args.threads < 0:
        raise ConfigError(f"--threads must be >= 0, got {args.threads}")
    check_device(args.device, "--device")
    plan = plan_evaluation(agents, tasks, args.episodes, experiments=args.experiments,
                           seed_base=args.seed_base, horizon=args.horizon, data=args.data,
                           workers=args.workers, threads=args.threads, videos=args.videos,
                           device=args.device, controller=controller, ray_address=args.ray)
    prepare_out_dir(args.out, "--out")
    meta = {"run": ", ".join(acts_from(a) for a in agents if a.kind not in ("expert", "oracle")),
            "mode source": annotator or "fovea rule", **plan.meta}
    results = evaluate(agents, plan.specs, plan.runner, args.out, meta, progress=not args.no_progress)
    report = render_report(args.out)
    summary = {}
    for a in agents:
        rs = [r for r in results if r.agent == a.name]
        summary[a.name] = f"{sum(r.success for r in rs)}/{len(rs)}"
    if replaying:
        summary["label_mismatches"] = sum(r.extra.get("label_mismatches", 0) for r in results)
    print(json.dumps({"results": str(args.out / "results.json"), "report": str(report), **summary}))
    from daa.logs import Done

    return Done(f"{args.out / 'results.json'} and {report}",
                ", ".join(f"{k} {v}" for k, v in summary.items()))


def run_report(args: argparse.Namespace) -> int:
    from daa.eval.report import render_report

    print(render_report(args.dir, args.videos))
    return 0
