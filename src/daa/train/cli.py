"""`daa train gaze|policy|all`: parse, validate, call `daa.train.train`."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from daa.cliargs import add_ablation_argument, overrides, renamed
from daa.config import PRESETS, RECIPES, DaaConfig, config_named
from daa.errors import ConfigError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train", help="train the gaze predictor, the policy or both",
        description="Train on a dataset; under torchrun every process runs this command.",
    )
    p.add_argument("part", choices=("gaze", "policy", "all"), help="which network(s) to train")
    p.add_argument("--config", default="tiny",
                   help=f"preset ({', '.join(PRESETS)}), recipe ({', '.join(RECIPES)}) or a config "
                   "JSON file (default tiny)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="override one config field, e.g. --set train.batch_size=4 (repeatable)")
    add_ablation_argument(p)
    p.add_argument("--data", required=True, type=Path, help="dataset folder")
    p.add_argument("--out", required=True, type=Path, help="run folder (created)")
    p.add_argument("--tasks", nargs="+", default=None, metavar="TASK",
                   help="only these task groups, as daa generate names them (task-specific models; "
                   "default: every group)")
    p.add_argument("--instructions", nargs="+", default=None, metavar="PATTERN",
                   help="only these instructions (exact, or shell patterns like '*red nut*'; "
                   "default: every one)")
    renamed(p, "--task-groups", "--tasks", "task groups, as in every command")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly")
    p.add_argument("--init-from", type=Path, default=None, metavar="RUN",
                   help="start from this run's weights (fine-tuning; same architecture): "
                   "sets train.init_from")
    p.add_argument("--epochs", type=int, default=None, help="override train.epochs")
    p.add_argument("--train-steps", type=int, default=None, metavar="STEPS",
                   help="stop (with a checkpoint) after this many optimiser steps in total "
                   "(default: all epochs)")
    renamed(p, "--max-steps", "--train-steps", "optimiser steps; an episode's length is --horizon")
    p.add_argument("--device", default=None, help="cpu, cuda or cuda:N (default: cuda if present)")
    p.add_argument("--views-dir", type=Path, default=None,
                   help="keep training views here instead of ~/.cache/daa/views ($DAA_VIEWS_CACHE)")
    p.add_argument("--workers", type=int, default=None, help="override train.num_workers")
    p.add_argument("--threads", type=int, default=0,
                   help="torch CPU threads per process (0 = torch's default; 1 on a shared CPU)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)

    v = subparsers.add_parser(
        "views", help="build the training views of a dataset for a config (before torchrun)",
        description="Decode and crop a dataset once into the training-view store that "
                    "`daa train` with the same config reuses.",
    )
    v.add_argument("--config", default="tiny", help="preset, recipe or config JSON file (default tiny)")
    v.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="override one config field, as daa train takes it (repeatable)")
    add_ablation_argument(v)
    v.add_argument("--data", required=True, type=Path, help="dataset folder")
    v.add_argument("--views-dir", type=Path, default=None, help="store here instead of ~/.cache/daa/views ($DAA_VIEWS_CACHE)")
    v.add_argument("--workers", type=int, default=0, help="decoding processes (0 = this one)")
    v.add_argument("--no-progress", action="store_true", help="no progress bar")
    v.set_defaults(func=run_views)


def check_resume_overrides(cfg: DaaConfig, out: Path, assignments: list[str]) -> None:
    """A resume continues with the run's own config.json: `--set` values that agree with it
    are fine (the same command line again), one that differs is refused, not ignored."""
    saved_file = out / "config.json"
    if not saved_file.is_file():
        return  # nothing to resume: train names that
    saved = DaaConfig.from_json(saved_file).to_dict()
    new = cfg.to_dict()
    for item in assignments:
        key = item.partition("=")[0].strip()
        want, had = new, saved
        for name in key.split("."):  # a path `section.field` or `section.part.field`
            want, had = want[name], had[name]
        if want != had:
            raise ConfigError(f"--resume continues {saved_file} ({key} = {had!r}); --set {item} "
                              "would be ignored: start a new run to change the config")


def check_workers(workers: int | None) -> None:
    if workers is not None and workers < 0:
        raise ConfigError(f"--workers must be >= 0 (0 = load in the training process), got {workers}")


def run(args: argparse.Namespace) -> int:
    from daa.outdir import prepare_out_dir
    from daa.train.distributed import check_device
    from daa.train.trainer import train

    # Flags first, before the config, the dataset or the output folder are touched.
    if args.threads < 0:
        raise ConfigError(f"--threads must be >= 0, got {args.threads}")
    if args.train_steps is not None and args.train_steps <= 0:
        raise ConfigError(f"--train-steps must be positive, got {args.train_steps}")
    check_workers(args.workers)
    check_device(args.device, "--device")
    if args.init_from is not None and not (args.init_from / "config.json").is_file():
        raise ConfigError(f"--init-from {args.init_from}: not a training run folder (no config.json)")
    cfg = config_named(args.config, args.part).override(overrides(args))
    if args.init_from is not None:
        cfg.train.init_from = str(args.init_from)
    if args.resume and overrides(args):
        check_resume_overrides(cfg, args.out, overrides(args))
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    created = not os.path.lexists(args.out)
    if not args.resume or not created:  # a resume of nothing is train's error to name
        prepare_out_dir(args.out, "--out")
    try:
        result = train(
            cfg, args.data, args.out, args.part, tasks=args.instructions, task_groups=args.tasks,
            resume=args.resume, epochs=args.epochs, max_steps=args.train_steps, device=args.device,
            views_dir=args.views_dir, num_workers=args.workers, progress=not args.no_progress,
        )
    except BaseException:
        if created and args.out.is_dir() and not any(args.out.iterdir()):
            args.out.rmdir()  # a run that failed before writing anything leaves no folder
        raise
    if int(os.environ.get("RANK", "0")) != 0:  # one summary line per torchrun job
        return 0
    print(json.dumps({"run": str(result.run_dir), "steps": result.steps, "stopped": result.stopped,
                      "train_loss": result.train_loss.get("total"),
                      "val_loss": (result.val_loss or {}).get("total"),
                      "samples_per_s": round(result.samples_per_s, 2)}))
    from daa.logs import Done

    val = (result.val_loss or {}).get("total")
    return Done(str(result.run_dir), f"{result.steps} steps ({result.stopped}), validation loss "
                f"{'-' if val is None else f'{val:.4g}'}, {result.samples_per_s:.1f} samples/s")


def run_views(args: argparse.Namespace) -> int:
    from daa.data.reader import DaaDataset
    from daa.data.views import ViewStore, build_views
    from daa.train.trainer import view_settings

    check_workers(args.workers)
    cfg = config_named(args.config).override(overrides(args))
    path = build_views(DaaDataset(args.data), view_settings(cfg), args.views_dir, progress=not args.no_progress,
                       workers=args.workers)
    store = ViewStore(path)
    print(json.dumps({"views": str(path), "frames": store.num_frames, "episodes": store.num_episodes}))
    from daa.logs import Done

    return Done(str(path), f"{store.num_episodes} episodes, {store.num_frames} frames")
