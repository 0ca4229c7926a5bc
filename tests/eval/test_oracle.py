"""The seam between recording, training targets and execution, end to end.

Replaying each recorded episode's own training targets (the oracle) through the unchanged
controller and runner, on the episode's seed and variation, must reproduce the recording:
the expert's success, and the recorded dual-action label as the controller's mode on every
step. Targets built from measured states failed this (4 of 36 demo episodes). The stereo
gaze the controller hands the policy must be the one the training views hold: a right gaze
measured at the arm passing in front of the object put the policy's gaze anchor on its own
arm (`daa.vergence`).
"""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two expert demonstrations of every task, at a small size, with depth."""
    from daa.sim import TASKS
    from daa.sim.generate import generate

    root = tmp_path_factory.mktemp("oracle") / "data"
    generate(root, list(TASKS), 2, workers=2, height=36, width=64, depth=True, progress=False)
    return root


@pytest.mark.parametrize("chunk, per_task", [(1, 2), (10, 1)])  # 10: through the temporal ensemble
def test_oracle_replay_reproduces_every_recorded_episode_and_its_labels(recorded, tmp_path, chunk, per_task):
    from daa.data.reader import DaaDataset
    from daa.eval.experiments import replay_specs
    from daa.eval.runner import AgentSpec, RunnerConfig, evaluate
    from daa.sim import TASKS

    ds = DaaDataset(recorded)
    specs = replay_specs(ds, TASKS, per_task)
    assert {s.task for s in specs} == set(TASKS) and len(specs) == per_task * len(TASKS)
    results = evaluate([AgentSpec("oracle", "oracle", data_dir=str(recorded), local_chunk=chunk)], specs,
                       RunnerConfig(height=36, width=64, videos_per_task=0, workers=2), tmp_path, progress=False)
    by_seed = {s.seed: s for s in specs}
    for r in results:
        recorded_meta = ds.episode_meta(by_seed[r.seed].episode)
        assert r.success == recorded_meta.success, (r.task, r.seed, r.extra)
        assert r.extra["label_mismatches"] == 0, (r.task, r.seed, r.extra["modes"])
        assert r.extra["gaze_mismatch_px"] < 0.01, (r.task, r.seed, r.extra["gaze_mismatch_px"])
    assert all(r.success for r in results)


def test_oracle_needs_a_dataset_and_recorded_episodes(recorded, tmp_path):
    from daa.errors import ConfigError
    from daa.eval.experiments import EpisodeSpec
    from daa.eval.runner import AgentSpec, RunnerConfig, evaluate

    with pytest.raises(ConfigError, match="dataset"):
        AgentSpec("oracle", "oracle")
    r = evaluate([AgentSpec("oracle", "oracle", data_dir=str(recorded))], [EpisodeSpec("grasp", 1)],
                 RunnerConfig(height=36, width=64, videos_per_task=0), tmp_path, progress=False)
    assert not r[0].success and "replays recorded episodes" in r[0].extra["error"]
