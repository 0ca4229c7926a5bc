"""`daa bench train`: is the input pipeline fast enough to keep the model busy?

For each preset asked for, on a synthetic dataset at the simulator's 360x640:
- views: frames/s of building the training-view store (once per dataset);
- pipeline: samples/s of the training DataLoader alone (views -> jittered crops,
  augmentation, targets), with 0 and `--workers` worker processes;
- raw: samples/s of the same samples made without views (decode both full frames with
  DaaDataset, resize, crop), the work views save;
- lerobot: samples/s of LeRobotDataset.__getitem__ on the same frames (decodes both
  cameras; no crops yet), where the `.venv-lerobot` side environment exists;
- model: samples/s of training steps (forward, backward, AdamW) on one prepared batch;
- train: samples/s of the full trainer (`daa.train.train`, both networks), first step
  excluded; with a frozen policy backbone (`--set` the demo's recipe) also the policy
  trained alone with the backbone run at every step and with its maps computed once
  (`train.vision_cache`; the one-off computation is not in the rate).
ratio = pipeline / model: above 1 the input pipeline is not the bottleneck.
Numbers depend on the machine and its load; see docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from daa.cliargs import renamed
from daa.config import preset
from daa.data.loader import SampleSettings, StepBatches, TrainingSamples, make_loader
from daa.data.reader import DaaDataset
from daa.data.schema import IMAGE_LEFT, IMAGE_RIGHT, Schema
from daa.data.targets import fill_gaze
from daa.data.views import ViewStore, build_views, view_dir
from daa.fovea import crop_squares, resize_frames

REPO = Path(__file__).resolve().parents[3]
LEROBOT_PYTHON = REPO / ".venv-lerobot" / "bin" / "python"
LEROBOT_SCRIPT = """
import json, sys, time
from lerobot.datasets.lerobot_dataset import LeRobotDataset
root, idx = sys.argv[1], json.loads(sys.argv[2])
ds = LeRobotDataset("bench/daa", root=root, video_backend="pyav")
ds[idx[0]]
t = time.perf_counter()
for i in idx:
    ds[i]
print(json.dumps({"samples_per_s": len(idx) / (time.perf_counter() - t)}))
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--configs", nargs="+", default=["tiny", "small"],
                        help="presets to measure (default tiny small)")
    renamed(parser, "--presets", "--configs", "presets, as --config names one")
    parser.add_argument("--episodes", type=int, default=4, help="episodes in the bench dataset")
    parser.add_argument("--length", type=int, default=40, help="frames per episode")
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--samples", type=int, default=64, help="samples per pipeline measurement")
    parser.add_argument("--steps", type=int, default=4, help="training steps per model measurement")
    parser.add_argument("--batch", type=int, default=None, help="batch size (default: the preset's)")
    parser.add_argument("--workers", type=int, default=2, help="loader workers for the second run")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (0 = default)")
    parser.add_argument("--device", default=None, help="cpu or cuda (default: cuda if present)")
    parser.add_argument("--no-lerobot", action="store_true", help="skip LeRobot's reader")
    parser.add_argument("--no-train", action="store_true", help="skip the full-trainer run")
    parser.add_argument("--no-model", action="store_true",
                        help="input pipeline only (e.g. the paper preset on a CPU)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help="override a config field of every preset (repeatable), e.g. the demo's "
                        "recipe; with a frozen policy backbone the policy's training is also timed "
                        "with its maps computed once (train.vision_cache)")
    parser.add_argument("--workdir", type=Path, default=None, help="where to write (default: temp)")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")


def _pipeline_rate(samples: TrainingSamples, batch: int, n: int, workers: int) -> float:
    batches = StepBatches(len(samples), batch, epoch=0, seed=0)
    want = max(1, n // batch)
    loader = make_loader(samples, batches, workers)
    it = iter(loader)
    next(it)  # worker start-up excluded
    t = time.perf_counter()
    got = 0
    for _ in range(want):
        try:
            got += len(next(it)["index"])
        except StopIteration:
            break
    return got / (time.perf_counter() - t)


def _raw_rate(ds: DaaDataset, settings, n: int) -> float:
    """Samples made straight from the dataset: decode both frames, resize, crop."""
    rng = np.random.default_rng(0)
    idx = rng.choice(ds.num_frames, size=min(n, ds.num_frames), replace=False)
    side = settings.fovea.side_px(ds.schema.image_width)
    t = time.perf_counter()
    for i in idx:
        f = ds.frame(int(i), cameras=(IMAGE_LEFT, IMAGE_RIGHT))
        g = fill_gaze(f["gaze"][None])
        left, right = f[IMAGE_LEFT][None], f[IMAGE_RIGHT][None]
        resize_frames(left, settings.global_height, settings.global_width)
        crop_squares(left, g[:, :2], side, settings.fovea.size)
        crop_squares(right, g[:, 2:], side, settings.fovea.size)
    return len(idx) / (time.perf_counter() - t)


def _lerobot_rate(root: Path, n: int, total: int) -> float | None:
    if not LEROBOT_PYTHON.is_file():
        return None
    idx = np.random.default_rng(0).choice(total, size=min(n, total), replace=False).tolist()
    proc = subprocess.run([str(LEROBOT_PYTHON), "-c", LEROBOT_SCRIPT, str(root), json.dumps(idx)],
                          capture_output=True, text=True, timeout=900)
    if proc.returncode != 0:
        print(f"lerobot reader failed: {proc.stderr.strip().splitlines()[-1:]}")
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])["samples_per_s"]


def _model_rate(cfg, store: ViewStore, samples: TrainingSamples, batch: int, steps: int,
                device: torch.device, calibration) -> float:
    from daa.models.language import build_language_encoder
    from daa.train.modules import TrainModule
    from daa.train.trainer import _autocast, build_models_weights

    table = build_language_encoder(cfg.language).encode(list(store.tasks))
    gaze, policy = build_models_weights(cfg, ("gaze", "policy"))
    module = TrainModule(gaze, policy, table, samples.normalizer, calibration).to(device).train()
    opt = torch.optim.AdamW(module.parameters(), lr=1e-5)
    autocast, _ = _autocast(cfg, device)
    b = next(iter(make_loader(samples, StepBatches(len(samples), batch, 0, 0), 0)))
    b = {k: v.to(device) for k, v in b.items()}

    def step():
        with autocast():
            loss = module(b)["total"]
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)

    step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    t = time.perf_counter()
    for _ in range(steps):
        step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return steps * batch / (time.perf_counter() - t)


def _train_rate(cfg, root: Path, out: Path, steps: int, device: str | None, part: str = "all") -> float:
    from daa.train import train
    from daa.train.metrics import read_metrics

    shutil.rmtree(out, ignore_errors=True)
    train(cfg, root, out, part, max_steps=steps + 1, device=device, progress=False, tensorboard=False)
    rates = [r["samples_per_s"] for r in read_metrics(out) if r["kind"] == "train"][1:]
    return float(np.median(rates)) if rates else 0.0


def run(args: argparse.Namespace) -> int:
    from daa.data.synthetic import write_sample_dataset

    if args.threads:
        torch.set_num_threads(args.threads)
    from daa.train.distributed import pick_device

    device = pick_device(args.device)
    work = args.workdir or Path(tempfile.mkdtemp(prefix="daa-bench-train-"))
    root = work / "dataset"
    if not (root / "meta").is_dir():
        print(f"writing {args.episodes} x {args.length} frames at {args.height}x{args.width} ...")
        write_sample_dataset(root, episodes=args.episodes, length=args.length,
                             schema=Schema(image_height=args.height, image_width=args.width), progress=True)
    ds = DaaDataset(root)
    results = {"machine": {"device": str(device), "threads": torch.get_num_threads()},
               "frames": ds.num_frames, "presets": {}}
    lerobot = None if args.no_lerobot else _lerobot_rate(root, min(args.samples, 32), ds.num_frames)
    results["lerobot_getitem_samples_per_s"] = lerobot
    for name in args.configs:
        from daa.train.trainer import fit_normalizer, view_settings

        cfg = preset(name)
        if name == "paper" and cfg.language.encoder == "declutr" and not cfg.language.path:
            cfg = cfg.override(["language.encoder=minilm", "language.dim=384"])  # no DeCLUTR offline
        cfg = cfg.override(args.set)
        if args.batch:
            cfg = cfg.override([f"train.batch_size={args.batch}"])
        batch = cfg.train.batch_size
        settings = view_settings(cfg)
        shutil.rmtree(view_dir(root, settings), ignore_errors=True)
        t = time.perf_counter()
        store = ViewStore(build_views(ds, settings, progress=False))
        views_fps = store.num_frames / (time.perf_counter() - t)
        frames = np.arange(store.num_frames)
        nrm = fit_normalizer(store, frames, cfg.policy.local_chunk)
        samples = TrainingSamples(store.path, frames, nrm, SampleSettings(
            jitter=cfg.data.fovea_jitter, color=cfg.data.color_jitter, lighting=cfg.data.lighting_jitter,
            horizon=cfg.policy.horizon, chunk=cfg.policy.local_chunk,
            previous="state" if cfg.policy.velocity else "command"), (cfg.gaze.grid_rows, cfg.gaze.grid_cols))
        r = {
            "batch": batch,
            "views_frames_per_s": views_fps,
            "pipeline_samples_per_s": _pipeline_rate(samples, batch, args.samples, 0),
            f"pipeline_{args.workers}_workers_samples_per_s": _pipeline_rate(samples, batch, args.samples, args.workers),
            "raw_decode_samples_per_s": _raw_rate(ds, settings, min(args.samples, 32)),
        }
        if not args.no_model:
            r["model_samples_per_s"] = _model_rate(cfg, store, samples, batch, args.steps, device, ds.calibration)
        if not args.no_train:
            r["train_samples_per_s"] = _train_rate(cfg, root, work / f"run-{name}", args.steps, args.device)
        if not args.no_train and cfg.policy.backbone.frozen:  # the backbone run live, then once
            live = cfg.override(["data.fovea_jitter=0.0", "train.vision_cache=false"])
            r["policy_train_samples_per_s"] = _train_rate(live, root, work / f"run-{name}-live", args.steps,
                                                          args.device, "policy")
            r["policy_train_cached_vision_samples_per_s"] = _train_rate(
                live.override(["train.vision_cache=true"]), root, work / f"run-{name}-cached", args.steps,
                args.device, "policy")
            r["ratio_cached_over_live"] = (r["policy_train_cached_vision_samples_per_s"]
                                           / r["policy_train_samples_per_s"])
        best_pipe = max(r["pipeline_samples_per_s"], r[f"pipeline_{args.workers}_workers_samples_per_s"])
        if "model_samples_per_s" in r:
            r["ratio_pipeline_over_model"] = best_pipe / r["model_samples_per_s"]
        results["presets"][name] = r
        print(json.dumps({name: {k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()}}))
    if lerobot is not None:
        print(f"lerobot __getitem__ (both cameras decoded, no crops): {lerobot:.1f} samples/s")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    if args.workdir is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0
