"""`daa bench NAME`: each benchmark is a module `daa.bench.NAME` with `add_arguments(parser)`
and `run(args) -> int`; this file only lists them."""

from __future__ import annotations

import argparse
import importlib

BENCHMARKS = {
    "dataset": "dataset read/write speed against LeRobot's reader",
    "sim": "simulator steps per second against stock robosuite rendering",
    "model": "model latency, training-step time and foveation FLOPs",
    "train": "input pipeline and training throughput",
    "annotate": "annotator throughput",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    bench = subparsers.add_parser("bench", help="run a benchmark")
    names = bench.add_subparsers(dest="benchmark", metavar="NAME")
    for name, help_text in BENCHMARKS.items():
        try:
            module = importlib.import_module(f"daa.bench.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"daa.bench.{name}":
                continue  # not built yet
            raise
        parser = names.add_parser(name, help=help_text)
        module.add_arguments(parser)
        parser.set_defaults(func=module.run)
