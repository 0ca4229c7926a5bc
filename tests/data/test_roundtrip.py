"""Round trip of every feature through DatasetWriter and DaaDataset."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from daa.data.reader import DaaDataset
from daa.data.schema import (
    CAMERA_KEYS,
    DEPTH_LEFT,
    LEGACY_DEPTH_LEFT,
    EpisodeMeta,
    Schema,
)
from daa.data.synthetic import make_episode
from daa.data.validate import validate_dataset
from daa.data.writer import DatasetWriter

VIDEO_MEAN_ABS_TOL = 4.0
"""Mean absolute pixel error (0..255) allowed after H.264 at crf 18."""
VIDEO_MIN_PSNR_DB = 26.0
"""Lowest PSNR allowed at these tiny 32x48 test images (single pixels at the edges of saturated shapes may be far off:
4:2:0 chroma sub-sampling halves the colour resolution)."""


def test_numeric_features_round_trip_bit_exact_including_nan_gaze(tmp_path, tiny_schema, write_eps):
    written = write_eps(tmp_path / "ds", tiny_schema, [7, 12, 5])
    ds = DaaDataset(tmp_path / "ds")
    assert ds.num_episodes == 3 and ds.num_frames == 24 and len(ds) == 24
    for ep, frames in enumerate(written):
        got = ds.episode(ep, cameras=())
        for key in tiny_schema.numeric_keys:
            assert got[key].dtype == frames[key].dtype
            np.testing.assert_array_equal(got[key], frames[key])
        assert not any(k in got for k in CAMERA_KEYS)
    assert any(np.isnan(f["gaze"]).any() for f in written)


def test_video_frames_round_trip_within_tolerance(tmp_path, tiny_schema, write_eps):
    written = write_eps(tmp_path / "ds", tiny_schema, [15, 9])
    ds = DaaDataset(tmp_path / "ds")
    for ep, frames in enumerate(written):
        got = ds.episode(ep)
        for key in CAMERA_KEYS:
            assert got[key].shape == frames[key].shape and got[key].dtype == np.uint8
            err = got[key].astype(float) - frames[key]
            psnr = 10 * np.log10(255.0**2 / np.mean(err**2))
            assert np.abs(err).mean() < VIDEO_MEAN_ABS_TOL and psnr > VIDEO_MIN_PSNR_DB


def test_random_frame_access_matches_sequential_decode(tmp_path, tiny_schema, write_eps):
    write_eps(tmp_path / "ds", tiny_schema, [25, 30])
    ds = DaaDataset(tmp_path / "ds")
    full = {ep: ds.episode(ep) for ep in range(2)}
    rng = np.random.default_rng(3)
    for i in rng.permutation(len(ds))[:20]:
        ep, t = ds.locate(int(i))
        one = DaaDataset(tmp_path / "ds").frame(int(i))
        for key, value in one.items():
            np.testing.assert_array_equal(value, full[ep][key][t], err_msg=key)
        assert one["index"] == i


def test_frame_decodes_only_the_cameras_asked_for(tmp_path, tiny_schema, write_eps):
    write_eps(tmp_path / "ds", tiny_schema, [4])
    ds = DaaDataset(tmp_path / "ds")
    f = ds.frame(2, cameras=("observation.images.right",))
    assert "observation.images.right" in f and "observation.images.left" not in f
    assert ds._videos.keys() == {(0, "observation.images.right")}


def test_image_kind_and_depth_round_trip_bit_exact(tmp_path):
    schema = Schema(image_height=16, image_width=24, image_kind="image", depth=True)
    rng = np.random.default_rng(0)
    frames = make_episode(schema, 6, rng)
    frames[DEPTH_LEFT] = rng.integers(0, 65535, frames[DEPTH_LEFT].shape, dtype=np.uint16)
    with DatasetWriter(tmp_path / "ds", schema) as w:
        w.write_episode(frames, "t", EpisodeMeta(task_group="grasp"))
    got = DaaDataset(tmp_path / "ds").episode(0)
    for key in schema.features:
        np.testing.assert_array_equal(got[key], frames[key], err_msg=key)
    assert not (tmp_path / "ds" / "videos").exists()


def test_depth_is_stored_outside_lerobots_policy_inputs(tmp_path):
    """`depth.left` as a uint16 (H, W) array: LeRobot loads it, and since it is neither an
    image nor an `observation.*` key, `lerobot-train` of any policy leaves it out."""
    schema = Schema(image_height=16, image_width=24, depth=True)
    frames = make_episode(schema, 5, np.random.default_rng(1))
    with DatasetWriter(tmp_path / "ds", schema) as w:
        w.write_episode(frames, "t", EpisodeMeta(task_group="grasp"))
    info = json.loads((tmp_path / "ds" / "meta" / "info.json").read_text())
    assert info["features"][DEPTH_LEFT] == {
        "dtype": "uint16", "shape": [16, 24], "names": ["height", "width"],
        "info": {"depth_unit": "mm"}}
    assert not any(k.startswith("observation.") and v["dtype"] not in ("video", "image")
                   and k != "observation.state" for k, v in info["features"].items())
    table = pq.read_table(next((tmp_path / "ds" / "data").rglob("*.parquet")), columns=[DEPTH_LEFT])
    assert pa.types.is_fixed_size_list(table.schema.field(DEPTH_LEFT).type)
    np.testing.assert_array_equal(DaaDataset(tmp_path / "ds").episode(0)[DEPTH_LEFT], frames[DEPTH_LEFT])


@pytest.mark.parametrize("storage", ["image", "legacy-array"])
def test_an_older_depth_form_reads_and_resumes_in_its_own_form(tmp_path, storage):
    """Older datasets keep depth under `observation.depth.left`, as LeRobot's 16-bit PNG
    depth camera or (the oldest, whose daa block says nothing of it) as nested lists; the
    simulator hands depth under `depth.left`, and a resume writes it in the dataset's form."""
    old = Schema(image_height=16, image_width=24, depth=True, depth_storage=storage)
    assert old.depth_key == LEGACY_DEPTH_LEFT
    rng = np.random.default_rng(2)
    first = make_episode(old, 4, rng)
    with DatasetWriter(tmp_path / "ds", old) as w:
        w.write_episode(first, "t", EpisodeMeta(task_group="grasp"))
    info_file = tmp_path / "ds" / "meta" / "info.json"
    info = json.loads(info_file.read_text())
    del info["daa"]["schema"]["depth_storage"]
    info_file.write_text(json.dumps(info))
    ds = DaaDataset(tmp_path / "ds")
    assert ds.schema == old
    second = make_episode(old, 3, rng)
    with DatasetWriter(tmp_path / "ds", ds.schema) as w:
        w.write_episode(second, "t", EpisodeMeta(task_group="grasp"))
    ds = DaaDataset(tmp_path / "ds")
    for ep, frames in enumerate((first, second)):
        np.testing.assert_array_equal(ds.episode(ep)[LEGACY_DEPTH_LEFT], frames[DEPTH_LEFT])
    assert validate_dataset(tmp_path / "ds") == []


def test_tasks_metadata_and_bookkeeping_are_stored(tmp_path, tiny_schema, write_eps):
    write_eps(tmp_path / "ds", tiny_schema, [3, 4, 5], tasks=["b", "a", "b"])
    ds = DaaDataset(tmp_path / "ds")
    assert ds.tasks == ["b", "a"]
    assert [ds.episode_task(e) for e in range(3)] == ["b", "a", "b"]
    assert ds.episode_meta(1) == EpisodeMeta(task_group="place", seed=1)
    assert [r["length"] for r in ds.episodes] == [3, 4, 5]
    ep = ds.episode(2, cameras=())
    np.testing.assert_array_equal(ep["index"], np.arange(7, 12))
    np.testing.assert_allclose(ep["timestamp"], np.arange(5) / ds.fps, atol=1e-6)
    assert (ep["task_index"] == 0).all() and (ep["episode_index"] == 2).all()


def test_reopening_appends_and_keeps_earlier_episodes(tmp_path, tiny_schema, write_eps):
    first = write_eps(tmp_path / "ds", tiny_schema, [4, 5])
    with DatasetWriter(tmp_path / "ds", tiny_schema) as w:
        assert w.num_episodes == 2
        assert [m.seed for m in w.episode_metas()] == [0, 1]
        extra = make_episode(tiny_schema, 6, np.random.default_rng(9))
        assert w.write_episode(extra, "new task", EpisodeMeta(task_group="pick")) == 2
    ds = DaaDataset(tmp_path / "ds")
    assert ds.num_episodes == 3 and ds.tasks == ["task 0", "task 1", "new task"]
    np.testing.assert_array_equal(ds.episode(0, cameras=())["action"], first[0]["action"])
    np.testing.assert_array_equal(ds.episode(2, cameras=())["index"], np.arange(9, 15))


def test_stats_are_nan_aware_and_match_the_whole_dataset(tmp_path, tiny_schema, write_eps):
    written = write_eps(tmp_path / "ds", tiny_schema, [10, 20, 7])
    s = DaaDataset(tmp_path / "ds").stats
    state = np.concatenate([f["observation.state"] for f in written]).astype(np.float64)
    np.testing.assert_allclose(s["observation.state"]["mean"], state.mean(0), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(s["observation.state"]["std"], state.std(0), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(s["observation.state"]["min"], state.min(0))
    gaze = np.concatenate([f["gaze"] for f in written]).astype(np.float64)
    np.testing.assert_allclose(s["gaze"]["mean"], np.nanmean(gaze, 0), rtol=1e-6)
    assert s["gaze"]["count"].tolist() == [37]
    for key in ("q01", "q10", "q50", "q90", "q99"):
        assert np.isfinite(s["gaze"][key]).all()
    img = s["observation.images.left"]
    assert (
        np.asarray(img["mean"]).shape == (3, 1, 1)
        and 0 <= img["min"].min() <= img["max"].max() <= 1
    )


@pytest.mark.parametrize("bad", ["", None])
def test_empty_task_is_refused(tmp_path, tiny_schema, bad):
    from daa.errors import SchemaError

    frames = make_episode(tiny_schema, 3, np.random.default_rng(0))
    with DatasetWriter(tmp_path / "ds", tiny_schema) as w, pytest.raises(SchemaError):
        w.write_episode(frames, bad, EpisodeMeta(task_group="grasp"))


def test_round_trip_report_of_the_main_job_passes(tmp_path):
    from daa.data.roundtrip import round_trip

    result = round_trip(tmp_path / "demo", episodes=2, length=6)
    assert result.numeric_exact and result.problems == [] and result.frames == 12
    assert result.video_psnr_db > 26 and "round trip PASSED" in result.report()
    assert round_trip(tmp_path / "demo", episodes=1, length=4).episodes == 1  # overwrites


def test_reader_pickles_without_decoders_for_dataloader_workers(tmp_path, tiny_schema, write_eps):
    import pickle

    write_eps(tmp_path / "ds", tiny_schema, [5, 6])
    ds = DaaDataset(tmp_path / "ds")
    before = ds.frame(8)
    clone = pickle.loads(pickle.dumps(ds))
    assert not clone._videos
    for key, value in clone.frame(8).items():
        np.testing.assert_array_equal(value, before[key])


def test_lossless_cameras_survive_numeric_cache_eviction(tmp_path):
    schema = Schema(image_height=16, image_width=24, image_kind="image")
    rng = np.random.default_rng(0)
    eps = [make_episode(schema, 3, rng) for _ in range(3)]
    with DatasetWriter(tmp_path / "ds", schema) as w:
        for frames in eps:
            w.write_episode(frames, "t", EpisodeMeta(task_group="grasp"))
    ds = DaaDataset(tmp_path / "ds", cache_episodes=1)
    for ep in (0, 1, 2, 0):
        np.testing.assert_array_equal(
            ds.episode(ep)["observation.images.left"], eps[ep]["observation.images.left"]
        )


def test_reopening_a_sound_dataset_leaves_meta_byte_for_byte(tmp_path, tiny_schema, write_eps):
    write_eps(tmp_path / "ds", tiny_schema, [4, 5])
    meta = tmp_path / "ds" / "meta"
    before = {p: p.read_bytes() for p in meta.rglob("*") if p.is_file()}
    DatasetWriter(tmp_path / "ds", tiny_schema).close()
    assert {p: p.read_bytes() for p in meta.rglob("*") if p.is_file()} == before


def test_numeric_reads_neither_images_nor_depth(tmp_path):
    schema = Schema(image_height=16, image_width=24, image_kind="image", depth=True)
    with DatasetWriter(tmp_path / "ds", schema) as w:
        w.write_episode(
            make_episode(schema, 4, np.random.default_rng(0)), "t", EpisodeMeta(task_group="grasp")
        )
    ds = DaaDataset(tmp_path / "ds")
    assert DEPTH_LEFT not in ds.numeric(0) and "observation.images.left" not in ds.numeric(0)
    assert not ds._lossless
    assert ds.frame(1, cameras=(DEPTH_LEFT,))[DEPTH_LEFT].shape == (16, 24)
    assert set(ds._lossless[0]) == {DEPTH_LEFT}


def test_a_failed_write_leaves_the_writer_and_dataset_as_before(tmp_path, tiny_schema, monkeypatch):
    from daa.data import writer as writer_module

    rng = np.random.default_rng(0)
    with DatasetWriter(tmp_path / "ds", tiny_schema) as w:
        w.write_episode(make_episode(tiny_schema, 3, rng), "kept", EpisodeMeta(task_group="grasp"))

        def broken(*args, **kwargs):
            raise OSError("disk full")

        monkeypatch.setattr(writer_module, "encode_video", broken)
        with pytest.raises(OSError, match="disk full"):
            w.write_episode(
                make_episode(tiny_schema, 3, rng), "lost", EpisodeMeta(task_group="grasp")
            )
        monkeypatch.undo()
        assert w.num_episodes == 1
        w.write_episode(make_episode(tiny_schema, 4, rng), "next", EpisodeMeta(task_group="place"))
    ds = DaaDataset(tmp_path / "ds")
    assert ds.tasks == ["kept", "next"] and ds.num_frames == 7
