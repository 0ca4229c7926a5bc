"""SHA-256 of every data and video file, recorded by the writer, verified by `validate --deep`.

The writer hashes each data parquet and mp4 of an episode once it is finished and keeps the
digests in `meta/info.json`, in the `daa` block LeRobot ignores:

    "checksums": {"algorithm": "sha256", "total_episodes": 12,
                  "files": {"data/chunk-000/file-000.parquet": "<64 hex digits>", ...}}

They are committed with the episode (info.json is the commit point, replaced atomically), so
a crash never leaves a digest of a file that is not committed, nor a committed file without
its digest. `total_episodes` is the count the digests were written with: a dataset another
tool changed since (LeRobot appending, which may rewrite the last file) has a different count,
and its digests are then reported as stale instead of as damage.

A dataset written before daa recorded checksums (or by LeRobot) has none: it still
validates, with a note that its file contents were not verified.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from daa.checksum import is_sha256, sha256_file, short
from daa.data import layout
from daa.data.confine import confined_file
from daa.errors import ChecksumError, DaaError, SchemaError

KEY = "checksums"
"""Key of the digests inside info.json's `daa` block."""
ALGORITHM = "sha256"


@dataclass
class Recorded:
    """The digests of info.json: relative path -> SHA-256, and the episode count they cover."""

    total_episodes: int = 0
    files: dict[str, str] = field(default_factory=dict)

    def to_info(self) -> dict:
        return {"algorithm": ALGORITHM, "total_episodes": self.total_episodes,
                "files": dict(sorted(self.files.items()))}


def read_recorded(info: dict, path: Path) -> Recorded | None:
    """The digests kept in `info` (read from `path`), or None when it has none; a malformed
    block is a SchemaError naming info.json."""
    block = (info.get(layout.DAA_KEY) or {}).get(KEY)
    if block is None:
        return None
    where = f"{layout.DAA_KEY}.{KEY}"
    if not isinstance(block, dict):
        raise SchemaError(path, f"{where} must be an object, got {block!r:.60}")
    if block.get("algorithm") != ALGORITHM:
        raise SchemaError(path, f"{where}.algorithm {block.get('algorithm')!r:.60} is not "
                                f"{ALGORITHM!r}")
    if not layout.is_count(block.get("total_episodes")):
        raise SchemaError(path, f"{where}.total_episodes {block.get('total_episodes')!r:.60} is "
                                "not a non-negative integer")
    files = block.get("files")
    if not isinstance(files, dict):
        raise SchemaError(path, f"{where}.files must be an object, got {files!r:.60}")
    for rel, digest in files.items():
        if not is_sha256(digest):
            raise SchemaError(path, f"{where}.files[{rel!r:.80}] {digest!r:.80} is not a SHA-256 "
                                    "(64 lowercase hex digits)")
    return Recorded(block["total_episodes"], dict(files))


def relative(root: Path, path: Path) -> str:
    """The key of a file in `files`: its path under the dataset root, with `/`."""
    return path.relative_to(root).as_posix()


def verify_file(root: Path, path: Path, digest: str) -> None:
    """Raise ChecksumError naming `path` when its SHA-256 is not `digest`."""
    got = sha256_file(confined_file(root, path))
    if got != digest:
        raise ChecksumError(path, f"SHA-256 {short(got)}... differs from the {short(digest)}... "
                                  f"recorded in {layout.INFO_PATH} when it was written: the "
                                  "file is damaged")


def verify_dataset(ds) -> tuple[list[str], list[str]]:
    """(problems, notes) of checking every committed data and video file of `ds` (a
    DaaDataset) against its recorded SHA-256. A mismatch is a problem naming the file (the
    text of a ChecksumError); a dataset without digests, stale digests or files without one
    are notes: nothing known to be wrong, but contents not verified."""
    info_path = ds.root / layout.INFO_PATH
    try:
        recorded = read_recorded(ds.info, info_path)
    except DaaError as e:
        return [str(e)], []
    if recorded is None:
        return [], [f"{info_path}: no checksums recorded (written before daa recorded them, or "
                    "by another tool); file contents not verified"]
    if recorded.total_episodes != ds.num_episodes:
        return [], [f"{info_path}: checksums recorded for {recorded.total_episodes} episodes, the "
                    f"dataset has {ds.num_episodes} (changed by another tool since); file "
                    "contents not verified"]
    problems: list[str] = []
    unrecorded = 0
    for path in _committed_files(ds):
        digest = recorded.files.get(relative(ds.root, path))
        if digest is None:
            unrecorded += 1
            continue
        try:
            verify_file(ds.root, path, digest)
        except DaaError as e:
            problems.append(str(e))
    notes = []
    if unrecorded:
        notes.append(f"{info_path}: {unrecorded} data or video file(s) have no recorded checksum "
                     "(written by another tool); their contents were not verified")
    return problems, notes


def _committed_files(ds) -> list[Path]:
    """Every data and video file a committed episode uses, each once, in episode order."""
    files: dict[Path, None] = {}
    for ep in range(ds.num_episodes):
        try:
            files[ds.data_file(ep)] = None
            for key in ds.camera_keys:
                if f"videos/{key}/chunk_index" in ds.episode_row(ep):
                    files[ds.video_file(ep, key)] = None
        except DaaError:
            continue  # a bad file pointer: validate reports it elsewhere
    return list(files)
