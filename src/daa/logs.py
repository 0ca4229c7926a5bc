"""Output that reads well off a terminal.

On a terminal a progress bar redraws itself in place. Written to a log file (CI, `make demo
> log`, a cluster job) every redraw is a carriage return, thousands of them in one line;
off a terminal, bars therefore update at most every `OFF_TERMINAL_INTERVAL_S` seconds
(tqdm's `TQDM_MININTERVAL`, inherited by worker processes) and each update is a line of
its own.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

OFF_TERMINAL_INTERVAL_S = 10
"""Seconds between two progress updates in a log."""


class LineStream:
    """A text stream that turns carriage returns into line breaks (one update, one line)."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text: str) -> int:
        lines = text.replace("\r", "\n")
        while "\n\n" in lines:
            lines = lines.replace("\n\n", "\n")
        self.stream.write(lines)
        return len(text)

    def __getattr__(self, name: str):  # flush, fileno, encoding, isatty, ...
        return getattr(self.stream, name)


def plain_progress_off_a_terminal() -> None:
    """When standard error is not a terminal, make progress bars log plain, sparse lines."""
    if sys.stderr.isatty() or isinstance(sys.stderr, LineStream):
        return
    os.environ.setdefault("TQDM_MININTERVAL", str(OFF_TERMINAL_INTERVAL_S))
    sys.stderr = LineStream(sys.stderr)


@dataclass(frozen=True)
class Done:
    """What a long command returns for its closing line (`daa.cli.main` prints it with the
    time it took): `daa NAME: done in 4.2 min; wrote WRITTEN; FIGURES`."""

    written: str
    """The folder or file it wrote."""
    figures: str = ""
    """Its headline figures, e.g. `96 episodes kept, expert 100%` or `daa 12/20, expert 20/20`."""

    @staticmethod
    def successes(success: dict[str, dict]) -> str:
        """`daa 12/20, expert 20/20` from {agent: Rate.to_dict()}."""
        return ", ".join(f"{a} {r['successes']}/{r['trials']}" for a, r in success.items())

    def line(self, command: str, seconds: float) -> str:
        took = f"{seconds:.1f} s" if seconds < 90 else f"{seconds / 60:.1f} min"
        return f"daa {command}: done in {took}; wrote {self.written}" + (f"; {self.figures}" if self.figures else "")
