import numpy as np
import pytest

import daa.sim
from daa.data.schema import ACTION, DUAL_ACTION, GAZE, IMAGE_LEFT, STATE
from daa.sim.experts import min_jerk, run_expert_episode, slerp_matrix
from daa.sim.tasks.common import rot_z


def test_min_jerk_starts_and_ends_at_rest():
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and abs(min_jerk(0.5) - 0.5) < 1e-12
    eps = 1e-4
    assert min_jerk(eps) / eps < 1e-6  # zero velocity at the start


def test_slerp_goes_half_way_around_z():
    np.testing.assert_allclose(slerp_matrix(np.eye(3), rot_z(1.0), 0.5), rot_z(0.5), atol=1e-9)


@pytest.mark.parametrize("task", daa.sim.TASKS)
def test_expert_succeeds_and_frames_fit_the_schema(task):
    frames, instruction, meta, success = run_expert_episode(task, 1, height=36, width=64, depth=False)
    assert success and meta.success and meta.seed == 1 and meta.task_group == task
    assert isinstance(instruction, str) and instruction
    n = len(frames[ACTION])
    assert 10 < n < 80
    assert frames[IMAGE_LEFT].shape == (n, 36, 64, 3)
    assert frames[STATE].dtype == np.float32 and frames[DUAL_ACTION].dtype == np.int64
    assert frames[GAZE].shape == (n, 4) and np.isfinite(frames[GAZE]).all()
    assert set(np.unique(frames[DUAL_ACTION])) <= {0, 1}
    assert frames[DUAL_ACTION][0, 0] == 0  # far from the object at the start
    assert frames[DUAL_ACTION].sum() > 0  # precise interaction happens in the fovea
    # the action is the next target: the state follows it
    err = np.linalg.norm(frames[STATE][1:, 0:3] - frames[ACTION][:-1, 0:3], axis=-1)
    assert np.median(err) < 0.02


def test_gaze_leads_the_hand_to_the_next_target():
    """In grasp, the gaze rises to the lift point before the hand starts lifting."""
    env = daa.sim.make("grasp", height=36, width=64, depth=False)
    try:
        from daa.sim.experts import make_expert

        env.reset(seed=1)
        expert = make_expert(env, np.random.default_rng(0))
        names = [p.name for p in expert.phases]
        lift_start = int(expert._starts[names.index("lift")])
        fixations = []
        while not expert.done:
            expert.act()  # the arm need not move for the gaze schedule
            fixations.append(expert.gaze._fixation)
        assert fixations.index("lift") == lift_start - expert.gaze.config.lead_steps
    finally:
        env.close()
