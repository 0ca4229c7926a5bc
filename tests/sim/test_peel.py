"""The peel group needs both arms: peeling an unheld fruit drags it along the table."""

import numpy as np

import daa.sim
from daa.sim.experts import rollout
from daa.sim.tasks import peel as peel_task


def test_a_held_fruit_is_peeled_and_an_unheld_one_is_dragged(monkeypatch):
    env = daa.sim.make("peel", height=36, width=64, depth=False)
    try:
        _, held = rollout(env, 1)
        scene = env.unwrapped.scene
        top = scene.body_pose("fruit")[0][2] + peel_task.FRUIT_HALF[2]
        heights = [scene.geom_position(f"fruit_peel{i}_g")[2] - top for i in range(peel_task.LINKS)]
        assert held and all(np.diff(heights) > 0)  # peeled from the tab back to the root
        plan = peel_task.PeelExpert.plan
        monkeypatch.setattr(peel_task.PeelExpert, "plan",
                            lambda self: [p for p in plan(self) if not p.name.endswith("fruit")])
        _, unheld = rollout(env, 1)
        scene = env.unwrapped.scene
        moved = np.linalg.norm(scene.body_pose("fruit")[0][:2] - scene.spec.poses["fruit"][0][:2])
        assert not unheld and moved > 2 * peel_task.MAX_FRUIT_SHIFT
    finally:
        env.close()


def test_command_noise_spares_the_holder_steadying_the_fruit_and_moves_the_peeler():
    from daa.data.schema import ARM_OFFSET
    from daa.sim.experts import CommandNoise

    env = daa.sim.make("peel", height=36, width=64, depth=False)
    executed = []
    step = env.step
    env.step = lambda action: (executed.append(np.array(action)), step(action))[1]
    try:
        frames, _ = rollout(env, 1, noise=CommandNoise(0.01))
        holder = env.unwrapped.episode_spec.extra["holder"]
        ho, po = ARM_OFFSET[holder], ARM_OFFSET["left" if holder == "right" else "right"]
        off = np.linalg.norm(np.stack(executed)[:, ho : ho + 3] - frames["action"][:, ho : ho + 3], axis=1)
        held = frames["action"][:, ho + 9] < 0.5
        reach = held & (frames["dual_action"][:, 0] == 0)  # the peeler reaches for the tab
        assert reach.sum() >= 5
        steps = np.flatnonzero(held)[1:]
        assert np.all(off[steps] <= off[steps - 1] + 1e-7)  # the holder's offset only decays
        peeler = np.abs(np.stack(executed)[reach, po : po + 3] - frames["action"][reach, po : po + 3])
        assert peeler.max() > 0.003  # the other hand is perturbed
    finally:
        env.close()
