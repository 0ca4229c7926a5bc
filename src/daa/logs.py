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
