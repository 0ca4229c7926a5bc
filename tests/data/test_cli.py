"""`daa dataset info|validate|show|sample` end to end on a small dataset.

The commands run through a parser holding only `daa dataset` (building the full `daa`
parser imports every part); test_errors.py runs one bad dataset through `daa.cli.main`.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import av
import numpy as np
import pytest
from PIL import Image

from daa.data import cli
from daa.errors import ConfigError


def daa(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="daa")
    cli.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def test_sample_info_validate_show(tmp_path, capsys):
    root = tmp_path / "ds"
    assert daa(["dataset", "sample", str(root), "--episodes", "4", "--length", "8"]) == 0
    assert daa(["dataset", "info", str(root)]) == 0
    out = capsys.readouterr().out
    assert "episodes  4" in out and "task group" in out and "grasp" in out and "move-bowl" in out
    assert daa(["dataset", "validate", str(root)]) == 0
    assert "valid" in capsys.readouterr().out
    png, mp4 = tmp_path / "sheet.png", tmp_path / "ep.mp4"
    assert daa(["dataset", "show", str(root), "--episode", "1", "--out", str(png)]) == 0
    sheet = np.asarray(Image.open(png))
    assert sheet.shape[1] == 4 * 2 * 160 and sheet.std() > 0
    assert daa(["dataset", "show", str(root), "--episode", "1", "--out", str(mp4)]) == 0
    with av.open(str(mp4)) as c:
        assert c.streams.video[0].width == 320 and sum(1 for _ in c.decode(video=0)) >= 6


def test_validate_exits_1_listing_the_problems(tmp_path, capsys):
    root = tmp_path / "ds"
    daa(["dataset", "sample", str(root), "--episodes", "2", "--length", "4"])
    (root / "videos" / "observation.images.left" / "chunk-000" / "file-001.mp4").unlink()
    assert daa(["dataset", "validate", str(root)]) == 1
    out = capsys.readouterr().out
    assert "file-001.mp4" in out and "1 problem(s)" in out


def test_show_refuses_an_unknown_output_type(tmp_path):
    root = tmp_path / "ds"
    daa(["dataset", "sample", str(root), "--episodes", "1", "--length", "4"])
    with pytest.raises(ConfigError, match=".png"):
        daa(["dataset", "show", str(root), "--out", str(tmp_path / "x.gif")])


@pytest.mark.parametrize("flag", ["--episodes", "--length"])
@pytest.mark.parametrize("value", ["-1", "0"])
def test_sample_refuses_a_count_below_one_and_writes_nothing(tmp_path, capsys, flag, value):
    root = tmp_path / "ds"
    with pytest.raises(SystemExit) as e:
        daa(["dataset", "sample", str(root), flag, value])
    assert e.value.code == 2
    assert f"argument {flag}: must be an integer >= 1, got {value}" in capsys.readouterr().err
    assert not root.exists()


def test_sample_library_call_refuses_a_negative_count(tmp_path):
    from daa.data.synthetic import write_sample_dataset

    with pytest.raises(ConfigError, match="episodes must be >= 1, got -1"):
        write_sample_dataset(tmp_path / "ds", episodes=-1)
    assert not (tmp_path / "ds").exists()


def test_info_into_a_closed_pipe_exits_quietly(tmp_path):
    """`daa dataset info DATA | head -1`: the reader has gone, so writing fails with EPIPE
    (a pipe whose read end is closed before the command starts makes that certain)."""
    root = tmp_path / "ds"
    daa(["dataset", "sample", str(root), "--episodes", "1", "--length", "4"])
    read, write = os.pipe()
    os.close(read)
    try:
        done = subprocess.run(
            [sys.executable, "-m", "daa.cli", "dataset", "info", str(root)], stdout=write,
            stderr=subprocess.PIPE, text=True, timeout=120,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
        )
    finally:
        os.close(write)
    assert done.stderr == "" and done.returncode == 141
