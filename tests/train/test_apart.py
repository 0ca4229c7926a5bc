import json

import pytest

from daa.errors import ConfigError
from daa.train.apart import Training, train_parallel


def test_trainings_run_two_at_once_each_to_its_own_run_and_resume_as_finished(make_config, dataset, tmp_path):
    """An ensemble's members train in parallel processes: each run gets its own seed's
    config and weights, and a call that finds them finished reports them as found."""
    cfg = make_config()
    trainings = {"policy": Training(cfg, tmp_path / "run", "policy"),
                 "gaze": Training(cfg, tmp_path / "run-gaze", "gaze"),
                 "seed1": Training(cfg.override(["train.seed=1"]), tmp_path / "run-seed1", "policy")}
    trained = train_parallel(trainings, dataset, processes=2, max_steps=2, progress=False)
    assert set(trained) == set(trainings)
    assert all(r["steps"] == 2 and r["wall_time_s"] > 0 for r in trained.values())
    assert json.loads((tmp_path / "run-seed1/config.json").read_text())["train"]["seed"] == 1
    assert (tmp_path / "run-gaze/checkpoint/gaze.safetensors").is_file()
    a, b = ((tmp_path / r / "checkpoint/policy.safetensors").read_bytes() for r in ("run", "run-seed1"))
    assert a != b  # another seed, another policy
    again = train_parallel(trainings, dataset, processes=2, max_steps=2, progress=False)
    assert all(r["wall_time_s"] is None and r["steps"] == 2 for r in again.values())


def test_trainings_that_cut_other_views_are_refused_before_any_starts(make_config, dataset, tmp_path):
    cfg = make_config()
    trainings = {"a": Training(cfg, tmp_path / "a", "policy"),
                 "b": Training(cfg.override(["fovea.size=48"]), tmp_path / "b", "policy")}
    with pytest.raises(ConfigError, match="'b' cuts other training views"):
        train_parallel(trainings, dataset, progress=False)
    assert not (tmp_path / "a").exists()
    with pytest.raises(ConfigError, match="at once must be >= 1"):
        train_parallel(trainings, dataset, processes=0, progress=False)
