"""Bad datasets and bad input give typed errors naming the file and the fault."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from daa.cli import main
from daa.data import layout
from daa.data.reader import DaaDataset
from daa.data.schema import EpisodeMeta, Schema
from daa.data.synthetic import make_episode
from daa.data.validate import validate_dataset
from daa.data.writer import DatasetWriter
from daa.errors import (
    CodebaseVersionError,
    CorruptFileError,
    DatasetIndexError,
    MissingFileError,
    SchemaError,
    TimestampError,
)


@pytest.fixture
def root(tmp_path, tiny_schema, write_eps):
    write_eps(tmp_path / "ds", tiny_schema, [6, 8])
    return tmp_path / "ds"


def edit_info(root, **changes):
    path = root / layout.INFO_PATH
    info = json.loads(path.read_text())
    info.update(changes)
    path.write_text(json.dumps(info))


def test_missing_folder_and_missing_info_are_missing_file_errors(tmp_path, root):
    with pytest.raises(MissingFileError, match="not found"):
        DaaDataset(tmp_path / "nowhere")
    (root / layout.INFO_PATH).unlink()
    with pytest.raises(MissingFileError, match="info.json"):
        DaaDataset(root)


def test_unknown_codebase_version_is_refused(root):
    edit_info(root, codebase_version="v2.1")
    with pytest.raises(CodebaseVersionError, match="v2.1"):
        DaaDataset(root)


def test_feature_shape_mismatch_in_info_is_a_schema_error(root):
    info = json.loads((root / layout.INFO_PATH).read_text())
    info["features"]["observation.state"]["shape"] = [14]
    (root / layout.INFO_PATH).write_text(json.dumps(info))
    with pytest.raises(SchemaError, match="observation.state"):
        DaaDataset(root)


def test_missing_data_column_is_a_schema_error_naming_the_file(root):
    path = layout.data_path(root, 1)
    pq.write_table(pq.read_table(path).drop_columns(["gaze"]), path)
    with pytest.raises(SchemaError, match=r"file-001\.parquet.*gaze"):
        DaaDataset(root).episode(1, cameras=())


def test_corrupt_and_truncated_parquet_are_corrupt_file_errors(root):
    path = layout.data_path(root, 0)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(CorruptFileError, match=r"file-000\.parquet"):
        DaaDataset(root).frame(0, cameras=())
    (root / layout.EPISODES_DIR / "chunk-000" / "file-000.parquet").write_bytes(b"garbage")
    with pytest.raises(CorruptFileError, match="episodes"):
        DaaDataset(root)


def test_truncated_video_is_a_corrupt_file_error(root):
    path = layout.video_path(root, "observation.images.left", 1)
    path.write_bytes(path.read_bytes()[:300])
    with pytest.raises(CorruptFileError, match=r"file-001\.mp4"):
        DaaDataset(root).episode(1)


def test_timestamps_drifting_from_fps_are_refused(root):
    path = layout.data_path(root, 0)
    table = pq.read_table(path)
    ts = table["timestamp"].to_numpy().copy()
    ts[3] += 0.01
    table = table.set_column(table.column_names.index("timestamp"), "timestamp", pa.array(ts))
    pq.write_table(table, path)
    with pytest.raises(TimestampError, match="frame 3"):
        DaaDataset(root).episode(0, cameras=())


def test_out_of_range_indices_are_index_errors(root):
    ds = DaaDataset(root)
    for bad in (-1, 14):
        with pytest.raises(DatasetIndexError, match=str(bad)):
            ds.frame(bad)
    with pytest.raises(DatasetIndexError):
        ds.episode(2)
    with pytest.raises(DatasetIndexError, match="slice"):
        ds.episode(0, 4, 9)


def test_writer_refuses_a_different_schema_and_bad_frames(root, tiny_schema):
    with pytest.raises(SchemaError, match="schema"):
        DatasetWriter(root, Schema(image_height=64, image_width=96))
    frames = make_episode(tiny_schema, 4, np.random.default_rng(0))
    with DatasetWriter(root, tiny_schema) as w:
        meta = EpisodeMeta(task_group="grasp")
        with pytest.raises(SchemaError, match="lacks gaze"):
            w.write_episode({k: v for k, v in frames.items() if k != "gaze"}, "t", meta)
        with pytest.raises(SchemaError, match="observation.state: shape"):
            w.write_episode(
                {**frames, "observation.state": frames["observation.state"][:, :10]}, "t", meta
            )
        with pytest.raises(SchemaError, match="dtype"):
            w.write_episode({**frames, "action": frames["action"].astype(np.complex64)}, "t", meta)
        with pytest.raises(SchemaError, match="frames"):
            w.write_episode({**frames, "gaze": frames["gaze"][:3]}, "t", meta)
        with pytest.raises(SchemaError, match="0 or 1"):
            w.write_episode({**frames, "dual_action": np.full((4, 1), 2)}, "t", meta)
        assert w.num_episodes == 2  # nothing half-written


def test_validate_lists_every_problem(root):
    layout.video_path(root, "observation.images.right", 0).unlink()
    path = layout.data_path(root, 1)
    path.write_bytes(b"not parquet")
    (root / "data" / "chunk-000" / "file-007.parquet").write_bytes(b"orphan")
    problems = validate_dataset(root)
    assert len(problems) == 3
    assert any("file-000.mp4" in p for p in problems) and any(
        "file-001.parquet" in p for p in problems
    )
    assert any("orphan" in p for p in problems)


def _edit_episode_stats(root, edits: dict):
    """Rewrite `stats/...` cells of episode 1 in meta/episodes: {column: new value}."""
    path = next((root / layout.EPISODES_DIR).glob("*/*.parquet"))
    rows = pq.read_table(path).to_pylist()
    for column, value in edits.items():
        rows[1][column] = value
    table = pa.Table.from_pylist(rows, schema=pa.Table.from_pylist(rows).schema)
    pq.write_table(table, path)


def test_validate_checks_every_episode_statistic_lerobot_reads(root):
    """Corrupt `stats/...` columns broke LeRobot's loading and daa's resume, and passed."""
    assert validate_dataset(root) == []
    _edit_episode_stats(root, {
        "stats/observation.state/mean": [0.0, 1.0],  # wrong length
        "stats/action/std": [-1.0] * 20,
        "stats/gaze/count": [10**6],
        "stats/action/max": None,
    })
    problems = validate_dataset(root)
    assert all("episode 1: stats/" in p for p in problems), problems
    joined = "\n".join(problems)
    for fault in ("observation.state: mean has shape (2,), expected (20,)", "action: std < 0",
                  "gaze: count [1000000] is not one integer in 1..8", "action: no max"):
        assert fault in joined, problems


def test_cli_reports_a_bad_dataset_in_one_line(tmp_path, capsys):
    assert main(["dataset", "info", str(tmp_path / "nowhere")]) == 1
    err = capsys.readouterr().err
    ours = [
        line for line in err.splitlines() if line.startswith("daa:")
    ]  # not other parts' import logs
    assert len(ours) == 1 and ours[0].startswith("daa: error:") and "nowhere" in ours[0]
    assert "Traceback" not in err
