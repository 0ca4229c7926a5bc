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
    from daa.eval.controller import ControllerConfig

    p = subparsers.add_parser(
        "eval", help="evaluate a trained run (and the scripted expert) in the simulator",
        description="Roll out a trained policy through the dual-action controller on "
        "evaluation seeds never used for training data; write results.json and report.md.",
    )
    p.add_argument("--run", type=Path, default=None,
                   help="training run folder (omit with --expert-only, --oracle or --agent)")
    p.add_argument("--agent", action="append", default=[], metavar="NAME=RUN[+RUN2...][@GAZE_RUN]",
                   help="another trained run, evaluated as agent NAME on the same seeds, "
                   "looking with GAZE_RUN's gaze predictor when given; RUN+RUN2 averages the "
                   "policies of runs trained alike; lerobot:NAME=FOLDER a policy lerobot-train "
                   "wrote (ACT, Diffusion Policy; run in .venv-lerobot) (repeatable; with --run "
                   "its agent is named daa)")
    p.add_argument("--tasks", nargs="+", default=None, metavar="TASK",
                   help="simulator tasks (default: the six base groups, daa.sim.BASE_TASKS)")
    p.add_argument("--episodes", type=int, default=10, help="episodes per task and variation (default 10)")
    p.add_argument("--experiments", nargs="+", default=["default"], metavar="EXPERIMENT",
                   help=f"named evaluation experiments: {', '.join(EXPERIMENTS)} (default: default)")
    renamed(p, "--variations", "--experiments", "the named evaluation experiments; --variations "
            "KEY=V1,V2 chooses what daa generate draws")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--threads", type=int, default=0,
                   help="torch CPU threads per worker (default 0: the cores shared among workers)")
    p.add_argument("--out", type=Path, required=True, help="results folder (created)")
    p.add_argument("--data", type=Path, default=None,
                   help="the training dataset: its image size is used and its seeds are excluded")
    p.add_argument("--height", type=int, default=None, help="rendered image height (default 360 or --data's)")
    p.add_argument("--width", type=int, default=None, help="rendered image width (default 640 or --data's)")
    p.add_argument("--kp", type=float, default=None, metavar="KP",
                   help="stiffness of the simulated arms (default: --data's, else the simulator's)")
    add_horizon_argument(p, None, "1.5 x the task's longest training episode, else 80")
    p.add_argument("--seed-base", type=int, default=EVAL_SEED_BASE,
                   help=f"first evaluation seed (default {EVAL_SEED_BASE})")
    p.add_argument("--videos", type=int, default=2,
                   help="episodes per agent and task recorded as video (0 none, -1 all; default 2)")
    p.add_argument("--annotator", type=Path, default=None,
                   help="annotator checkpoint used as the online mode source (default: fovea rule)")
    p.add_argument("--no-expert", action="store_true", help="skip the scripted expert's reference row")
    p.add_argument("--expert-only", action="store_true", help="evaluate only the scripted expert")
    p.add_argument("--oracle", action="store_true",
                   help="replay --episodes recorded episodes per task of --data (their own seeds "
                   "and variations) with their ground-truth training targets through the "
                   "controller, beside the expert: must reproduce the recordings")
    p.add_argument("--expert-gaze", action="store_true",
                   help="also evaluate each trained run with the scripted expert's gaze in "
                   "place of its gaze predictor (agent NAME-expert-gaze): what then fails is "
                   "the policy's")
    p.add_argument("--fixation", type=float, default=ControllerConfig.fixation_frac,
                   metavar="FRAC",
                   help="hold the learned policy's gaze while predictions stay within FRAC of "
                   f"the fovea side (default {ControllerConfig.fixation_frac}; 0: follow every "
                   "prediction, the paper)")
    p.add_argument("--max-horizon", type=int, default=ControllerConfig.max_horizon, metavar="N",
                   help="execute at most N steps of a global trajectory before asking the policy "
                   f"for a new one (default {ControllerConfig.max_horizon}; 0: the whole "
                   "trajectory, the paper's ballistic reach)")
    p.add_argument("--device", default="cpu", help="torch device of the policy (default cpu)")
    p.add_argument("--gaze-run", type=Path, default=None, metavar="RUN",
                   help="look with the gaze predictor of this run (for runs trained with `daa "
                   "train policy` alone, or several policies under one gaze predictor)")
    p.add_argument("--server", default=None, metavar="URL",
                   help="evaluate the policy `daa serve` serves at URL (ws://HOST:PORT/?token=...) "
                   "as agent daa, its controller remote: the same seeds give the in-process outcomes")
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


def run_eval(args: argparse.Namespace) -> int:
    from daa.data.facts import training_facts
    from daa.eval.agents import AgentSpec, parse_agent
    from daa.eval.controller import ControllerConfig
    from daa.eval.experiments import (
        check_disjoint,
        episode_specs,
        replay_specs,
        task_horizons,
    )
    from daa.eval.report import render_report
    from daa.eval.runner import RunnerConfig, evaluate
    from daa.outdir import prepare_out_dir
    from daa.sim import BASE_TASKS, TASKS
    from daa.train.distributed import check_device

    tasks = args.tasks or list(BASE_TASKS)
    for t in tasks:
        if t not in TASKS:
            raise UnknownNameError("task", t, TASKS)
    if args.expert_only and args.no_expert:
        raise ConfigError("--expert-only and --no-expert exclude each other")
    if args.oracle and (args.data is None or args.run is not None or args.expert_only):
        raise ConfigError("--oracle replays --data DATA; it takes no --run or --expert-only")
    if args.expert_gaze and (args.oracle or args.expert_only):
        raise ConfigError("--expert-gaze runs trained runs with the expert's gaze; it takes --run "
                          "or --agent, not --oracle or --expert-only")
    named = [parse_agent(a) for a in args.agent]
    if args.oracle and named:
        raise ConfigError("--oracle replays --data DATA; it takes no --agent")
    if args.server is not None and (args.run is not None or args.oracle or args.expert_only
                                    or args.annotator is not None or args.gaze_run is not None
                                    or args.expert_gaze):
        raise ConfigError("--server evaluates the served policy as agent daa; it takes --agent and "
                          "--data, not --run, --oracle, --expert-only, --annotator, --gaze-run or "
                          "--expert-gaze")
    if args.run is None and not (args.expert_only or args.oracle or named or args.server):
        raise ConfigError("--run RUN is required (or --agent NAME=RUN, --server URL, --expert-only, "
                          "or --oracle --data DATA)")
    if args.gaze_run is not None and (args.oracle or args.expert_only):
        raise ConfigError("--gaze-run gives trained runs a gaze predictor; it takes --run or "
                          "--agent, not --oracle or --expert-only")
    gaze_run = [args.gaze_run] if args.gaze_run is not None else []
    own_gaze = [Path(a.gaze_run) for a in named if a.gaze_run]
    for a in named:
        if a.kind == "lerobot":
            from daa.eval.lerobot_agent import policy_folder

            policy_folder(a.run_dir)  # names the folder that is not one, before anything runs
    daa_runs = [Path(a.run_dir) for a in named if a.kind == "daa"]
    for run in ([args.run] if args.run is not None else []) + daa_runs + gaze_run + own_gaze:
        if not (run / "config.json").is_file():
            raise ConfigError(f"{run}: not a training run folder (no config.json)")
    if args.horizon is not None and args.horizon < 1:
        raise ConfigError(f"--horizon must be >= 1, got {args.horizon}")
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if args.max_horizon < 0:
        raise ConfigError(f"--max-horizon must be >= 0, got {args.max_horizon}")
    check_device(args.device, "--device")
    prepare_out_dir(args.out, "--out")
    agents = []
    if args.oracle:
        agents.append(AgentSpec("oracle", "oracle", data_dir=str(args.data)))
    elif not args.expert_only:
        if args.run is not None:
            agents.append(AgentSpec("daa", "daa", str(args.run), annotator=str(args.annotator or "")))
        if args.server is not None:
            agents.append(AgentSpec("daa", "remote", server=args.server))
        agents += [replace(a, annotator=str(args.annotator or "")) for a in named]
        if args.gaze_run is not None:  # the agent's own @GAZE_RUN wins
            agents = [a if a.gaze_run or a.kind != "daa" else replace(a, gaze_run=str(args.gaze_run))
                      for a in agents]
        if args.expert_gaze:
            agents += [replace(a, name=f"{a.name}-expert-gaze", kind="expert-gaze") for a in list(agents)
                       if a.kind == "daa"]
    if not args.no_expert:
        agents.append(AgentSpec("expert", "expert"))
    size, kp = (360, 640), None
    served = [args.server.split("?")[0]] if args.server else []  # never the token
    meta: dict = {"run": str(args.run) if args.run else ", ".join([a.run_dir for a in named] + served),
                  "mode source":
                  str(args.annotator) if args.annotator else "fovea rule"}
    if args.gaze_run is not None:
        meta["gaze predictor"] = str(args.gaze_run)
    horizons: dict[str, int] = {}
    facts = training_facts(args.data) if args.data is not None else None
    if facts is not None:
        meta["training data"] = str(args.data)
    facts = _facts_to_evaluate_with(agents, facts, args)
    if facts is not None:
        size, kp = facts.size, facts.controller_kp
        horizons = task_horizons(facts.lengths)
    if args.horizon is not None:
        horizons = dict.fromkeys(tasks, args.horizon)
    if args.oracle:
        from daa.data.reader import DaaDataset

        specs = replay_specs(DaaDataset(args.data), tasks, args.episodes)
    else:
        specs = episode_specs(tasks, args.episodes, args.experiments, args.seed_base, horizons)
        if facts is not None:
            check_disjoint(specs, facts.seeds)
    height, width = args.height or size[0], args.width or size[1]
    kp = args.kp if args.kp is not None else (kp if kp is not None else RunnerConfig.controller_kp)
    if kp <= 0:
        raise ConfigError(f"--kp must be positive, got {kp}")
    meta["arm stiffness (kp)"] = kp
    if args.threads < 0:
        raise ConfigError(f"--threads must be >= 0, got {args.threads}")
    config = RunnerConfig(height=height, width=width, controller_kp=kp, workers=args.workers,
                          torch_threads=args.threads,
                          videos_per_task=args.videos, device=args.device,
                          controller=ControllerConfig(fixation_frac=args.fixation,
                                                      max_horizon=args.max_horizon))
    meta["fixation hold"] = args.fixation
    meta["global steps per plan"] = args.max_horizon or "all"
    results = evaluate(agents, specs, config, args.out, meta, progress=not args.no_progress)
    report = render_report(args.out)
    summary = {}
    for a in agents:
        rs = [r for r in results if r.agent == a.name]
        summary[a.name] = f"{sum(r.success for r in rs)}/{len(rs)}"
    if args.oracle:
        summary["label_mismatches"] = sum(r.extra.get("label_mismatches", 0) for r in results)
    print(json.dumps({"results": str(args.out / "results.json"), "report": str(report), **summary}))
    from daa.logs import Done

    return Done(f"{args.out / 'results.json'} and {report}",
                ", ".join(f"{k} {v}" for k, v in summary.items()))


def run_report(args: argparse.Namespace) -> int:
    from daa.eval.report import render_report

    print(render_report(args.dir, args.videos))
    return 0


def _facts_to_evaluate_with(agents, data_facts, args):
    """The facts of what the agents learned from: their runs' own (`run.json`'s `data`, a
    LeRobot policy's image size), checked against `--data`'s; None when nothing records
    them (then a warning: the default size may not be the policy's)."""
    import sys

    from daa.data.facts import TrainingFacts, run_facts

    learned = {}
    for a in agents:
        if a.kind in ("daa", "expert-gaze"):
            f = run_facts(a.run_dir)
        elif a.kind == "lerobot":
            from daa.eval.lerobot_agent import trained_size

            size = trained_size(a.run_dir)
            f = TrainingFacts(size, frozenset(), {}) if size else None
        else:
            continue
        if f is not None:
            learned[a.run_dir] = f
    explicit = args.height is not None or args.width is not None
    sizes = {f.size for f in learned.values()}
    if len(sizes) > 1 and not explicit:
        listed = ", ".join(f"{run} {f.size[1]}x{f.size[0]}" for run, f in learned.items())
        raise ConfigError(f"the agents were trained at different image sizes ({listed}): evaluate "
                          "them apart, or render one size for all with --height and --width")
    if data_facts is not None:
        for run, f in learned.items():
            if f.size != data_facts.size and not explicit:
                raise ConfigError(f"--data {args.data} holds {data_facts.size[1]}x{data_facts.size[0]} images, "
                                  f"but {run} was trained at {f.size[1]}x{f.size[0]}: give the data it "
                                  "learned from, or --height and --width to render another size")
        return data_facts
    if learned:
        return next(iter(learned.values()))
    needs_size = any(a.kind in ("daa", "expert-gaze", "remote") for a in agents)
    if needs_size and not explicit:
        print("warning: no run here records the image size it was trained at (runs trained before "
              "run.json kept it): rendering 640x360; give --data or --height and --width",
              file=sys.stderr)
    return None
