"""`daa bench serve`: what a process boundary costs a control step, on localhost.

The same policy and controller answer the same observations (stereo images at the given
size, the left depth, the state) three ways in one run: in process (the reference: no
server at all), through a `daa serve` process with the frames sent as they are, and with
them sent as JPEG. The overhead of a remote step is its median time less the in-process
median. Without `--run`, a tiny run is trained for one step on synthetic frames of that
size (the policy's own cost is not what is measured).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from daa.data.schema import DEPTH_LEFT


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=200, help="timed control steps per way (default 200)")
    parser.add_argument("--height", type=int, default=180, help="image height (default 180)")
    parser.add_argument("--width", type=int, default=320, help="image width (default 320)")
    parser.add_argument("--run", type=Path, default=None, help="a trained run to serve (default: a tiny one)")
    parser.add_argument("--jpeg-quality", type=int, default=90, help="JPEG quality of the compressed way")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads of the policy, in process and in the server alike (default 1: "
                        "on a 2-core machine the robot side and the server share the cores)")


def _tiny_run(root: Path, height: int, width: int) -> Path:
    from daa.config import preset
    from daa.data.schema import Schema
    from daa.data.synthetic import write_sample_dataset
    from daa.train import train

    data = write_sample_dataset(root / "ds", episodes=2, length=8,
                                schema=Schema(image_height=height, image_width=width))
    train(preset("tiny").override(["language.encoder=hash", "language.dim=32", "train.batch_size=2"]),
          data, root / "run", "all", max_steps=1, progress=False, tensorboard=False)
    return root / "run"


def _observations(n: int, height: int, width: int) -> list[dict]:
    rng = np.random.default_rng(0)
    state = np.r_[-0.3, 0.36, 1.06, 0, 1, 0, 1, 0, 0, 1.0, -0.3, -0.36, 1.06, 0, 1, 0, 1, 0, 0, 1.0]
    frames = [rng.integers(0, 255, (height, width, 3), dtype=np.uint8) for _ in range(4)]
    return [{"observation.images.left": frames[k % 4], "observation.images.right": frames[(k + 1) % 4],
             DEPTH_LEFT: np.full((height, width), 900, np.uint16),
             "observation.state": (state + 0.001 * k).astype(np.float32)} for k in range(n)]


def _time(controller, observations) -> np.ndarray:
    import torch

    torch.manual_seed(0)
    controller.reset("grasp the red nut with the right gripper")
    out = []
    for obs in observations:
        t0 = time.perf_counter()
        controller.step(obs)
        out.append(time.perf_counter() - t0)
    return 1e3 * np.asarray(out[5:])  # the first steps warm up


def run(args: argparse.Namespace) -> int:
    import torch

    from daa.deploy.client import RemoteController
    from daa.deploy.protocol import pack
    from daa.eval.agents import AgentSpec, build_agent
    from daa.eval.controller import DualActionController
    from daa.sim.camera import StereoRig, calibration

    torch.set_num_threads(args.threads)
    cal = calibration(StereoRig(), args.width, args.height)
    observations = _observations(args.steps + 5, args.height, args.width)
    with tempfile.TemporaryDirectory(prefix="daa-bench-serve-") as tmp:
        run_dir = args.run or _tiny_run(Path(tmp), args.height, args.width)
        policy = build_agent(AgentSpec("bench", "daa", str(run_dir)), "cpu").policy
        rows = {"in process": _time(DualActionController(policy, cal), observations)}
        server = subprocess.Popen([sys.executable, "-m", "daa.cli", "serve", "--agent", f"bench={run_dir}",
                                   "--port", "0", "--threads", str(args.threads)],
                                  stdout=subprocess.PIPE, text=True)
        try:
            url = server.stdout.readline().split(" at ")[-1].strip()
            for name, quality in (("served, frames as they are", None),
                                  (f"served, frames as JPEG q{args.jpeg_quality}", args.jpeg_quality)):
                remote = RemoteController(url, cal, max_age_s=None, jpeg_quality=quality)
                rows[name] = _time(remote, observations)
                remote.close()
        finally:
            server.terminate()
            server.wait(30)
    sizes = {"served, frames as they are": len(pack({"type": "step", "obs": observations[0]})),
             f"served, frames as JPEG q{args.jpeg_quality}":
                 len(pack({"type": "step", "obs": observations[0]}, args.jpeg_quality))}
    base = float(np.median(rows["in process"]))
    print(f"| {args.width}x{args.height} stereo + depth | step median ms | p95 ms | overhead ms | message KB |")
    print("|---|---|---|---|---|")
    result = {}
    for name, t in rows.items():
        med = float(np.median(t))
        result[name] = {"median_ms": med, "p95_ms": float(np.percentile(t, 95)), "overhead_ms": med - base,
                        "message_bytes": sizes.get(name, 0)}
        kb = f"{sizes[name] / 1024:.0f}" if name in sizes else "-"
        print(f"| {name} | {med:.2f} | {result[name]['p95_ms']:.2f} | {med - base:+.2f} | {kb} |")
    print(json.dumps(result))
    return 0
