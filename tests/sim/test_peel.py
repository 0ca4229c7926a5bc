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
