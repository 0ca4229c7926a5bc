"""The handover group: the stick changes hands between the arms."""

import numpy as np

import daa.sim
from daa.sim.experts import make_expert
from daa.sim.tasks import get_task
from daa.sim.tasks.base import OTHER_ARM, SIDE
from daa.sim.variations import Variation


def test_the_stick_starts_on_the_givers_side_and_the_plate_on_the_takers():
    group = get_task("handover")
    for seed in range(40):
        spec = group.sample(np.random.default_rng(seed), Variation())
        giver = spec.extra["giver"]
        assert np.sign(spec.poses["stick"][0][1]) == SIDE[giver]
        assert np.sign(spec.poses["plate"][0][1]) == SIDE[OTHER_ARM[giver]]


def test_the_taker_holds_the_stick_alone_after_the_giver_lets_go():
    env = daa.sim.make("handover", height=36, width=64, depth=False)
    try:
        obs, _ = env.reset(seed=3)
        expert = make_expert(env, np.random.default_rng([3, 7]))
        scene = env.unwrapped.scene
        giver = scene.spec.extra["giver"]
        held_by = []
        while not expert.done:
            action, _, _ = expert.act(obs)
            phase = expert._phase_at(expert.t - 1).name
            obs, _, _, _, info = env.step(action)
            if phase in ("present", "withdraw"):
                held_by.append((phase, scene.is_grasping(giver, "stick"), scene.is_grasping(OTHER_ARM[giver], "stick")))
        assert ("present", True, False) in held_by  # the giver carries it alone
        assert held_by[-1] == ("withdraw", False, True)  # then the taker does
        assert info["is_success"]
    finally:
        env.close()
