import numpy as np
import pytest

import daa.sim
from daa.data.schema import DEPTH_LEFT, IMAGE_LEFT, IMAGE_RIGHT, STATE, EpisodeMeta
from daa.errors import ConfigError, SimError, UnknownNameError


def test_observation_matches_the_schema(grasp_env):
    obs, info = grasp_env.reset(seed=1)
    assert obs[IMAGE_LEFT].shape == (72, 128, 3) and obs[IMAGE_LEFT].dtype == np.uint8
    assert obs[IMAGE_RIGHT].shape == (72, 128, 3)
    assert obs[DEPTH_LEFT].shape == (72, 128) and obs[DEPTH_LEFT].dtype == np.uint16
    assert obs[STATE].shape == (20,) and obs[STATE].dtype == np.float32
    assert grasp_env.observation_space.contains(obs)
    assert info["instruction"] == grasp_env.unwrapped.instruction != ""
    # rotations are orthonormal 6D, grippers open at the start
    for o in (0, 10):
        r = obs[STATE][o + 3 : o + 9]
        assert abs(np.linalg.norm(r[:3]) - 1) < 1e-4 and abs(np.dot(r[:3], r[3:])) < 1e-4
        assert obs[STATE][o + 9] > 0.9
    assert not np.array_equal(obs[IMAGE_LEFT], obs[IMAGE_RIGHT])  # two viewpoints


def test_same_seed_gives_the_same_episode_images_included(grasp_env):
    def run(seed):
        obs, _ = grasp_env.reset(seed=seed)
        action = obs[STATE].copy()
        action[0] += 0.03
        out = [obs]
        for _ in range(2):
            out.append(grasp_env.step(action)[0])
        return out, grasp_env.unwrapped.instruction

    a, ia = run(5)
    run(6)  # another episode in between must not leak into the next
    b, ib = run(5)
    assert ia == ib
    for oa, ob in zip(a, b, strict=True):
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key], err_msg=key)


def test_holding_the_state_keeps_the_arms_still_and_moving_follows_the_target(grasp_env):
    obs, _ = grasp_env.reset(seed=2)
    target = obs[STATE].copy()
    target[0:3] += np.array([0.05, 0.0, -0.03])  # left arm
    for _ in range(6):
        obs, *_ = grasp_env.step(target)
    assert np.linalg.norm(obs[STATE][0:3] - target[0:3]) < 0.01
    assert np.linalg.norm(obs[STATE][10:13] - target[10:13]) < 0.01


def test_episode_meta_records_task_variation_and_seed(grasp_env):
    grasp_env.reset(seed=4, options={"lighting": "difficult", "background": "gray", "object_set": "novel"})
    meta = grasp_env.unwrapped.episode_meta()
    assert isinstance(meta, EpisodeMeta)
    assert (meta.task_group, meta.lighting, meta.background, meta.object_set, meta.seed) == (
        "grasp", "difficult", "gray", "novel", 4)
    assert meta.extra["arm"] in ("left", "right")
    assert meta.extra["details"] == grasp_env.unwrapped.episode_spec.extra  # e.g. the object's yaw


def test_bad_action_is_one_sim_error(grasp_env):
    grasp_env.reset(seed=1)
    with pytest.raises(SimError, match="20 finite"):
        grasp_env.step(np.full(20, np.nan))


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(UnknownNameError, match="unknown task 'fly'.*grasp"):
        daa.sim.make("fly")
    with pytest.raises(UnknownNameError, match="lighting 'dark'.*difficult"):
        daa.sim.make("grasp", lighting="dark")
    with pytest.raises(UnknownNameError, match="background 'blue'.*gray"):
        daa.sim.make("grasp", background="blue")
    with pytest.raises(UnknownNameError, match="object set 'old'.*novel"):
        daa.sim.make("grasp", object_set="old")
    with pytest.raises(ConfigError, match="unknown simulator option"):
        daa.sim.make("grasp", colour="red")


def test_tasks_and_groups_are_listed():
    assert "grasp" in daa.sim.TASKS
    assert all(t in daa.sim.TASKS for tasks in daa.sim.task_groups.values() for t in tasks)


def test_every_task_group_is_a_gymnasium_id():
    import gymnasium as gym

    for task in daa.sim.TASKS:
        env = gym.make(daa.sim.gym_id(task), height=36, width=64)  # builds nothing until reset
        assert env.spec.id == daa.sim.gym_id(task) and env.unwrapped.task_group.name == task
        env.close()
    assert daa.sim.gym_id("move-bowl") == "daa/MoveBowl-v0"


def test_gymnasiums_own_env_checker_passes():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make("daa/Grasp-v0", height=36, width=64, depth=False)
    check_env(env.unwrapped, skip_render_check=False)
    obs, _ = env.reset(seed=3)
    *_, info = env.step(obs[STATE])
    assert info["is_success"] is False
    env.close()
