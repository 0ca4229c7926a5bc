import numpy as np
import pytest

import daa.sim
from daa.data.schema import ACTION, DUAL_ACTION, GAZE, IMAGE_LEFT, STATE, Schema
from daa.sim.experts import min_jerk, rollout, run_expert_episode, slerp_matrix
from daa.sim.tasks.common import rot_z


def test_min_jerk_starts_and_ends_at_rest():
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and abs(min_jerk(0.5) - 0.5) < 1e-12
    eps = 1e-4
    assert min_jerk(eps) / eps < 1e-6  # zero velocity at the start


def test_slerp_goes_half_way_around_z():
    np.testing.assert_allclose(slerp_matrix(np.eye(3), rot_z(1.0), 0.5), rot_z(0.5), atol=1e-9)


@pytest.mark.parametrize("task", daa.sim.TASKS)
def test_expert_succeeds_and_frames_fit_the_schema(task):
    env = daa.sim.make(task, height=36, width=64, depth=False)
    try:
        wins = 0
        for seed in (1, 3):
            frames, success = rollout(env, seed)
            wins += success
            n = len(frames[ACTION])
            assert 10 < n < env.unwrapped.config.max_steps
            assert frames[IMAGE_LEFT].shape == (n, 36, 64, 3)
            assert frames[GAZE].shape == (n, 4) and np.isfinite(frames[GAZE]).all()
            assert set(np.unique(frames[DUAL_ACTION])) <= {0, 1}
            assert frames[DUAL_ACTION][0, 0] == 0  # far from the object at the start
            assert frames[DUAL_ACTION].sum() > 0  # precise interaction happens in the fovea
            Schema(image_height=36, image_width=64, depth=False)  # the size is a valid schema
        assert wins == 2
    finally:
        env.close()


def test_run_expert_episode_returns_writer_inputs():
    frames, instruction, meta, success = run_expert_episode("grasp", 1, height=36, width=64, depth=False)
    assert success and meta.success and meta.seed == 1 and meta.task_group == "grasp"
    assert isinstance(instruction, str) and instruction
    assert frames[STATE].dtype == np.float32 and frames[DUAL_ACTION].dtype == np.int64
