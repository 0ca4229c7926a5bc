import numpy as np
import pytest

import daa.sim
from daa.data.schema import ACTION, ARM_OFFSET, ARMS, DUAL_ACTION, GAZE, GRIPPER, IMAGE_LEFT, STATE
from daa.fovea import SIDE_FRAC, end_effector_xy, inside_fovea
from daa.sim.camera import calibration
from daa.sim.config import SimConfig
from daa.sim.experts import min_jerk, run_expert_episode, slerp_matrix
from daa.sim.tasks import get_task
from daa.sim.tasks.common import rot_z
from daa.sim.variations import Variation


def test_min_jerk_starts_and_ends_at_rest():
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and abs(min_jerk(0.5) - 0.5) < 1e-12
    eps = 1e-4
    assert min_jerk(eps) / eps < 1e-6  # zero velocity at the start


def test_slerp_goes_half_way_around_z():
    np.testing.assert_allclose(slerp_matrix(np.eye(3), rot_z(1.0), 0.5), rot_z(0.5), atol=1e-9)


def first_seed_with_goal(goal: str) -> int:
    """The first seed whose bottle episode has `goal` (sampling only, no simulation)."""
    from daa.sim.tasks import get_task

    group = get_task("bottle")
    return next(s for s in range(100)
                if group.sample(np.random.default_rng(s), Variation()).extra["goal"] == goal)


# seed 1 of every task, and the bottle group once per goal (knock / upright)
EXPERT_CASES = [(t, 1) for t in daa.sim.TASKS if t != "bottle"] + [
    ("bottle", first_seed_with_goal(g)) for g in ("knock", "upright")]


@pytest.mark.parametrize(("task", "seed"), EXPERT_CASES)
def test_expert_succeeds_and_frames_fit_the_schema(task, seed):
    frames, instruction, meta, success = run_expert_episode(task, seed, height=36, width=64, depth=False)
    assert success and meta.success and meta.seed == seed and meta.task_group == task
    if task == "bottle":  # the episode's goal is in its metadata
        assert meta.extra["details"]["goal"] == ("knock" if seed == first_seed_with_goal("knock") else "upright")
    assert isinstance(instruction, str) and instruction
    n = len(frames[ACTION])
    assert 10 < n < SimConfig().max_steps  # the expert finished, the cap did not end it
    assert frames[IMAGE_LEFT].shape == (n, 36, 64, 3)
    assert frames[STATE].dtype == np.float32 and frames[DUAL_ACTION].dtype == np.int64
    assert frames[GAZE].shape == (n, 4) and np.isfinite(frames[GAZE]).all()
    assert set(np.unique(frames[DUAL_ACTION])) <= {0, 1}
    assert frames[DUAL_ACTION][0, 0] == 0  # far from the object at the start
    assert frames[DUAL_ACTION].sum() > 0  # precise interaction happens in the fovea
    # the action is the next target: the state follows it
    err = np.linalg.norm(frames[STATE][1:, 0:3] - frames[ACTION][:-1, 0:3], axis=-1)
    assert np.median(err) < 0.02
    if task != "bottle":  # (a bottle is knocked over with a closed hand, looked at or not)
        # every grasp is looked at: the policy sees only the fovea, so a hand that closes
        # outside it closes on something no policy could have seen
        cal = calibration(get_task(task).rig, 64, 36)
        for arm in ARMS:
            shut = frames[ACTION][:, ARM_OFFSET[arm] + GRIPPER] < 0.5  # gym-aloha's start shut
            closing = np.flatnonzero(shut[1:] & ~shut[:-1]) + 1
            if len(closing):
                t = closing[0]
                xy, _ = end_effector_xy(frames[STATE][t], cal, arms=(arm,))
                assert inside_fovea(xy, frames[GAZE][t, :2].reshape(1, 2), SIDE_FRAC, 64 / 36)[0], arm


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


def test_upright_success_needs_the_bottle_standing_on_the_table():
    """The lying bottle an upright episode starts with is no success; the same bottle
    stood on either end is (a cylinder has no top), but not held up in the air."""
    import mujoco

    from daa.sim.scene import TABLE_TOP_Z

    env = daa.sim.make("bottle", height=36, width=64, depth=False)
    try:
        env.reset(seed=first_seed_with_goal("upright"))
        u = env.unwrapped
        scene, half = u.scene, u.episode_spec.objects["bottle"]["half_height"]
        assert not u.success()
        joint = scene.objects["bottle"].joints[0]
        xy = u.episode_spec.poses["bottle"][0][:2]
        for quat in ([1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]):  # standing, and upside down
            scene.sim.data.set_joint_qpos(joint, np.concatenate([xy, [TABLE_TOP_Z + half], quat]))
            mujoco.mj_forward(scene.mj_model, scene.mj_data)
            assert u.success()
        scene.sim.data.set_joint_qpos(joint, np.concatenate([xy, [TABLE_TOP_Z + half + 0.05], [1.0, 0, 0, 0]]))
        mujoco.mj_forward(scene.mj_model, scene.mj_data)
        assert not u.success()  # upright but in the air: not standing on the table
    finally:
        env.close()


def test_command_noise_perturbs_the_arm_but_records_the_clean_command(grasp_env):
    from daa.sim.experts import CommandNoise, rollout

    clean, _ = rollout(grasp_env, 1)
    noisy, _ = rollout(grasp_env, 1, noise=CommandNoise(0.01))  # may fail: generate keeps successes
    # the first phase's commands come from the plan alone: the same with and without noise
    np.testing.assert_array_equal(noisy[ACTION][:5], clean[ACTION][:5])
    drift = np.abs(noisy[STATE][1:10, :3] - clean[STATE][1:10, :3]).max()
    assert drift > 1e-3  # while the arms were sent somewhere else


def test_command_noise_has_its_own_std_in_local_frames():
    from daa.sim.experts import CommandNoise

    def stationary_std(noise, local):
        rng, offset, seen = np.random.default_rng(0), np.zeros((2, 3)), []
        for _ in range(5000):
            offset = noise.offsets(rng, offset, local)
            seen.append(offset)
        return float(np.std(seen))

    noise = CommandNoise(0.01, local_sigma=0.004)
    assert abs(stationary_std(noise, local=False) - 0.01) < 0.001
    assert abs(stationary_std(noise, local=True) - 0.004) < 0.0004
    # without local noise an offset only decays in a local frame
    start = np.full((2, 3), 0.01)
    decayed = CommandNoise(0.01).offsets(np.random.default_rng(0), start, local=True)
    np.testing.assert_array_equal(decayed, 0.8 * start)


def test_an_expert_sees_the_scene_through_its_view_not_the_gym_env(grasp_env):
    from daa.sim.experts import make_expert
    from daa.sim.tasks.base import SceneView

    grasp_env.reset(seed=3)
    u = grasp_env.unwrapped
    expert = make_expert(grasp_env, np.random.default_rng(0))
    view = expert.view
    assert isinstance(view, SceneView) and not hasattr(expert, "env")
    assert view.spec is u.episode_spec and view.config is u.config
    np.testing.assert_array_equal(view.state(), u.state())
    pos, _ = view.scene.body_pose("object")
    np.testing.assert_array_equal(view.project(pos)[0], u.project(pos)[0])
    before = view.scene.eef_pose(u.episode_spec.arm)[0]
    for _ in range(3):  # the view reads the running simulation
        action, _, _ = expert.act()
        grasp_env.step(action)
    assert not np.allclose(view.scene.eef_pose(u.episode_spec.arm)[0], before)
