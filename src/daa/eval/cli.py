"""`daa eval` and `daa report`: parse, validate, call `daa.eval.runner.evaluate` / `render_report`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from daa.errors import ConfigError, UnknownNameError
from daa.eval.experiments import EVAL_SEED_BASE, EXPERIMENTS


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "eval", help="evaluate a trained run (and the scripted expert) in the simulator",
        description="Roll out a trained policy through the dual-action controller on "
        "evaluation seeds never used for training data; write results.json and report.md.",
    )
    p.add_argument("--run", type=Path, default=None, help="training run folder (omit with --expert-only)")
    p.add_argument("--tasks", nargs="+", default=None, metavar="TASK",
                   help="simulator tasks (default: every task)")
    p.add_argument("--episodes", type=int, default=10, help="episodes per task and variation (default 10)")
    p.add_argument("--variations", nargs="+", default=["default"], metavar="EXPERIMENT",
                   help=f"named experiments: {', '.join(EXPERIMENTS)} (default: default)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--out", type=Path, required=True, help="results folder (created)")
    p.add_argument("--data", type=Path, default=None,
                   help="the training dataset: its image size is used and its seeds are excluded")
    p.add_argument("--height", type=int, default=None, help="rendered image height (default 360 or --data's)")
    p.add_argument("--width", type=int, default=None, help="rendered image width (default 640 or --data's)")
    p.add_argument("--max-steps", type=int, default=80, help="steps before an episode fails (default 80)")
    p.add_argument("--seed-base", type=int, default=EVAL_SEED_BASE,
                   help=f"first evaluation seed (default {EVAL_SEED_BASE})")
    p.add_argument("--videos", type=int, default=2,
                   help="episodes per agent and task recorded as video (0 none, -1 all; default 2)")
    p.add_argument("--annotator", type=Path, default=None,
                   help="annotator checkpoint used as the online mode source (default: fovea rule)")
    p.add_argument("--no-expert", action="store_true", help="skip the scripted expert's reference row")
    p.add_argument("--expert-only", action="store_true", help="evaluate only the scripted expert")
    p.add_argument("--device", default="cpu", help="torch device of the policy (default cpu)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_eval)

    r = subparsers.add_parser("report", help="(re)write the report of an evaluation folder")
    r.add_argument("dir", type=Path, help="folder holding results.json")
    r.add_argument("--videos", type=int, default=3, help="videos shown per agent and outcome (default 3)")
    r.set_defaults(func=run_report)


def dataset_facts(root: Path) -> tuple[tuple[int, int], set[int]]:
    """((height, width), training seeds) of a dataset."""
    from daa.data.reader import DaaDataset

    ds = DaaDataset(root)
    seeds = {m.seed for m in (ds.episode_meta(i) for i in range(ds.num_episodes)) if m.seed is not None}
    return (ds.schema.image_height, ds.schema.image_width), seeds


def run_eval(args: argparse.Namespace) -> int:
    from daa.eval.experiments import check_disjoint, episode_specs
    from daa.eval.report import render_report
    from daa.eval.runner import AgentSpec, RunnerConfig, evaluate
    from daa.sim import TASKS

    tasks = args.tasks or list(TASKS)
    for t in tasks:
        if t not in TASKS:
            raise UnknownNameError("task", t, TASKS)
    if args.expert_only and args.no_expert:
        raise ConfigError("--expert-only and --no-expert exclude each other")
    if args.run is None and not args.expert_only:
        raise ConfigError("--run RUN is required (or --expert-only)")
    if args.run is not None and not (args.run / "config.json").is_file():
        raise ConfigError(f"{args.run}: not a training run folder (no config.json)")
    agents = []
    if not args.expert_only:
        agents.append(AgentSpec("daa", "daa", str(args.run), str(args.annotator or "")))
    if not args.no_expert:
        agents.append(AgentSpec("expert", "expert"))
    specs = episode_specs(tasks, args.episodes, args.variations, args.seed_base)
    size = (360, 640)
    meta: dict = {"run": str(args.run) if args.run else "", "mode source":
                  str(args.annotator) if args.annotator else "fovea rule"}
    if args.data is not None:
        size, seeds = dataset_facts(args.data)
        check_disjoint(specs, seeds)
        meta["training data"] = str(args.data)
    height, width = args.height or size[0], args.width or size[1]
    config = RunnerConfig(height=height, width=width, max_steps=args.max_steps, workers=args.workers,
                          videos_per_task=args.videos, device=args.device)
    results = evaluate(agents, specs, config, args.out, meta, progress=not args.no_progress)
    report = render_report(args.out)
    summary = {}
    for a in agents:
        rs = [r for r in results if r.agent == a.name]
        summary[a.name] = f"{sum(r.success for r in rs)}/{len(rs)}"
    print(json.dumps({"results": str(args.out / "results.json"), "report": str(report), **summary}))
    return 0


def run_report(args: argparse.Namespace) -> int:
    from daa.eval.report import render_report

    print(render_report(args.dir, args.videos))
    return 0
