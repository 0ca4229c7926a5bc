import json

import numpy as np
import pytest
import torch

from daa.data.loader import (
    AUGMENT_IDENTITY,
    SampleSettings,
    StepBatches,
    TrainingSamples,
    apply_augment,
    augment_params,
    eval_batches,
    make_loader,
    select_episodes,
    split_episodes,
)
from daa.data.normalize import Normalizer
from daa.data.schema import ACTION, DUAL_ACTION, GAZE, STATE, EpisodeMeta, Schema
from daa.data.views import ViewSettings, ViewStore, build_views
from daa.errors import ConfigError, DatasetError
from daa.fovea import Fovea

TASKS = ["grasp the red nut", "place the cup", "grasp the blue bolt"]
GROUPS = ["grasp", "place", "grasp"]


class FakeDataset:
    """Three episodes of random frames with the reader's interface."""

    def __init__(self, root, lengths=(6, 8, 10)):
        self.root = root
        (root / "meta").mkdir(parents=True)
        (root / "meta" / "info.json").write_text(json.dumps({"lengths": list(lengths)}))
        self.schema = Schema(image_height=32, image_width=64)
        self.lengths, self.tasks = lengths, TASKS

    @property
    def num_episodes(self):
        return len(self.lengths)

    def numeric(self, ep):
        rng = np.random.default_rng(ep)
        n = self.lengths[ep]
        state = rng.normal(size=(n, 20)).astype(np.float32)
        gaze = rng.uniform(0.3, 0.7, (n, 4)).astype(np.float32)
        return {STATE: state, ACTION: state + 0.1, GAZE: gaze, DUAL_ACTION: (np.arange(n) % 4 == 3)[:, None]}

    def episode(self, ep, start=0, stop=None, cameras=()):
        rng = np.random.default_rng(100 + ep)
        frames = rng.integers(0, 256, (self.lengths[ep], 32, 64, 3), dtype=np.uint8)
        return {k: frames[start:stop] for k in cameras}

    def episode_task(self, ep):
        return TASKS[ep]

    def episode_meta(self, ep):
        return EpisodeMeta(task_group=GROUPS[ep])


@pytest.fixture(scope="module")
def store_path(tmp_path_factory):
    ds = FakeDataset(tmp_path_factory.mktemp("ds"))
    return build_views(ds, ViewSettings(global_height=16, global_width=32, fovea=Fovea(size=8), margin=0.5), progress=False)


def samples(store_path, **kw):
    store = ViewStore(store_path)
    nrm = Normalizer.from_arrays(store["state"], store["action"] - store["state"])
    frames = np.arange(store.num_frames)
    return TrainingSamples(store_path, frames, nrm, SampleSettings(**kw))


def test_select_episodes_filters_by_task_pattern_and_task_group(store_path):
    store = ViewStore(store_path)
    assert select_episodes(store) == [0, 1, 2]
    assert select_episodes(store, task_groups=["grasp"]) == [0, 2]
    assert select_episodes(store, tasks=["*blue*"]) == [2]
    assert select_episodes(store, tasks=["place the cup"], task_groups=["place"]) == [1]
    with pytest.raises(DatasetError, match="task group 'bottle'"):
        select_episodes(store, task_groups=["bottle"])
    with pytest.raises(DatasetError, match="no episode with task"):
        select_episodes(store, tasks=["fold the shirt"])
    with pytest.raises(DatasetError, match="both"):
        select_episodes(store, tasks=["place the cup"], task_groups=["grasp"])


def test_split_is_by_episode_fixed_by_seed_and_keeps_both_sides():
    train, val = split_episodes(range(100), 0.05, seed=3)
    assert len(val) == 5 and len(train) == 95 and not set(train) & set(val)
    assert split_episodes(range(100), 0.05, seed=3) == (train, val)
    assert split_episodes(range(100), 0.05, seed=4) != (train, val)
    assert split_episodes([7, 8], 0.05, seed=0)[1] in ([7], [8])
    assert split_episodes([7], 0.05, seed=0) == ([7], [])


def test_sample_has_model_inputs_and_targets_with_the_right_shapes(store_path):
    s = samples(store_path)[3]
    assert s["global_image"].shape == (3, 16, 32) and s["global_image"].dtype == torch.uint8
    assert s["fovea_left"].shape == (3, 8, 8) and s["fovea_right"].shape == (3, 8, 8)
    assert s["state"].shape == (20,) and s["gaze"].shape == (4,)
    assert s["global"].shape == (20, 20) and s["global_mask"].shape == (20,)
    assert s["local"].shape == (20,) and s["goal"].shape == (20,)
    assert s["dual_action"].item() == 1 and s["task_index"].item() == 0
    # frame 3 of a 6-frame episode: its own command a3, then a4, a5, then masked
    assert s["global_mask"].tolist() == [True] * 3 + [False] * 17


def test_targets_are_the_normalised_commands_and_command_deltas(store_path):
    ds = samples(store_path)
    store = ds.store
    s = ds[0]
    raw = ds.normalizer.unnormalize_state(s["global"][:2].numpy())
    assert np.allclose(raw, store["action"][:2], atol=1e-5)
    delta = ds.normalizer.unnormalize_delta(s["local"].numpy())
    assert np.allclose(delta, store["action"][0] - store["state"][0], atol=1e-5)
    assert np.allclose(ds.normalizer.unnormalize_state(s["goal"].numpy()), store["action"][5], atol=1e-5)


def test_a_chunked_local_target_is_the_next_commands_minus_the_state_in_per_step_units(store_path):
    from daa.data.targets import local_chunk

    store = ViewStore(store_path)
    frames = np.arange(store.num_frames)
    chunks = local_chunk(store["state"], store["action"], 4, frames, store["episode_end"])
    nrm = Normalizer.from_arrays(store["state"], chunks[:, 0], chunks=chunks)
    ds = TrainingSamples(store_path, frames, nrm, SampleSettings(chunk=4))
    s = ds[4]  # frame 4 of a 6-frame episode: a4, a5, then a5 held
    assert s["local_chunk"].shape == (4, 20)
    raw = nrm.unnormalize_chunk(s["local_chunk"].numpy())
    expected = store["action"][[4, 5, 5, 5]] - store["state"][4]
    assert np.allclose(raw, expected, atol=1e-5)
    assert "local_chunk" not in samples(store_path)[4]


def test_the_previous_command_is_the_last_one_sent_and_the_state_at_an_episode_start(store_path):
    ds = samples(store_path)
    store, nrm = ds.store, ds.normalizer
    previous = [nrm.unnormalize_state(ds[i]["previous"].numpy()) for i in (0, 1, 5, 6, 7)]
    assert np.allclose(previous[0], store["state"][0], atol=1e-5)  # episode 0 starts
    assert np.allclose(previous[1], store["action"][0], atol=1e-5)
    assert np.allclose(previous[2], store["action"][4], atol=1e-5)
    assert np.allclose(previous[3], store["state"][6], atol=1e-5)  # episode 1 starts at frame 6
    assert np.allclose(previous[4], store["action"][6], atol=1e-5)


def test_with_velocity_the_previous_is_the_last_state_and_the_state_at_an_episode_start(store_path):
    ds = samples(store_path, previous="state")
    store, nrm = ds.store, ds.normalizer
    previous = [nrm.unnormalize_state(ds[i]["previous"].numpy()) for i in (0, 1, 6, 7)]
    assert np.allclose(previous[0], store["state"][0], atol=1e-5)
    assert np.allclose(previous[1], store["state"][0], atol=1e-5)
    assert np.allclose(previous[2], store["state"][6], atol=1e-5)  # episode 1 starts at frame 6
    assert np.allclose(previous[3], store["state"][6], atol=1e-5)


def test_without_jitter_the_fovea_is_the_centre_of_the_stored_crop(store_path):
    ds = samples(store_path, jitter=0.0)
    s = ds[2]
    stored = ds.store["fovea_left"][2]  # 12 x 12, window 8 at offset 2
    assert np.array_equal(s["fovea_left"].permute(1, 2, 0).numpy(), stored[2:10, 2:10])
    assert np.allclose(s["gaze"].numpy(), ds.store["gaze_filled"][2])


def test_jitter_moves_the_window_and_the_gaze_together_and_is_reproducible(store_path):
    ds = samples(store_path, jitter=0.2)
    shifted = [ds[(e, 4)] for e in range(8)]
    gazes = np.stack([s["gaze"].numpy() for s in shifted])
    assert np.ptp(gazes[:, 0]) > 0  # different epochs, different shifts
    assert np.allclose(gazes[:, 0] - gazes[:, 2], gazes[0, 0] - gazes[0, 2])  # both eyes alike
    again = ds[(3, 4)]
    assert torch.equal(again["fovea_left"], shifted[3]["fovea_left"])
    # the shift stays inside the margin: at most 2 px of 8, i.e. 2 * 0.2 / 8 of the width
    assert np.all(np.abs(gazes[:, 0] - ds.store["gaze_filled"][4, 0]) <= 2 * 0.2 / 8 + 1e-6)


def test_augment_applies_one_change_to_every_image_of_a_sample():
    img = torch.full((1, 3, 4, 4), 0.4)
    p = torch.from_numpy(augment_params(np.random.default_rng(0), color=0.0, lighting=0.5))[None]
    a, b = apply_augment(img, p), apply_augment(img.clone(), p)
    assert torch.equal(a, b) and not torch.allclose(a, img)
    assert torch.allclose(apply_augment(img, torch.from_numpy(AUGMENT_IDENTITY)[None]), img)
    assert augment_params(np.random.default_rng(0), 0.0, 0.0).tolist() == AUGMENT_IDENTITY.tolist()


def test_augment_gains_scale_channels_and_results_stay_in_range():
    img = torch.full((1, 3, 2, 2), 0.5)
    out = apply_augment(img, torch.tensor([[2.0, 1.0, 0.5, 0.0, 0.0, 0.0]]))
    assert out[0, :, 0, 0].tolist() == [1.0, 0.5, 0.25]
    assert apply_augment(img, torch.tensor([[1.0, 1.0, 1.0, 0.9, 0.0, 0.0]])).max() == 1.0


def test_samples_carry_augmentation_parameters_only_when_asked(store_path):
    assert "augment" not in samples(store_path)[0]
    p = samples(store_path, color=0.2, lighting=0.2)[(1, 0)]["augment"]
    assert p.shape == (6,) and not torch.equal(p, torch.from_numpy(AUGMENT_IDENTITY))


def test_step_batches_give_the_same_samples_to_two_processes_as_to_one_accumulating_two():
    one = list(StepBatches(40, 8, epoch=1, seed=0, world=1, accum=2))
    r0 = list(StepBatches(40, 8, epoch=1, seed=0, rank=0, world=2))
    r1 = list(StepBatches(40, 8, epoch=1, seed=0, rank=1, world=2))
    assert one[0::2] == r0 and one[1::2] == r1
    assert len(one) == 10 and all(len(b) == 4 for b in one)
    flat = [p for b in one for _, p in b]
    assert sorted(flat) == list(range(40))


def test_step_batches_resume_from_a_step_and_change_order_each_epoch():
    full = list(StepBatches(30, 5, epoch=0, seed=1))
    assert list(StepBatches(30, 5, epoch=0, seed=1, start_step=4)) == full[4:]
    assert list(StepBatches(30, 5, epoch=1, seed=1)) != full
    with pytest.raises(ConfigError, match="split"):
        StepBatches(30, 5, epoch=0, seed=0, world=2)


def test_eval_batches_cover_every_sample_once_across_processes():
    a, b = eval_batches(11, 4, 0, 2), eval_batches(11, 4, 1, 2)
    got = sorted(p for batch in a + b for _, p in batch)
    assert got == list(range(11))


def test_worker_processes_give_the_same_batches_as_the_main_process(store_path):
    ds = samples(store_path, jitter=0.1, color=0.2, lighting=0.2)
    batches = StepBatches(len(ds), 4, epoch=0, seed=0)
    a = [b["fovea_left"] for b in make_loader(ds, batches, 0)]
    b = [b["fovea_left"] for b in make_loader(ds, batches, 2)]
    assert len(a) == len(b) == 6 and all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_shifted_gaze_view_moves_the_label_with_the_pixels():
    from daa.data.loader import shift_view

    img = np.zeros((18, 32, 3), np.uint8)
    img[9, 16] = 255  # the gazed-at pixel, at x = 16.5 / 32, y = 9.5 / 18
    gaze = np.array([16.5 / 32, 9.5 / 18], np.float32)
    for seed in range(20):
        out, moved = shift_view(img, gaze, np.random.default_rng(seed), 0.25)
        y, x = np.argwhere(out[..., 0] == 255)[0]
        assert np.allclose(moved, [(x + 0.5) / 32, (y + 0.5) / 18], atol=1e-6)
    edge = np.array([0.99, 0.5], np.float32)  # a point that a shift right pushes out of view
    for seed in range(20):
        dx = np.round(np.random.default_rng(seed).uniform(-0.25, 0.25, 2)[0] * 32)
        _, moved = shift_view(img, edge, np.random.default_rng(seed), 0.25)
        assert np.isnan(moved).all() == (0.99 + dx / 32 > 1)


def test_previous_command_noise_moves_positions_and_grippers_only_and_is_reproducible(store_path):
    from daa.data.loader import perturb_command

    command = np.zeros(20, np.float32)
    command[[3, 7, 13, 17]] = 1.0  # identity 6D rotations
    command[[9, 19]] = 0.5
    a = perturb_command(command, np.random.default_rng(3), 0.01)
    b = perturb_command(command, np.random.default_rng(3), 0.01)
    assert np.array_equal(a, b)
    moved = np.flatnonzero(a != command)
    assert set(moved) <= {0, 1, 2, 9, 10, 11, 12, 19} and len(moved) >= 6
    assert np.abs(a[[0, 1, 2, 10, 11, 12]]).max() < 0.06  # 6 sigma
    noisy = samples(store_path, previous_noise=0.01)
    assert not np.allclose(noisy[1]["previous"].numpy(), samples(store_path)[1]["previous"].numpy())


def test_a_sample_without_images_holds_the_same_numbers(store_path):
    """A training reads only the images its networks use (a policy on cached vision maps
    none): leaving the others out must not change a single target or random draw."""
    kw = dict(jitter=0.2, color=0.3, lighting=0.3, gaze_shift=0.2, previous_noise=0.01)
    both = samples(store_path, **kw)
    for images, kept in (((), set()), (("global",), {"global_image"}),
                         (("fovea",), {"fovea_left", "fovea_right"})):
        some = samples(store_path, images=images, **kw)
        for key in ((1, 3), (2, 7)):  # (epoch, frame)
            a, b = both[key], some[key]
            assert set(a) - set(b) == {"global_image", "fovea_left", "fovea_right"} - kept
            for name, value in b.items():
                assert torch.equal(a[name], value), name
    with pytest.raises(ConfigError, match="global and fovea"):
        SampleSettings(images=("depth",))
