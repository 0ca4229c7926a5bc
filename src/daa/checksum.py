"""SHA-256 of files, read in chunks (a video or a policy's weights can be gigabytes).

Datasets record one per data and video file in `meta/info.json` (daa.data.checksums);
checkpoints one per tensor file in `trainer.json` (daa.train.checkpoint). Only hashlib.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

CHUNK = 1 << 20
"""Bytes read at a time: memory stays at one chunk whatever the file's size."""
_HEX = re.compile(r"[0-9a-f]{64}")


def sha256_file(path: str | Path, chunk: int = CHUNK) -> str:
    """The SHA-256 of a file's bytes, as 64 lowercase hex digits."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def is_sha256(value) -> bool:
    """Whether a metadata value is a SHA-256 as `sha256_file` writes it."""
    return isinstance(value, str) and bool(_HEX.fullmatch(value))


def short(digest: str) -> str:
    """A digest shortened for messages (the first 12 hex digits, as git does)."""
    return digest[:12]
