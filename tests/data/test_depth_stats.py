"""Depth statistics stay small: one scale per map, not ten numbers per pixel."""

import numpy as np
import pytest

from daa.data import stats
from daa.data.reader import DaaDataset
from daa.data.schema import DEPTH_LEFT, EpisodeMeta, Schema
from daa.data.synthetic import make_episode, sample_calibration
from daa.data.validate import validate_dataset
from daa.data.writer import DatasetWriter

SCHEMA = Schema(image_height=24, image_width=32, depth=True)


def _write(root, episodes, start=0, form=None):
    with DatasetWriter(root, SCHEMA, sample_calibration(SCHEMA)) as w:
        if form:  # "each": older daa datasets' per-pixel form; "columns": LeRobot's for (H, W)
            w._stats_form = {DEPTH_LEFT: form}
        for i in range(start, start + episodes):
            frames = make_episode(SCHEMA, 6, np.random.default_rng(i))
            w.write_episode(frames, "grasp the cube", EpisodeMeta(task_group="grasp", seed=i))


def test_depth_stats_are_over_the_whole_map(tmp_path):
    _write(tmp_path / "d", 2)
    ds = DaaDataset(tmp_path / "d")
    s = ds.stats[DEPTH_LEFT]
    assert np.shape(s["mean"]) == (1,) and np.shape(s["std"]) == (1,)
    depth = np.concatenate([make_episode(SCHEMA, 6, np.random.default_rng(i))[DEPTH_LEFT] for i in range(2)])
    assert np.isclose(s["mean"][0], depth.mean(), rtol=1e-6)
    assert validate_dataset(tmp_path / "d") == []


@pytest.mark.parametrize("form, shape", [("each", (24 * 32,)), ("columns", (32,))])
def test_a_dataset_of_another_stats_form_resumes_in_its_own(tmp_path, form, shape):
    _write(tmp_path / "d", 2, form=form)
    _write(tmp_path / "d", 1, start=2)  # a new writer must keep merging in that form
    ds = DaaDataset(tmp_path / "d")
    assert ds.num_episodes == 3
    assert np.shape(ds.stats[DEPTH_LEFT]["mean"]) == shape
    assert validate_dataset(tmp_path / "d") == []


def test_whole_reduces_every_value():
    d = np.arange(2 * 3 * 4, dtype=np.uint16).reshape(2, 3, 4)
    s = stats.feature_stats(d, form="whole")
    assert s["mean"].shape == (1,) and s["max"][0] == 23 and s["min"][0] == 0
