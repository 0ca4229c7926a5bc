"""`daa bench NAME [OPTIONS]`: each benchmark is a module `daa.bench.NAME` with
`add_arguments(parser)` and `run(args) -> int`; this file only lists them.

A benchmark module is imported only when it runs (they import torch, robosuite, PyAV), so
that every other `daa` command starts fast.
"""

from __future__ import annotations

import argparse
import importlib

BENCHMARKS = {
    "dataset": "dataset read/write speed against LeRobot's reader",
    "sim": "simulator steps per second against stock robosuite rendering",
    "model": "model latency, training-step time and foveation FLOPs",
    "train": "input pipeline and training throughput",
    "annotate": "annotator throughput",
    "teleop": "teleoperation latency and frame rate in a headless browser on localhost",
    "serve": "a served policy's per-step overhead on localhost against the same policy in process",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    listing = "; ".join(f"{name}: {text}" for name, text in BENCHMARKS.items())
    bench = subparsers.add_parser(
        "bench",
        help="run a benchmark",
        description=f"Benchmarks ({listing}). `daa bench NAME --help` lists NAME's options.",
    )
    bench.add_argument("benchmark", choices=tuple(BENCHMARKS), metavar="NAME", help=listing)
    bench.add_argument("options", nargs=argparse.REMAINDER, help="the benchmark's own options")
    bench.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    module = importlib.import_module(f"daa.bench.{args.benchmark}")
    parser = argparse.ArgumentParser(
        prog=f"daa bench {args.benchmark}", description=BENCHMARKS[args.benchmark]
    )
    module.add_arguments(parser)
    return module.run(parser.parse_args(args.options))
