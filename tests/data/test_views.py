import json
from types import SimpleNamespace

import numpy as np
import pytest

from daa.data.schema import (
    ACTION,
    DUAL_ACTION,
    GAZE,
    IMAGE_LEFT,
    IMAGE_RIGHT,
    STATE,
    EpisodeMeta,
    Schema,
)
from daa.data.targets import episode_targets
from daa.data.views import ViewSettings, ViewStore, build_views, view_dir
from daa.errors import DatasetError
from daa.fovea import Fovea


class FakeDataset:
    """The reader's interface over arrays: pixel (x, y) of frame t holds (x, y, t) mod 256."""

    def __init__(self, root, lengths=(5, 7), width=64, height=32, drop=None):
        self.root = root
        (root / "meta").mkdir(parents=True, exist_ok=True)
        (root / "meta" / "info.json").write_text(json.dumps({"lengths": list(lengths)}))
        self.schema = Schema(image_height=height, image_width=width)
        self.lengths = lengths
        self.tasks = ["grasp the red nut", "place the cup"]
        self.drop = drop
        self.decoded = 0

    @property
    def num_episodes(self):
        return len(self.lengths)

    def numeric(self, ep):
        n = self.lengths[ep]
        state = np.tile(np.arange(n, dtype=np.float32)[:, None] + 10 * ep, (1, 20))
        gaze = np.tile(np.array([0.5, 0.5, 0.25, 0.5], np.float32), (n, 1))
        gaze[1] = np.nan
        d = {STATE: state, ACTION: state + 1, GAZE: gaze, DUAL_ACTION: (np.arange(n) >= n - 2)[:, None]}
        d.pop(self.drop, None)
        return d

    def episode(self, ep, start=0, stop=None, cameras=()):
        stop = self.lengths[ep] if stop is None else stop
        h, w = self.schema.image_height, self.schema.image_width
        yy, xx = np.mgrid[0:h, 0:w]
        frames = np.stack([np.stack([xx, yy, np.full_like(xx, t)], -1) for t in range(start, stop)])
        self.decoded += stop - start
        return {k: frames.astype(np.uint8) for k in cameras}

    def episode_task(self, ep):
        return self.tasks[ep % 2]

    def episode_meta(self, ep):
        return EpisodeMeta(task_group="grasp" if ep % 2 == 0 else "place")


SETTINGS = ViewSettings(global_height=16, global_width=32, fovea=Fovea(side_frac=0.25, size=8), margin=0.5,
                        chunk=3)


def test_build_views_stores_every_frame_and_the_target_indices(tmp_path):
    ds = FakeDataset(tmp_path / "ds")
    store = ViewStore(build_views(ds, SETTINGS, progress=False))
    assert store.num_frames == 12 and store.num_episodes == 2
    assert store["global"].shape == (12, 16, 32, 3)
    assert store["fovea_left"].shape == (12, 12, 12, 3)  # 8 * (1 + 0.5)
    # the third channel of every pixel is the frame number within the episode
    assert store["fovea_left"][5 + 4, 6, 6, 2] == 4
    # lost gaze (frame 1) is filled from frame 0
    assert np.allclose(store["gaze_filled"][1], [0.5, 0.5, 0.25, 0.5])
    assert np.isnan(store["gaze"][1]).all()
    # global targets through the stored indices equal the per-episode targets
    st = ds.numeric(1)
    ref = episode_targets(st[STATE], st[ACTION], st[DUAL_ACTION], st[GAZE])
    for t in range(7):
        i = 5 + t
        k = i + np.arange(20)
        last = store["last_global"][i]
        assert np.array_equal(k <= last, ref["global_mask"][t])
        assert np.array_equal(store["action"][np.minimum(k, last)], ref["global"][t])
    assert store.task_index_of(6) == 1 and store.episodes[1]["task_group"] == "place"


def test_fovea_crop_spans_the_margin_around_the_gaze(tmp_path):
    ds = FakeDataset(tmp_path / "ds", width=64, height=32)
    store = ViewStore(build_views(ds, SETTINGS, progress=False))
    # side = 0.25 * 64 * 1.5 = 24 px around x = 32 (left gaze) and x = 16 (right gaze)
    left, right = store["fovea_left"][0], store["fovea_right"][0]
    assert abs(int(left[0, 0, 0]) - 21) <= 1 and abs(int(left[0, -1, 0]) - 43) <= 1
    assert abs(int(right[0, 0, 0]) - 5) <= 1 and abs(int(left[0, 0, 1]) - 5) <= 1


def test_views_are_reused_and_rebuilt_only_when_meta_or_settings_change(tmp_path):
    ds = FakeDataset(tmp_path / "ds")
    first = build_views(ds, SETTINGS, progress=False)
    decoded = ds.decoded
    assert build_views(ds, SETTINGS, progress=False) == first and ds.decoded == decoded
    other = ViewSettings(**{**SETTINGS.__dict__, "margin": 0.25})
    assert build_views(ds, other, progress=False) != first
    (tmp_path / "ds" / "meta" / "info.json").write_text("{}")
    assert view_dir(ds.root, SETTINGS) != first
    # chunk size only changes how the store is built, not what it holds
    assert view_dir(ds.root, SETTINGS) == view_dir(ds.root, ViewSettings(**{**SETTINGS.__dict__, "chunk": 9}))


def test_views_dir_option_puts_the_store_outside_the_dataset(tmp_path):
    ds = FakeDataset(tmp_path / "ds")
    path = build_views(ds, SETTINGS, views_dir=tmp_path / "cache", progress=False)
    assert path.parent == tmp_path / "cache" and (path / "view.json").is_file()


def test_a_dataset_without_gaze_is_refused_naming_the_feature(tmp_path):
    ds = FakeDataset(tmp_path / "ds", drop=GAZE)
    with pytest.raises(DatasetError, match="gaze"):
        build_views(ds, SETTINGS, progress=False)
    assert not any((tmp_path / "ds" / "views").glob("*"))  # nothing half-written is left


def test_a_failed_build_leaves_no_store(tmp_path):
    ds = FakeDataset(tmp_path / "ds")
    ds.episode = lambda *a, **k: {IMAGE_LEFT: np.zeros((1, 32, 64, 3), np.uint8), IMAGE_RIGHT: None}
    with pytest.raises(DatasetError):
        build_views(ds, SETTINGS, progress=False)
    assert not any((tmp_path / "ds" / "views").glob("*"))


def test_opening_an_incomplete_store_is_a_dataset_error(tmp_path):
    with pytest.raises(DatasetError, match="view.json"):
        ViewStore(tmp_path)


def test_not_a_dataset_is_refused(tmp_path):
    with pytest.raises(DatasetError, match="meta"):
        build_views(SimpleNamespace(root=tmp_path), SETTINGS, progress=False)


def test_worker_processes_build_the_same_store_as_one_process(tmp_path):
    from daa.data.reader import DaaDataset
    from daa.data.synthetic import write_sample_dataset

    root = write_sample_dataset(tmp_path / "ds", episodes=3, length=6, schema=Schema(image_height=32, image_width=64))
    ds = DaaDataset(root)
    one = ViewStore(build_views(ds, SETTINGS, progress=False))
    two = ViewStore(build_views(ds, SETTINGS, views_dir=tmp_path / "other", progress=False, workers=2))
    for name in ("global", "fovea_left", "fovea_right", "last_global"):
        assert np.array_equal(one[name], two[name]), name


def test_the_view_store_lives_in_the_cache_never_in_the_dataset(tmp_path, monkeypatch):
    from daa.data.synthetic import write_sample_dataset
    from daa.data.views import ViewSettings, view_dir

    data = write_sample_dataset(tmp_path / "data", episodes=1, length=5)
    monkeypatch.setenv("DAA_VIEWS_CACHE", str(tmp_path / "cache"))
    where = view_dir(data, ViewSettings())
    assert where.parent == tmp_path / "cache" and where.name.startswith("data-")
    assert view_dir(data, ViewSettings(), tmp_path / "mine").parent == tmp_path / "mine"


def test_the_policy_gaze_takes_its_right_eye_from_the_depth_as_the_controller_does(tmp_path):
    """With depth, the stored gaze's right eye is the controller's (left gaze + the
    fixation's depth), not the recorded one; the left eye and the raw gaze stay."""
    from daa.data.schema import DEPTH_LEFT, CameraIntrinsics, StereoCalibration
    from daa.data.views import policy_gaze

    ds = FakeDataset(tmp_path / "d")
    w, h = ds.schema.image_width, ds.schema.image_height
    eye = tuple(tuple(float(v) for v in row) for row in np.eye(4))
    k = CameraIntrinsics(w, w, w / 2, h / 2, w, h)
    ds.calibration = StereoCalibration(k, k, 0.063, eye, eye)
    ds.schema = Schema(image_height=h, image_width=w, depth=True)
    ds.episode = lambda ep, cameras=(): {DEPTH_LEFT: np.full((ds.lengths[ep], h, w), 2000, np.uint16)}
    raw = ds.numeric(0)[GAZE]
    g = policy_gaze(ds, 0, raw, SETTINGS)
    assert np.isfinite(g).all()
    np.testing.assert_allclose(g[:, 0], 0.5)  # the lost frame 1 filled from frame 0
    np.testing.assert_allclose(g[:, 2], 0.5 - 0.063 / 2.0, atol=1e-6)  # disparity f B / Z
    ds.schema = Schema(image_height=h, image_width=w)  # no depth: the recorded right eye
    np.testing.assert_allclose(policy_gaze(ds, 0, raw, SETTINGS)[:, 2], 0.25)
