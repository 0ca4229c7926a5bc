"""Integrity: the writer records a SHA-256 of every data and video file, and
`daa dataset validate --deep` finds a flipped byte that decoding alone may not (issue 13,
item 5: byte flips inside mp4 frame data passed `validate`)."""

from __future__ import annotations

import argparse
import json
import re
import shutil

import pyarrow.parquet as pq
import pytest

from daa.checksum import sha256_file
from daa.data import checksums, cli, layout
from daa.data.schema import Schema
from daa.data.synthetic import write_sample_dataset
from daa.data.validate import validate_dataset
from daa.errors import ChecksumError, SchemaError


def main(argv: list[str]) -> int:
    """`daa ARGV` through a parser holding only `daa dataset` (as tests/data/test_cli.py)."""
    parser = argparse.ArgumentParser(prog="daa")
    cli.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


SCHEMA = Schema(image_height=32, image_width=48)
VIDEO = "videos/observation.images.left/chunk-000/file-001.mp4"
DATA = "data/chunk-000/file-002.parquet"


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    return write_sample_dataset(tmp_path_factory.mktemp("ck") / "ds", episodes=3, length=8,
                                schema=SCHEMA)


@pytest.fixture
def ds(written, tmp_path):
    """A fresh copy of the module's dataset, free to damage."""
    return shutil.copytree(written, tmp_path / "ds")


def flip(path, offset):
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


def mdat_middle(path) -> int:
    """An offset in the middle of an mp4's frame data (the payload of its `mdat` box)."""
    data = path.read_bytes()
    at = data.index(b"mdat")
    size = int.from_bytes(data[at - 4 : at], "big")
    assert size > 16, "no frame data?"
    return at + 4 + (size - 8) // 2


def page_middle(path) -> int:
    """An offset inside the first data page of a parquet file's `observation.state` column."""
    meta = pq.read_metadata(path).row_group(0)
    names = [meta.column(i).path_in_schema for i in range(meta.num_columns)]
    col = meta.column(next(i for i, n in enumerate(names) if n.startswith("observation.state")))
    return col.data_page_offset + col.total_compressed_size // 2


def deep(root):
    notes: list[str] = []
    return validate_dataset(root, decode_video=True, deep=True, notes=notes), notes


def info(root) -> dict:
    return json.loads((root / layout.INFO_PATH).read_text())


def write_info(root, doc) -> None:
    (root / layout.INFO_PATH).write_text(json.dumps(doc, indent=2))


def test_every_data_and_video_file_is_recorded_with_its_sha256(written):
    block = info(written)["daa"]["checksums"]
    assert block["algorithm"] == "sha256" and block["total_episodes"] == 3
    on_disk = sorted(
        p.relative_to(written).as_posix()
        for sub in ("data", "videos") for p in (written / sub).rglob("*") if p.is_file()
    )
    assert sorted(block["files"]) == on_disk and len(on_disk) == 3 * 3
    for rel, digest in block["files"].items():
        assert sha256_file(written / rel) == digest, rel


def test_an_untouched_dataset_passes_deep_validation(written, capsys):
    assert deep(written) == ([], [])
    assert main(["dataset", "validate", "--deep", str(written)]) == 0
    out = capsys.readouterr().out
    assert out.strip().endswith(": valid") and "note" not in out


def test_a_byte_flipped_in_video_frame_data_is_named_by_deep(ds, capsys):
    path = ds / VIDEO
    flip(path, mdat_middle(path))
    problems, _ = deep(ds)
    assert any(str(path) in p and "SHA-256" in p for p in problems), problems
    assert main(["dataset", "validate", "--deep", str(ds)]) == 1
    out = capsys.readouterr().out
    assert f"{path}: SHA-256" in out and "problem(s)" in out
    with pytest.raises(ChecksumError, match=re.escape(VIDEO)) as raised:
        checksums.verify_file(ds, path, info(ds)["daa"]["checksums"]["files"][VIDEO])
    assert raised.value.path == path


def test_a_byte_flipped_in_a_parquet_page_is_named_by_deep(ds):
    path = ds / DATA
    flip(path, page_middle(path))
    problems, _ = deep(ds)
    assert any(p.startswith(f"{path}: SHA-256") for p in problems), problems
    assert len([p for p in problems if "SHA-256" in p]) == 1  # only the damaged file


def test_without_deep_no_file_is_hashed(ds, monkeypatch):
    calls = []
    monkeypatch.setattr(checksums, "sha256_file", lambda p: calls.append(p) or "")
    assert validate_dataset(ds) == [] and calls == []


def test_a_dataset_without_checksums_validates_with_a_note(ds):
    doc = info(ds)
    del doc["daa"]["checksums"]  # as written before checksums were recorded
    write_info(ds, doc)
    flip(ds / VIDEO, mdat_middle(ds / VIDEO))  # not detectable without a record
    problems, notes = deep(ds)
    assert not any("SHA-256" in p for p in problems)
    assert len(notes) == 1 and "no checksums recorded" in notes[0] and "info.json" in notes[0]


def test_an_old_dataset_without_checksums_passes_deep_with_a_note(written, tmp_path, capsys):
    root = shutil.copytree(written, tmp_path / "old")
    doc = info(root)
    del doc["daa"]["checksums"]
    write_info(root, doc)
    assert main(["dataset", "validate", "--deep", str(root)]) == 0
    out = capsys.readouterr().out
    assert "note: " in out and "no checksums recorded" in out and out.strip().endswith(": valid")


def test_appending_keeps_the_checksums_right(ds):
    write_sample_dataset(ds, episodes=5, length=8, schema=SCHEMA)  # opens, appends 2
    block = info(ds)["daa"]["checksums"]
    assert block["total_episodes"] == 5 and len(block["files"]) == 5 * 3
    for rel, digest in block["files"].items():
        assert sha256_file(ds / rel) == digest, rel
    assert deep(ds) == ([], [])


def test_appending_to_an_old_dataset_records_the_new_files_and_notes_the_old(ds):
    doc = info(ds)
    del doc["daa"]["checksums"]
    write_info(ds, doc)
    write_sample_dataset(ds, episodes=4, length=8, schema=SCHEMA)
    block = info(ds)["daa"]["checksums"]
    assert block["total_episodes"] == 4
    assert sorted(block["files"]) == sorted([
        "data/chunk-000/file-003.parquet",
        "videos/observation.images.left/chunk-000/file-003.mp4",
        "videos/observation.images.right/chunk-000/file-003.mp4",
    ])
    problems, notes = deep(ds)
    assert problems == [] and len(notes) == 1 and "9 data or video file(s)" in notes[0]
    flip(ds / "data/chunk-000/file-003.parquet", page_middle(ds / "data/chunk-000/file-003.parquet"))
    problems, _ = deep(ds)
    assert any("file-003.parquet: SHA-256" in p for p in problems), problems


def test_a_crash_before_the_commit_leaves_the_checksums_of_the_committed_files(ds, monkeypatch):
    """Killed after an episode's files and meta/episodes row, before info.json: the next
    writer drops the row (rewriting meta), keeps every committed file's digest, and the
    episode it writes in the same file number gets its own."""
    real = layout.write_json_atomic

    def no_info(path, obj):
        if path.name == "info.json":
            raise KeyboardInterrupt("killed before the commit")
        real(path, obj)

    monkeypatch.setattr(layout, "write_json_atomic", no_info)
    with pytest.raises(KeyboardInterrupt):
        write_sample_dataset(ds, episodes=4, length=8, schema=SCHEMA, seed=1)
    monkeypatch.setattr(layout, "write_json_atomic", real)
    assert info(ds)["daa"]["checksums"]["total_episodes"] == 3
    write_sample_dataset(ds, episodes=4, length=8, schema=SCHEMA, seed=2)
    assert deep(ds) == ([], [])
    block = info(ds)["daa"]["checksums"]
    assert block["total_episodes"] == 4 and len(block["files"]) == 4 * 3


def test_checksums_of_a_dataset_changed_by_another_tool_are_a_note_not_damage(ds):
    doc = info(ds)
    doc["daa"]["checksums"]["total_episodes"] = 2  # as if LeRobot appended an episode since
    write_info(ds, doc)
    flip(ds / VIDEO, mdat_middle(ds / VIDEO))
    problems, notes = deep(ds)
    assert not any("SHA-256" in p for p in problems)
    assert len(notes) == 1 and "recorded for 2 episodes, the dataset has 3" in notes[0]


@pytest.mark.parametrize("block", [
    [], {"algorithm": "md5", "total_episodes": 3, "files": {}},
    {"algorithm": "sha256", "total_episodes": -1, "files": {}},
    {"algorithm": "sha256", "total_episodes": 3, "files": []},
    {"algorithm": "sha256", "total_episodes": 3, "files": {DATA: "abc"}},
])
def test_a_malformed_checksums_block_is_named(ds, block):
    doc = info(ds)
    doc["daa"]["checksums"] = block
    write_info(ds, doc)
    problems, _ = deep(ds)
    assert len(problems) == 1 and "info.json" in problems[0] and "daa.checksums" in problems[0]
    with pytest.raises(SchemaError, match="daa.checksums"):
        write_sample_dataset(ds, episodes=4, length=8, schema=SCHEMA)
