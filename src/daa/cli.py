"""The `daa` command. Thin: parse, validate, call a library function.

Each part of the package contributes its own subcommands through a module with
`register(subparsers)`; this file only lists those modules, so adding a command never
means editing another part's parser. A registered command sets `func(args) -> int`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager

from daa import __version__
from daa.errors import DaaError
from daa.logs import Done, plain_progress_off_a_terminal

# Modules that add subcommands, in the order of the data flow. A module that does not
# exist yet (a part still being built) is skipped.
COMMAND_MODULES = (
    "daa.data.cli",  # daa dataset info|validate|show
    "daa.sim.cli",  # daa generate
    "daa.teleop.cli",  # daa teleop
    "daa.models.cli",  # daa model summary
    "daa.train.cli",  # daa train gaze|policy|all
    "daa.annotate.cli",  # daa annotate
    "daa.eval.cli",  # daa eval, daa report
    "daa.deploy.cli",  # daa serve, daa robot
    "daa.demo",  # daa demo
    "daa.reference",  # daa reference
    "daa.experiment",  # daa experiment ablation|multitask|novel|lighting|background|threading
    "daa.bench.cli",  # daa bench dataset|sim|model|train
)


EXAMPLES: dict[str, tuple[str, ...]] = {
    "dataset info": ("daa dataset info data/sim",),
    "dataset validate": ("daa dataset validate data/sim --deep",),
    "dataset show": ("daa dataset show data/sim --episode 3 --out ep3.mp4",),
    "dataset gaze": ("daa dataset gaze data/human",),
    "dataset sample": ("daa dataset sample /tmp/sample --episodes 4",),
    "dataset merge": ("daa dataset merge data/site-a data/site-b --out data/sim",),
    "generate": ("daa generate --out data/sim --tasks grasp thread --episodes 48 --height 180 --width 320",
                 "daa generate --out data/sim --variations lighting=easy,medium background=green",
                 "daa generate --out /shared/data/sim --tasks grasp place --episodes 1000 --ray head:6379"),
    "teleop": ("daa teleop --tasks grasp place --out data/human",),
    "model summary": ("daa model summary --config models/reference/config.json",),
    "train": ("daa train all --config tiny --data data/sim --out runs/tiny",
              "daa train policy --config tiny --ablation no-dual --data data/sim --out runs/no-dual --tasks grasp",
              "torchrun --nproc-per-node 8 -m daa.cli train all --config paper --data data/sim --out runs/paper"),
    "views": ("daa views --config tiny --data data/sim --workers 2",),
    "annotate-train": ("daa annotate-train --data data/sim --out runs/annotator --label-frac 0.03",),
    "annotate": ("daa annotate --model runs/annotator --data data/unlabelled --out data/labelled",),
    "annotate-eval": ("daa annotate-eval --model runs/annotator --data data/sim",),
    "eval": ("daa eval --agent ref=models/reference --agent expert --tasks grasp thread --episodes 20 --out eval/ref",
             "daa eval --agent ref=models/reference --agent tiny=runs/tiny --data data/sim --out eval/both",
             "daa eval --agent oracle --agent expert --data data/sim --episodes 2 --out eval/oracle",
             ".venv-lerobot/bin/daa eval --agent lerobot:act=outputs/act --data data/sim --out eval/act",
             "daa eval --agent ref=models/reference --experiments lighting background --controller fixation_frac=0 --out eval/scenes",
             "daa eval --agent ref=models/reference --agent expert --ray --workers 8 --episodes 50 --out eval/cluster"),
    "report": ("daa report eval/ref",),
    "card": ("daa card models/reference --eval 'fresh seeds=eval/fresh'",),
    "serve": ("daa serve --agent ref=models/reference --port 8000",),
    "robot": ("daa robot --rig rig.json --server 'ws://gpu:8000/?token=...' --instruction 'grasp the red nut' --dry-run",),
    "demo": ("daa demo", "daa demo --tasks grasp --train-episodes 8 --out /tmp/demo"),
    "reference": ("daa reference --out runs/reference --ship models/reference",),
    "experiment": ("daa experiment ablation --budget cpu --out experiment",
                   ".venv-lerobot/bin/daa experiment peers --budget cpu --out experiment"),
    "bench": ("daa bench sim --tasks grasp fold", "daa bench model --configs tiny small",
              "daa bench serve --steps 200"),
}
"""A few command lines for each command's `--help` (`examples:` under its options)."""


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's, with the examples block kept line for line."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("examples:"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def _add_examples(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()) -> None:
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for sub in subs:
        for name, child in sub.choices.items():
            _add_examples(child, (*path, name))
    lines = EXAMPLES.get(" ".join(path))
    if lines and not subs:
        parser.epilog = "examples:\n" + "".join(f"  {line}\n" for line in lines)
        parser.formatter_class = _HelpFormatter


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="daa", description="Gaze-attended dual-arm fine manipulation (DAA)."
    )
    parser.add_argument("--version", action="version", version=f"daa {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name is not None and name.startswith(e.name):
                continue  # that part of the package is not there
            raise
        module.register(subparsers)
    _add_examples(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    plain_progress_off_a_terminal()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except DaaError as e:  # an old spelling of an option (`daa.cliargs.renamed`)
        print(f"daa: error: {e}", file=sys.stderr)
        return 2
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        start = time.perf_counter()
        with stops_on_sigterm():
            result = args.func(args)
        if isinstance(result, Done):  # a long command's closing line, for a log reader
            print(result.line(_command_name(args, argv), time.perf_counter() - start))
            result = 0
        code = int(result or 0)
        sys.stdout.flush()  # a reader gone away shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        return _stdout_closed()
    except DaaError as e:
        print(f"daa: error: {e}", file=sys.stderr)
        return 1
    except Terminated:
        print("daa: stopped (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print("daa: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug: one line for the user, the traceback on request
        if os.environ.get("DAA_DEBUG"):
            traceback.print_exc()
        else:
            print(
                f"daa: internal error: {type(e).__name__}: {e} (set DAA_DEBUG=1 for the traceback)",
                file=sys.stderr,
            )
        return 3


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (a session or a scheduler ending the job)."""


@contextmanager
def stops_on_sigterm() -> Iterator[None]:
    """SIGTERM raises `Terminated` in the main thread while the body runs, so that a job
    ended from outside unwinds as after Ctrl-C: pipelines record the seconds their stopped
    stage worked (`stages.json`), writers finish or drop their partial file. Outside the
    main thread (an embedding caller) signals are left as they are."""
    def stop(signum, frame):
        raise Terminated

    try:
        previous = signal.signal(signal.SIGTERM, stop)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _command_name(args: argparse.Namespace, argv: list[str] | None) -> str:
    """`generate`, `train all`, `experiment peers`: the words before the first option."""
    words = []
    for w in (sys.argv[1:] if argv is None else argv):
        if w.startswith("-") or len(words) == 2:
            break
        words.append(w)
    return " ".join(words[:2] if args.command in ("train", "experiment", "dataset", "bench") else words[:1])


def _stdout_closed() -> int:
    """The reader of stdout went away (`daa dataset info DATA | head -1`): stop quietly, with
    the status a shell reports for a process ended by SIGPIPE (128 + 13), as git and the
    coreutils do. stdout is pointed at /dev/null so the final flush at exit cannot fail too."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is no file (replaced in-process): nothing to flush
        pass
    return 128 + signal.SIGPIPE


if __name__ == "__main__":
    sys.exit(main())
