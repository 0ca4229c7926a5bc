"""Output folders named on the command line (`--out`): made and checked writable before any
work, so that a path that cannot be one (under a regular file, a read-only folder, a name
too long) is one line naming it instead of a traceback at the first write, minutes in."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from daa.errors import ConfigError


def prepare_out_dir(path: str | Path, flag: str = "--out") -> Path:
    """Make the folder `path` (and its parents) if absent and check that files can be made in
    it; otherwise a ConfigError `<flag> <path>: <why>`. Leaves no file behind."""
    if str(path) == "":
        raise ConfigError(f"{flag}: empty path")
    out = Path(path)
    where = f"{flag} {out}"
    first = next((p for p in (out, *out.parents) if os.path.lexists(p)), None)
    if first is not None and not first.is_dir():
        what = "is a file, not a folder" if first.is_file() else "is not a folder"
        raise ConfigError(f"{where}: {what}" if first == out else f"{where}: {first} {what}")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):  # O_TMPFILE where it can: no name, nothing left
            pass
    except OSError as e:
        raise ConfigError(f"{where}: cannot write there ({e.strerror or e})") from e
    return out


def created_mode() -> int:
    """The mode a plain `open(path, "w")` gives a new file: 0666 less the process umask."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def as_created(path: str | Path) -> Path:
    """Give `path` the mode a plain open() would have (`created_mode`): safetensors and
    `tempfile.mkstemp` write 0600, which hides results and weights from a lab's group."""
    os.chmod(path, created_mode())
    return Path(path)
