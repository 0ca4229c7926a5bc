"""The zipper group needs both arms: the holder keeps the case still while the slider is pulled."""

import numpy as np

import daa.geometry
import daa.sim
from daa.sim.experts import rollout
from daa.sim.tasks import get_task
from daa.sim.tasks import zipper as zipper_task
from daa.sim.tasks.base import ARM_PHRASES, SIDE
from daa.sim.variations import Variation


def test_holder_and_puller_are_opposite_arms_named_in_the_instruction():
    group = get_task("zipper")
    for seed in range(40):
        spec = group.sample(np.random.default_rng(seed), Variation())
        holder = spec.extra["holder"]
        R = daa.geometry.matrix_from_quat(spec.poses["case"][1])
        assert np.sign(R[1, 1]) == SIDE[holder]  # the case's +y points to the holder
        assert any(p in spec.instruction for p in ARM_PHRASES[holder])


def test_the_pull_drags_an_unheld_case_and_a_held_one_stays(monkeypatch):
    env = daa.sim.make("zipper", height=36, width=64, depth=False)
    try:
        _, held = rollout(env, 1)
        scene = env.unwrapped.scene
        assert held and zipper_task.slider_offset(scene) < zipper_task.DONE_AT
        plan = zipper_task.ZipperExpert.plan
        monkeypatch.setattr(zipper_task.ZipperExpert, "plan",
                            lambda self: [p for p in plan(self) if not p.name.endswith("case")])
        _, unheld = rollout(env, 1)
        scene = env.unwrapped.scene
        moved = np.linalg.norm(scene.body_pose("case")[0][:2] - scene.spec.poses["case"][0][:2])
        assert not unheld and moved > 2 * zipper_task.MAX_CASE_SHIFT
    finally:
        env.close()

