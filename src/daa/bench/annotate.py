"""`daa bench annotate`: annotator throughput, offline (frames/s) and streaming (ms/step).

Offline labelling speed decides how long `daa annotate` takes over a large dataset; the
streaming step's latency is what the annotator adds to every 10 Hz control step. Random
inputs at the preset's sizes; the best of `--repeats` runs.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from daa.cliargs import renamed
from daa.config import ANNOTATOR_PRESETS, annotator_preset
from daa.models.annotator import Annotator, AnnotatorStream


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", default="small", choices=ANNOTATOR_PRESETS,
                        help="annotator preset (default small)")
    renamed(parser, "--preset", "--config", "the annotator preset")
    parser.add_argument("--frames", type=int, default=64, help="episode length for offline mode")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="auto")
    parser.add_argument("--threads", type=int, default=0,
                        help="torch CPU threads (0: torch's default; 1 is faster on a busy machine)")
    parser.add_argument("--json", help="also write the numbers to this file")


def _best(fn, repeats: int, sync) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeats):
        sync()
        t = time.perf_counter()
        fn()
        sync()
        best = min(best, time.perf_counter() - t)
    return best


def run(args: argparse.Namespace) -> int:
    from daa.train.distributed import pick_device

    dev = pick_device(args.device)
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    cfg = annotator_preset(args.config)
    model = Annotator(cfg).to(dev).eval()

    def sync():
        if dev.type == "cuda":
            torch.cuda.synchronize()

    t = args.frames
    fovea = torch.randint(0, 256, (1, t, 3, cfg.fovea.size, cfg.fovea.size), dtype=torch.uint8, device=dev)
    glob = torch.randint(0, 256, (1, t, 3, cfg.global_height, cfg.global_width), dtype=torch.uint8,
                         device=dev)
    gaze = torch.rand(1, t, 2, device=dev)
    with torch.no_grad():
        offline = _best(lambda: model(fovea, glob, gaze, mode="offline"), args.repeats, sync)
    stream = AnnotatorStream(model)

    def steps():
        stream.reset()
        for i in range(min(t, cfg.window + 8)):
            stream.step(fovea[:, i], glob[:, i], gaze[:, i])

    n_steps = min(t, cfg.window + 8)
    streaming = _best(steps, args.repeats, sync) / n_steps
    result = {"preset": args.config, "device": str(dev), "inputs": cfg.inputs,
              "parameters": sum(p.numel() for p in model.parameters()),
              "offline_frames_per_s": t / offline, "stream_ms_per_step": 1000 * streaming,
              "torch_threads": torch.get_num_threads()}
    print(f"annotator {args.config} ({cfg.inputs}, {result['parameters']:,} parameters) on {dev}:")
    print(f"  offline   {result['offline_frames_per_s']:8.1f} frames/s ({t}-frame episode)")
    print(f"  streaming {result['stream_ms_per_step']:8.2f} ms/step")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0
