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
def recorded(tmp_path_factory) -> dict:
    """Two expert demonstrations of every task, at a small size, with depth: a dataset per
    robot (the robosuite tabletop's, gym-aloha's), as a dataset holds one."""
    from daa.sim import TASKS
    from daa.sim.generate import generate
    from daa.sim.tasks import get_task

    by_robot: dict[str, list[str]] = {}
    for task in TASKS:
        by_robot.setdefault(get_task(task).robot_type, []).append(task)
    roots = {}
    for robot, tasks in by_robot.items():
        roots[robot] = tmp_path_factory.mktemp("oracle") / robot
        generate(roots[robot], tasks, 2, workers=2, height=36, width=64, depth=True, progress=False)
    return roots


@pytest.mark.parametrize("chunk, per_task", [(1, 2), (10, 1)])  # 10: through the temporal ensemble
def test_oracle_replay_reproduces_every_recorded_episode_and_its_labels(recorded, tmp_path, chunk, per_task):
    from daa.data.reader import DaaDataset
    from daa.eval.experiments import replay_specs
    from daa.eval.runner import AgentSpec, RunnerConfig, evaluate
    from daa.sim import TASKS

    seen = set()
    for robot, root in recorded.items():
        ds = DaaDataset(root)
        tasks = sorted({ds.episode_meta(e).task_group for e in range(ds.num_episodes)})
        seen |= set(tasks)
        specs = replay_specs(ds, tasks, per_task)
        assert len(specs) == per_task * len(tasks)
        results = evaluate([AgentSpec("oracle", "oracle", data_dir=str(root), local_chunk=chunk)], specs,
                           RunnerConfig(height=36, width=64, videos_per_task=0, workers=2), tmp_path / robot,
                           progress=False)
        by_seed = {s.seed: s for s in specs}
        for r in results:
            recorded_meta = ds.episode_meta(by_seed[r.seed].episode)
            assert r.success == recorded_meta.success, (r.task, r.seed, r.extra)
            assert r.extra["label_mismatches"] == 0, (r.task, r.seed, r.extra["modes"])
            # 1 mm of depth at the fixation moves the right gaze ~0.0025 px at this size, and a
            # cloth's replay can bring a few mm of cloth or table into the depth patch (t-shirt:
            # 0.011 px, ~4.5 mm); the arm-anchor fault this guards against was 90-580 mm (> 0.2 px)
            assert r.extra["gaze_mismatch_px"] < 0.05, (r.task, r.seed, r.extra["gaze_mismatch_px"])
        assert all(r.success for r in results)
    assert seen == set(TASKS)


def test_oracle_needs_a_dataset_and_recorded_episodes(recorded, tmp_path):
    from daa.errors import ConfigError
    from daa.eval.experiments import EpisodeSpec
    from daa.eval.runner import AgentSpec, RunnerConfig, evaluate

    with pytest.raises(ConfigError, match="dataset"):
        AgentSpec("oracle", "oracle")
    r = evaluate([AgentSpec("oracle", "oracle", data_dir=str(recorded["dual_ur5e"]))], [EpisodeSpec("grasp", 1)],
                 RunnerConfig(height=36, width=64, videos_per_task=0), tmp_path, progress=False)
    assert not r[0].success and "replays recorded episodes" in r[0].extra["error"]
