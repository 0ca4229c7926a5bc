"""Crash safety: a writer killed at any moment leaves a valid dataset of whole episodes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from daa.data.reader import DaaDataset
from daa.data.schema import EpisodeMeta, Schema
from daa.data.synthetic import make_episode
from daa.data.validate import validate_dataset
from daa.data.writer import DatasetWriter
from daa.errors import WriterLockedError

# A child that writes 3 episodes and SIGKILLs itself at the KILL_AT-th file commit (each
# episode commits: data parquet, 2 videos, tasks, episodes table, stats.json, info.json).
CHILD = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np
    from daa.data import layout, writer
    from daa.data.schema import EpisodeMeta, Schema
    from daa.data.synthetic import make_episode

    kill_at, calls = int(sys.argv[2]), [0]
    real = layout.commit_file
    def commit(tmp, final):
        calls[0] += 1
        if calls[0] == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        real(tmp, final)
    layout.commit_file = commit
    schema = Schema(image_height=16, image_width=24)
    rng = np.random.default_rng(0)
    with writer.DatasetWriter(sys.argv[1], schema) as w:
        for i in range(3):
            w.write_episode(make_episode(schema, 5 + i, rng), f"task {i}", EpisodeMeta(task_group="grasp"))
            print("committed", i, calls[0], flush=True)
    """
)


def run_child(root, kill_at: int) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", CHILD, str(root), str(kill_at)],
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize("kill_at", [1, 2, 4, 5, 6, 7, 8, 12, 14])
def test_writer_killed_mid_episode_leaves_valid_dataset_that_reopens_for_append(tmp_path, kill_at):
    root = tmp_path / "ds"
    proc = run_child(root, kill_at)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    committed = proc.stdout.count("committed")
    if (root / "meta" / "info.json").exists():
        ds = DaaDataset(root)
        assert ds.num_episodes == committed
        assert all(ds.episode_length(e) == 5 + e for e in range(committed))
    else:
        assert committed == 0
    schema = Schema(image_height=16, image_width=24)
    with DatasetWriter(root, schema) as w:  # reopening cleans what the dead writer left
        assert w.num_episodes == committed
        w.write_episode(
            make_episode(schema, 4, np.random.default_rng(1)),
            "after crash",
            EpisodeMeta(task_group="place"),
        )
    assert validate_dataset(root) == []
    ds = DaaDataset(root)
    assert ds.num_episodes == committed + 1 and ds.episode_task(committed) == "after crash"
    assert ds.tasks[-1] == "after crash" and len(ds.tasks) == committed + 1


def test_second_writer_is_refused_while_the_first_is_open(tmp_path, tiny_schema):
    with (
        DatasetWriter(tmp_path / "ds", tiny_schema),
        pytest.raises(WriterLockedError, match="another writer"),
    ):
        DatasetWriter(tmp_path / "ds", tiny_schema)
    DatasetWriter(tmp_path / "ds", tiny_schema).close()  # free again after close


def test_writer_in_another_process_is_refused(tmp_path, tiny_schema):
    code = (
        "import sys, time; from daa.data.writer import DatasetWriter; from daa.data.schema import Schema;"
        "w = DatasetWriter(sys.argv[1], Schema(image_height=32, image_width=48)); print('open', flush=True);"
        "time.sleep(60)"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code, str(tmp_path / "ds")], stdout=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout.readline().strip() == "open"
        with pytest.raises(WriterLockedError):
            DatasetWriter(tmp_path / "ds", tiny_schema)
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()


def test_writer_refuses_a_non_empty_folder_that_is_not_a_dataset_and_deletes_nothing(tmp_path):
    """`daa generate --out X` on a folder of the user's once deleted all of X/data/."""
    from daa.errors import DatasetError

    mine = tmp_path / "X" / "data" / "mine" / "results.csv"
    mine.parent.mkdir(parents=True)
    mine.write_text("precious\n")
    (tmp_path / "X" / "videos").mkdir()
    with pytest.raises(DatasetError, match="not empty.*no meta/info.json"):
        DatasetWriter(tmp_path / "X", Schema(image_height=16, image_width=24))
    assert mine.read_text() == "precious\n"


def test_orphan_clean_up_removes_only_files_with_the_writers_names(tmp_path):
    schema = Schema(image_height=16, image_width=24)
    root = tmp_path / "ds"
    with DatasetWriter(root, schema) as w:
        w.write_episode(make_episode(schema, 5, np.random.default_rng(0)), "t", EpisodeMeta(task_group="grasp"))
    note = root / "data" / "notes.txt"
    note.write_text("mine\n")
    orphan = root / "data" / "chunk-000" / "file-007.parquet"  # what a killed writer leaves
    orphan.write_bytes(b"partial")
    with DatasetWriter(root, schema) as w:
        assert w.num_episodes == 1
    assert note.read_text() == "mine\n" and not orphan.exists()


def test_a_first_episode_killed_before_its_commit_is_cleaned_up_on_resume(tmp_path):
    """A folder the writer created keeps its claim (.daa-created) until info.json exists."""
    schema = Schema(image_height=16, image_width=24)
    root = tmp_path / "ds"
    DatasetWriter(root, schema).close()
    orphan = root / "data" / "chunk-000" / "file-000.parquet"
    orphan.parent.mkdir(parents=True)
    orphan.write_bytes(b"partial")
    with DatasetWriter(root, schema) as w:
        assert w.num_episodes == 0
    assert not orphan.exists()
