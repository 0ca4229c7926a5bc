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
import traceback

from daa import __version__
from daa.errors import DaaError
from daa.logs import plain_progress_off_a_terminal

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
    return parser


def main(argv: list[str] | None = None) -> int:
    plain_progress_off_a_terminal()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a reader gone away shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        return _stdout_closed()
    except DaaError as e:
        print(f"daa: error: {e}", file=sys.stderr)
        return 1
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
