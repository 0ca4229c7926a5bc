"""gym-aloha's tasks in daa's schema: its draws, its success test, its physics, our experts."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import daa.sim
from daa.data.schema import ACTION, DEPTH_LEFT, IMAGE_LEFT, IMAGE_RIGHT, STATE
from daa.errors import ConfigError
from daa.sim.aloha.ik import solve
from daa.sim.experts import rollout
from daa.sim.generate import dataset_robot

TASKS = ("aloha-transfer-cube", "aloha-insertion")


@pytest.fixture(scope="module", params=TASKS)
def env(request):
    e = daa.sim.make(request.param, height=72, width=128)
    yield e
    e.close()


@pytest.fixture(scope="module")
def episodes(env):
    """Seed 3's expert episode of the module's task, with the joint actions it sent."""
    frames, success = rollout(env, 3)
    return frames, success, list(env.unwrapped.scene.sent), env.unwrapped.success()


def test_observations_are_the_schema_and_the_seed_draws_gym_alohas_poses(env):
    from gym_aloha.utils import sample_box_pose, sample_insertion_pose

    obs, info = env.reset(seed=11)
    assert obs[IMAGE_LEFT].shape == obs[IMAGE_RIGHT].shape == (72, 128, 3)
    assert obs[DEPTH_LEFT].shape == (72, 128) and obs[STATE].shape == (20,)
    assert env.observation_space.contains(obs) and info["instruction"]
    assert not np.array_equal(obs[IMAGE_LEFT], obs[IMAGE_RIGHT])
    spec = env.unwrapped.episode_spec
    drawn = env.unwrapped.task_group.box_pose(spec)
    expected = sample_box_pose(11) if spec.task == "aloha-transfer-cube" else np.concatenate(sample_insertion_pose(11))
    np.testing.assert_array_equal(drawn, expected)
    assert env.unwrapped.episode_meta().extra["simulator"].startswith("gym-aloha-")


def test_the_expert_succeeds_and_its_targets_replayed_do_again(env, episodes):
    frames, success, _, _ = episodes
    assert success
    labels = frames["dual_action"].ravel()
    assert 0 < labels.sum() < len(labels)  # both reaching and precise frames
    assert np.all(np.isfinite(frames["gaze"]))
    env.reset(seed=3)
    for action in frames[ACTION]:  # the recorded commands alone, no expert
        env.step(action)
    assert env.unwrapped.success()


def test_gym_alohas_own_env_replaying_the_joint_actions_succeeds_too(env, episodes, monkeypatch):
    """The seam to the benchmark: our episode's 50 Hz joint actions, sent to gym-aloha's
    `AlohaEnv` from the same seed, succeed there (its cameras are not rendered here)."""
    from dm_control.mujoco import Physics

    monkeypatch.setattr(Physics, "render", lambda self, height=240, width=320, **_: np.zeros((height, width, 3), np.uint8))
    _, _, sent, ours = episodes
    theirs = gym.make(env.unwrapped.task_group.gym_id, max_episode_steps=len(sent)).unwrapped
    theirs.reset(seed=3)
    success = False
    for action in sent:
        _, _, terminated, _, info = theirs.step(np.asarray(action))
        success = success or info["is_success"]
        if terminated:
            break
    assert ours and success


def test_the_same_seed_gives_the_same_episode_after_another(env):
    def run(seed):
        obs, _ = env.reset(seed=seed)
        action = obs[STATE].copy()
        action[12] += 0.03
        return [obs] + [env.step(action)[0] for _ in range(2)]

    a = run(5)
    run(6)
    b = run(5)
    for oa, ob in zip(a, b, strict=True):
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key], err_msg=key)


def test_the_arms_follow_a_grip_target(env):
    obs, _ = env.reset(seed=2)
    target = obs[STATE].copy()
    target[0:3] += (0.05, 0.02, -0.08)
    for _ in range(8):
        obs, *_ = env.step(target)
    assert np.linalg.norm(obs[STATE][0:3] - target[0:3]) < 0.01
    assert np.linalg.norm(obs[STATE][10:13] - target[10:13]) < 0.01


def test_only_gym_alohas_scene_is_available():
    with pytest.raises(ConfigError, match="one lighting"):
        daa.sim.make("aloha-insertion", lighting="medium")
    with pytest.raises(ConfigError, match="own dataset"):
        dataset_robot(["grasp", "aloha-insertion"])
    rig, robot = dataset_robot(list(TASKS))
    assert robot == "aloha" and rig == daa.sim.aloha.tasks.ALOHA_RIG


def test_inverse_kinematics_reaches_a_reachable_pose():
    model = mujoco.MjModel.from_xml_string("""
    <mujoco><compiler angle="radian"/><worldbody><body><joint name="a" type="hinge" axis="0 0 1" range="-3 3"/>
      <geom type="capsule" size="0.02" fromto="0 0 0 0.3 0 0"/>
      <body pos="0.3 0 0"><joint name="b" type="hinge" axis="0 1 0" range="-3 3"/>
        <geom type="capsule" size="0.02" fromto="0 0 0 0.3 0 0"/>
        <body pos="0.3 0 0"><joint name="c" type="hinge" axis="0 1 0" range="-3 3"/>
          <joint name="d" type="hinge" axis="1 0 0" range="-3 3"/>
          <joint name="e" type="hinge" axis="0 0 1" range="-3 3"/>
          <joint name="f" type="hinge" axis="0 1 0" range="-3 3"/>
          <geom type="sphere" size="0.01"/><site name="tip" pos="0.1 0 0"/></body></body></body></worldbody></mujoco>""")
    data = mujoco.MjData(model)
    q_goal = np.array([0.3, -0.4, 0.5, 0.2, -0.1, 0.3])
    data.qpos[:] = q_goal
    mujoco.mj_kinematics(model, data)
    pos, R = data.site_xpos[0].copy(), data.site_xmat[0].reshape(3, 3).copy()
    ids = np.arange(6)
    q, err = solve(model, mujoco.MjData(model), 0, ids, ids, pos, R, np.zeros(6))
    assert err < 1e-3
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    assert np.allclose(data.site_xmat[0].reshape(3, 3), R, atol=1e-2)
