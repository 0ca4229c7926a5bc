"""`daa annotate-train`, `daa annotate`, `daa annotate-eval`: thin wrappers of the library.

    daa annotate-train --data DATA --out CKPT [--preset small] [--label-frac 0.03] [--steps N]
    daa annotate --model CKPT --data DATA --out NEW_DATA
    daa annotate-eval --model CKPT --data DATA [--out DIR]   (scores.json, labels.png)
"""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from pathlib import Path

from daa.cliargs import renamed
from daa.config import ANNOTATOR_INPUTS, ANNOTATOR_PRESETS, annotator_preset
from daa.errors import ConfigError
from daa.logs import Done


def register(subparsers: argparse._SubParsersAction) -> None:
    tr = subparsers.add_parser("annotate-train", help="train the dual-action annotator on a "
                               "labelled fraction of a dataset")
    tr.add_argument("--data", required=True, help="dataset folder")
    tr.add_argument("--out", required=True, help="checkpoint folder (resumed when present)")
    tr.add_argument("--config", default="small", choices=ANNOTATOR_PRESETS,
                    help="annotator preset (default small)")
    renamed(tr, "--preset", "--config", "the annotator preset, named as daa train names a config")
    tr.add_argument("--inputs", choices=ANNOTATOR_INPUTS, help="override the preset's inputs")
    tr.add_argument("--label-frac", type=float, default=0.03,
                    help="fraction of episodes used as human labels (default 0.03, min 1 episode)")
    tr.add_argument("--label-seed", type=int, default=0,
                    help="seed of the draw of the labelled episodes (default 0)")
    tr.add_argument("--train-steps", type=int, default=400, metavar="STEPS",
                    help="optimiser steps (default 400)")
    renamed(tr, "--steps", "--train-steps", "optimiser steps, as daa train names them")
    tr.add_argument("--batch", type=int, default=4, help="clips per step (default 4)")
    tr.add_argument("--lr", type=float, default=1e-3, help="learning rate (default 0.001)")
    tr.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    tr.add_argument("--jitter", type=float, default=0.05, help="fovea shift std (fraction of its side; default 0.05)")
    tr.add_argument("--color", type=float, default=0.0, help="colour jitter strength per clip")
    tr.add_argument("--lighting", type=float, default=0.0, help="lighting jitter strength per clip")
    tr.add_argument("--workers", type=int, default=0, help="view-decoding processes (default 0: this one)")
    tr.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override an annotator config field (JSON value), e.g. window=16")
    tr.add_argument("--views-dir", help="where training views are cached (default: ~/.cache/daa/views, $DAA_VIEWS_CACHE)")
    tr.add_argument("--device", default="auto", help="torch device (default auto: cuda if present)")
    tr.add_argument("--tensorboard", action="store_true", help="also log to OUT/tb")
    tr.add_argument("--no-resume", action="store_true", help="start over even if --out has a checkpoint")
    tr.add_argument("--threads", type=int, default=0,
                    help="torch CPU threads (default 0: torch's own)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bars")
    tr.set_defaults(func=run_train)

    an = subparsers.add_parser("annotate", help="write a copy of a dataset with predicted "
                               "dual-action labels for its unlabelled episodes")
    an.add_argument("--model", required=True, help="annotator checkpoint folder")
    an.add_argument("--data", required=True, help="input dataset (left untouched)")
    an.add_argument("--out", required=True, help="new dataset folder (resumed when present)")
    an.add_argument("--threshold", type=float, default=0.5, help="p(local) at or above = local (default 0.5)")
    an.add_argument("--min-run", type=int, default=1, help="drop label runs shorter than this (default 1)")
    an.add_argument("--device", default="auto", help="torch device (default auto: cuda if present)")
    an.add_argument("--threads", type=int, default=0,
                    help="torch CPU threads (default 0: torch's own)")
    an.add_argument("--no-progress", action="store_true", help="no progress bar")
    an.set_defaults(func=run_annotate)

    ev = subparsers.add_parser("annotate-eval", help="score an annotator against ground-truth labels")
    ev.add_argument("--model", required=True, help="annotator checkpoint folder")
    ev.add_argument("--data", required=True, help="dataset with ground-truth labels")
    ev.add_argument("--out", help="folder for scores.json and labels.png (default: the checkpoint)")
    ev.add_argument("--episodes", help="comma-separated episodes (default: the unlabelled ones)")
    ev.add_argument("--plot", type=int, default=4, help="episodes to plot (0: no plot; default 4)")
    ev.add_argument("--threshold", type=float, default=0.5, help="p(local) at or above = local (default 0.5)")
    ev.add_argument("--min-run", type=int, default=1, help="drop label runs shorter than this (default 1)")
    ev.add_argument("--views-dir", help="where training views are cached (default: ~/.cache/daa/views, $DAA_VIEWS_CACHE)")
    ev.add_argument("--device", default="auto", help="torch device (default auto: cuda if present)")
    ev.add_argument("--threads", type=int, default=0,
                    help="torch CPU threads (default 0: torch's own)")
    ev.add_argument("--no-progress", action="store_true", help="no progress bars")
    ev.set_defaults(func=run_eval)


def _override(cfg, assignments: list[str]):
    from daa.annotate.checkpoint import config_from_dict

    d = {f.name: getattr(cfg, f.name) for f in fields(cfg)}
    for item in assignments:
        key, sep, raw = item.partition("=")
        if not sep or key not in d:
            raise ConfigError(f"--set {item!r}: expected FIELD=VALUE with FIELD one of {', '.join(d)}")
        try:
            d[key] = json.loads(raw)
        except json.JSONDecodeError:
            d[key] = raw
    try:
        return config_from_dict(d, "--set")
    except Exception as e:  # CheckpointError wording does not fit a command-line value
        raise ConfigError(str(e).removeprefix("--set: ")) from e


def _set_threads(threads: int) -> None:
    if threads < 0:
        raise ConfigError(f"--threads must be >= 0, got {threads}")
    if threads:
        import torch

        torch.set_num_threads(threads)


def run_train(args: argparse.Namespace) -> int:
    _set_threads(args.threads)
    from daa.annotate.train import train_annotator
    from daa.config import AnnotatorTrainConfig

    cfg = annotator_preset(args.config)
    if args.inputs:
        cfg.inputs = args.inputs
    cfg = _override(cfg, args.set)
    tcfg = AnnotatorTrainConfig(label_frac=args.label_frac, label_seed=args.label_seed,
                                steps=args.train_steps, batch_episodes=args.batch, lr=args.lr,
                                seed=args.seed, num_workers=args.workers, jitter=args.jitter,
                                color=args.color, lighting=args.lighting)
    out = train_annotator(args.data, args.out, cfg, tcfg, args.views_dir, args.device,
                          resume=not args.no_resume, tensorboard=args.tensorboard,
                          progress=not args.no_progress)
    meta = json.loads((Path(out) / "annotator.json").read_text())
    return Done(str(out), f"annotator at step {meta['step']}, trained on "
                f"{len(meta['labelled_episodes'])} episode(s): {meta['labelled_episodes'][:10]}")


def run_annotate(args: argparse.Namespace) -> int:
    _set_threads(args.threads)
    from daa.annotate.predict import annotate_dataset

    s = annotate_dataset(args.model, args.data, args.out, args.device, args.threshold, args.min_run,
                         progress=not args.no_progress)
    return Done(str(args.out), f"{s['human']} episode(s) with human labels, {s['predicted']} predicted "
                f"({s['skipped']} already there), {s['changed_frames']} of {s['frames']} frames relabelled")


def run_eval(args: argparse.Namespace) -> int:
    _set_threads(args.threads)
    from daa.annotate.evaluate import evaluate_annotator, plot_episodes, save_result

    episodes = None
    if args.episodes:
        try:
            episodes = [int(x) for x in args.episodes.split(",") if x.strip()]
        except ValueError as e:
            raise ConfigError(f"--episodes {args.episodes!r} is not a comma-separated list of integers") from e
    result = evaluate_annotator(args.model, args.data, episodes, views_dir=args.views_dir,
                                device=args.device, threshold=args.threshold, min_run=args.min_run,
                                progress=not args.no_progress)
    out = Path(args.out or args.model)
    save_result(result, out / "scores.json")
    if args.plot > 0:
        plot_episodes(result, out / "labels.png", args.plot, args.threshold)
    print(f"{len(result['episodes'])} episode(s), inputs {result['inputs']}:")
    for mode, s in result["scores"].items():
        print(f"  {mode:<8} accuracy {s['accuracy']:.3f}  F1(local) {s['f1_local']:.3f}  "
              f"switch MAE {s['switch_mae']:.2f} frames  (switches true {s['true_switches']}, "
              f"predicted {s['pred_switches']})")
    b = result.get("time_baseline")
    if b:
        print(f"  clock-only baseline (local from frame {b['switch_frame']}): accuracy "
              f"{b['accuracy']:.3f}  F1(local) {b['f1_local']:.3f}  switch MAE {b['switch_mae']:.2f} frames")
    if result["overlap_with_training"]:
        print(f"  note: {len(result['overlap_with_training'])} evaluated episode(s) were training ones")
    print(f"wrote {out / 'scores.json'}" + (f" and {out / 'labels.png'}" if args.plot > 0 else ""))
    return 0
