import numpy as np
import pytest
import torch

from daa.data.normalize import Normalizer
from daa.errors import CheckpointError, DatasetError


def make():
    rng = np.random.default_rng(0)
    states = rng.normal(2.0, 3.0, (500, 20))
    states[:, 9] = 1.0  # a gripper that never moves
    return Normalizer.from_arrays(states, rng.normal(0, 1e-3, (500, 20)))


def test_normalize_then_unnormalize_is_the_identity_for_numpy_and_torch():
    n = make()
    x = np.random.default_rng(1).normal(size=(4, 20)).astype(np.float32)
    assert np.allclose(n.unnormalize_state(n.normalize_state(x)), x, atol=1e-5)
    t = torch.from_numpy(x)
    assert torch.allclose(n.unnormalize_delta(n.normalize_delta(t)), t, atol=1e-6)


def test_constant_dimensions_get_the_std_floor():
    n = make()
    assert n.state_std[9] == pytest.approx(1e-2)
    assert np.isfinite(n.normalize_state(np.zeros(20))).all()


def test_save_and_load_round_trip_without_pickle(tmp_path):
    n = make()
    n.save(tmp_path)
    assert (tmp_path / "normalizer.safetensors").is_file() and (tmp_path / "normalizer.json").is_file()
    assert Normalizer.load(tmp_path).equals(n)


def test_missing_statistics_are_checkpoint_errors(tmp_path):
    with pytest.raises(CheckpointError, match="normaliser"):
        Normalizer.load(tmp_path)


def test_from_stats_reads_the_dataset_state_statistics():
    stats = {"observation.state": {"mean": [1.0] * 20, "std": [2.0] * 20}}
    n = Normalizer.from_stats(stats, np.zeros((3, 20)))
    assert np.allclose(n.state_mean, 1.0) and np.allclose(n.state_std, 2.0)
    with pytest.raises(DatasetError, match="stats"):
        Normalizer.from_stats({}, np.zeros((3, 20)))


def test_chunk_statistics_are_per_step_and_survive_save_and_load(tmp_path):
    rng = np.random.default_rng(2)
    chunks = rng.normal(0, 1e-3, (500, 3, 20)) * np.array([1.0, 2.0, 3.0])[None, :, None]
    n = Normalizer.from_arrays(rng.normal(size=(500, 20)), chunks[:, 0], chunks=chunks)
    assert n.chunk == 3 and make().chunk == 1
    assert n.chunk_std[2].mean() == pytest.approx(3 * n.chunk_std[0].mean(), rel=0.1)
    z = n.normalize_chunk(chunks[:4])
    assert abs(z).mean() < 2 and np.allclose(n.unnormalize_chunk(z), chunks[:4], atol=1e-7)
    n.save(tmp_path)
    back = Normalizer.load(tmp_path)
    assert back.equals(n) and not back.equals(make())
