"""Hostile or malformed `meta/info.json` values: bounded memory, paths confined, clean errors.

Issue 13, items 2, 3 and 6: a count is checked against what the files hold before anything
is allocated from it; a path template may only use the fields the reader fills, with plain
integer formats, and every path it gives stays inside the dataset and is a regular file;
anything else is one DatasetError naming the file and the bad value.
"""

from __future__ import annotations

import json
import os
import re
import resource
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from daa.cli import main
from daa.data import layout
from daa.data.reader import DaaDataset
from daa.data.schema import CameraIntrinsics, EpisodeMeta, StereoCalibration
from daa.data.synthetic import make_episode
from daa.data.validate import validate_dataset
from daa.data.writer import DatasetWriter
from daa.errors import DatasetError, MissingFileError

INFO = layout.INFO_PATH
MEMORY_LIMIT = 4 << 30
"""Address space of the validate subprocess: about twice what validating the tiny dataset
maps, a quarter of what `list(range(10**9))` alone would need."""


@pytest.fixture
def root(tmp_path, tiny_schema, write_eps):
    write_eps(tmp_path / "ds", tiny_schema, [6, 8])
    return tmp_path / "ds"


def edit_info(root, **changes):
    path = root / INFO
    info = json.loads(path.read_text())
    info.update(changes)
    path.write_text(json.dumps(info))


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


# --- counts ------------------------------------------------------------------------------


def test_a_billion_episodes_in_info_is_refused_within_bounded_memory(root):
    """Run in a subprocess under RLIMIT_AS, so a regression fails here instead of
    exhausting the machine (it used to build list(range(total_episodes)))."""
    edit_info(root, total_episodes=10**9)
    code = (
        "import sys; from daa.data.validate import validate_dataset; "
        "print('\\n'.join(validate_dataset(sys.argv[1], decode_video=False)))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(root)], capture_output=True, text=True,
        preexec_fn=_limit_memory, env={**os.environ, "OMP_NUM_THREADS": "1"}, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "info.json" in done.stdout and "1000000000" in done.stdout
    assert "meta/episodes holds 2" in done.stdout


@pytest.mark.parametrize("key", ["total_episodes", "total_frames"])
@pytest.mark.parametrize("value", [-1, "2", 2.5, True, None])
def test_counts_must_be_non_negative_integers(root, key, value):
    edit_info(root, **{key: value})
    with pytest.raises(DatasetError, match=rf"info\.json: {key} {re.escape(repr(value))}"):
        DaaDataset(root)


def test_more_episodes_than_the_episodes_table_holds_names_the_count(root):
    edit_info(root, total_episodes=3)
    with pytest.raises(DatasetError, match=r"info\.json: total_episodes 3 .* holds 2"):
        DaaDataset(root)


# --- path templates ----------------------------------------------------------------------

BAD_TEMPLATES = [
    "../../etc/passwd",  # leaves the root
    "/etc/passwd",  # absolute
    "data/../../outside/file-{file_index:03d}.parquet",
    "data/{chunk_index.__class__.__mro__}.parquet",  # attribute access
    "data/{chunk_index[0]}.parquet",  # index access
    "data/{}.parquet",  # positional
    "data/{0}.parquet",  # positional
    "data/{episode_index:06d}.parquet",  # a field the reader does not fill (v2.1's)
    "data/{video_key}.parquet",  # a field of video_path only
    "data/{chunk_index!r}.parquet",  # conversion
    "data/{chunk_index:>x}.parquet",  # not an integer format
    "data/{chunk_index:0999999999d}.parquet",  # a width that would allocate a gigabyte
    "data/{chunk_index:{file_index}}.parquet",  # nested field
    "data/{chunk_index.parquet",  # unbalanced brace
    "",
    5,
    None,
    ["data/x.parquet"],
]


@pytest.mark.parametrize("template", BAD_TEMPLATES, ids=repr)
def test_bad_data_path_templates_are_refused_naming_the_value(root, template):
    edit_info(root, data_path=template)
    with pytest.raises(DatasetError) as e:
        DaaDataset(root)
    assert str(e.value).startswith(str(root / INFO))
    assert "data_path" in str(e.value) and repr(template) in str(e.value)


@pytest.mark.parametrize(
    "template",
    ["/etc/{video_key}.mp4", "videos/../../{video_key}.mp4", "videos/{video_key.upper}.mp4",
     "videos/{video_key:03d}.mp4", "videos/{video_key}/{episode_chunk}.mp4", 7],
    ids=repr,
)
def test_bad_video_path_templates_are_refused_naming_the_value(root, template):
    edit_info(root, video_path=template)
    with pytest.raises(DatasetError, match=r"info\.json: video_path") as e:
        DaaDataset(root)
    assert repr(template) in str(e.value)


def test_a_video_dataset_needs_a_video_path(root):
    edit_info(root, video_path=None)
    with pytest.raises(DatasetError, match=r"info\.json: video_path None"):
        DaaDataset(root)


def test_plain_integer_formats_and_unformatted_fields_still_read(root):
    for c, f in (("{chunk_index:03d}", "{file_index:3d}"), ("{chunk_index:03}", "{file_index}")):
        template = f"d/{c}-{f}.parquet"
        edit_info(root, data_path=template)
        for ep in range(2):
            dst = root / template.format(chunk_index=0, file_index=ep)
            dst.parent.mkdir(parents=True, exist_ok=True)
            dst.write_bytes(layout.data_path(root, ep).read_bytes())
        with DaaDataset(root) as ds:
            assert len(ds.episode(1, cameras=())["gaze"]) == 8


def test_a_data_file_linked_outside_the_root_is_refused(root, tmp_path):
    outside = tmp_path / "secret.parquet"
    path = layout.data_path(root, 0)
    outside.write_bytes(path.read_bytes())
    path.unlink()
    path.symlink_to(outside)
    with DaaDataset(root) as ds, pytest.raises(DatasetError, match="outside the dataset"):
        ds.numeric(0)
    assert any("outside the dataset" in p for p in validate_dataset(root, decode_video=False))


def test_a_video_linked_outside_the_root_is_refused(root):
    path = layout.video_path(root, "observation.images.left", 1)
    path.unlink()
    path.symlink_to("/dev/zero")
    with DaaDataset(root) as ds, pytest.raises(DatasetError, match="outside the dataset"):
        ds.episode(1)


def test_a_data_path_that_is_not_a_regular_file_is_refused(root):
    path = layout.data_path(root, 1)
    path.unlink()
    path.mkdir()
    with DaaDataset(root) as ds, pytest.raises(DatasetError, match="not a regular file"):
        ds.numeric(1)


def test_a_missing_data_file_is_still_a_missing_file_error(root):
    layout.data_path(root, 1).unlink()
    with DaaDataset(root) as ds, pytest.raises(MissingFileError, match="file-001.parquet"):
        ds.numeric(1)


def test_metadata_files_linked_outside_the_root_are_refused(root, tmp_path):
    for name in (INFO, layout.TASKS_PATH):
        outside = tmp_path / "outside"
        outside.write_bytes((root / name).read_bytes())
        (root / name).unlink()
        (root / name).symlink_to(outside)
        with pytest.raises(DatasetError, match="outside the dataset"):
            DaaDataset(root)
        (root / name).unlink()
        outside.rename(root / name)


@pytest.mark.parametrize("value", [-1, "0", None, 1.5])
def test_bad_file_indices_in_the_episodes_table_name_the_episode(root, value):
    path = root / layout.EPISODES_DIR / "chunk-000" / "file-000.parquet"
    table = pq.read_table(path)
    column = ["0", "0"] if value == "0" else [0, value]
    i = table.column_names.index("data/chunk_index")
    table = table.set_column(i, "data/chunk_index", pa.array(column))
    pq.write_table(table, path)
    with DaaDataset(root) as ds, pytest.raises(DatasetError, match=r"episode 1: data/chunk_index"):
        ds.numeric(1)


def _set_episode_column(root, name, values):
    path = root / layout.EPISODES_DIR / "chunk-000" / "file-000.parquet"
    table = pq.read_table(path)
    table = table.set_column(table.column_names.index(name), name, pa.array(values))
    pq.write_table(table, path)


@pytest.mark.parametrize("value", [-3, None, 2.0])
def test_frame_counts_in_the_episodes_table_must_be_integers(root, value):
    _set_episode_column(root, "length", [6, value])  # 2.0 makes the whole column double
    with pytest.raises(DatasetError, match=r"episodes: episode [01]: length .* not a non-neg"):
        DaaDataset(root)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -1.0, 1e300])
def test_a_video_offset_that_is_no_time_is_refused(root, value):
    key = "observation.images.left"
    _set_episode_column(root, f"videos/{key}/from_timestamp", [0.0, value])
    with DaaDataset(root) as ds, pytest.raises(DatasetError, match="from_timestamp"):
        ds.episode(1)


# --- malformed values: one clear line ----------------------------------------------------

def _set(*keys, value):
    """An edit of info.json: set info[k0][k1]... to `value`."""

    def edit(info):
        for key in keys[:-1]:
            info = info[key]
        info[keys[-1]] = value

    return edit


MALFORMED = {
    "fps text": _set("fps", value="ten"),
    "fps zero": _set("fps", value=0),
    "fps fraction": _set("fps", value=29.97),
    "features a list": _set("features", value=["observation.state"]),
    "feature not an object": _set("features", "observation.state", value=3),
    "daa not an object": _set("daa", value=[1]),
    "schema not an object": _set("daa", "schema", value=5),
    "schema out of range": _set("daa", "schema", "image_height", value=-2),
    "calibration not an object": _set("daa", "calibration", value="zed"),
    "calibration bad camera": _set("daa", "calibration", value={"left": 1}),
    "calibration missing key": _set("daa", "calibration", value={"baseline": 0.06}),
    "gop text": _set("features", "observation.images.left", "info", "video.g", value="ten"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_info_values_are_one_line_errors_naming_info_json(root, case, capsys):
    info = json.loads((root / INFO).read_text())
    MALFORMED[case](info)
    (root / INFO).write_text(json.dumps(info))
    assert main(["dataset", "validate", str(root)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and out[0].startswith(str(root / INFO)), out
    assert main(["dataset", "info", str(root)]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("daa:")]
    assert len(err) == 1 and err[0].startswith(f"daa: error: {root / INFO}: "), err


def test_a_calibration_round_trips_and_a_3x4_transform_is_refused(tmp_path, tiny_schema):
    k = CameraIntrinsics(40, 40, 24, 16, 48, 32)  # integers: stored and read back as numbers
    eye = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))
    cal = StereoCalibration(k, k, 0.063, eye, eye)
    root = tmp_path / "ds"
    with DatasetWriter(root, tiny_schema, cal) as w:
        w.write_episode(make_episode(tiny_schema, 3, np.random.default_rng(0)), "t",
                        EpisodeMeta(task_group="grasp"))
    with DaaDataset(root) as ds:
        assert ds.calibration == cal
    with DatasetWriter(root, tiny_schema, cal) as w:  # the same calibration: accepted
        assert w.num_episodes == 1
    info = json.loads((root / INFO).read_text())
    info["daa"]["calibration"]["world_from_left"] = [list(row) for row in eye[:3]]
    (root / INFO).write_text(json.dumps(info))
    with pytest.raises(DatasetError, match=r"info\.json: daa\.calibration .*4x4"):
        DaaDataset(root)


def test_a_list_instead_of_an_object_is_one_line_error(root, capsys):
    (root / INFO).write_text("[1, 2]")
    assert main(["dataset", "info", str(root)]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("daa:")]
    assert err == [f"daa: error: {root / INFO}: must hold a JSON object, got a list"]
