"""grasp: one arm (either) grasps a small object (1-4 cm) and lifts it off the table."""

from __future__ import annotations

import numpy as np

from daa.sim.experts import Expert, Phase
from daa.sim.objects import build_small_object, sample_small_object, small_object_phrases
from daa.sim.scene import table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, arm_phrase, every_instruction
from daa.sim.tasks.common import (
    grasp_height,
    grasp_rotation,
    object_quat,
    place_on_side,
    sample_arm,
)

LIFT_HEIGHT = 0.05
"""How far (m) above its resting height the object must be for success."""

TEMPLATES = (
    "grasp the {obj} with the {arm}",
    "pick up the {obj} using the {arm}",
    "use the {arm} to lift the {obj}",
    "lift the {obj} off the table with the {arm}",
    "with the {arm}, grab the {obj}",
)


class Grasp(TaskGroup):
    name = "grasp"
    description = "one arm grasps and lifts a small object (cube, nut, candy, peg, ...)"

    def sample(self, rng, variation) -> EpisodeSpec:
        arm = sample_arm(rng)
        obj = sample_small_object(rng, variation.object_set)
        yaw = float(rng.uniform(-np.pi / 4, np.pi / 4))
        pos = place_on_side(rng, arm, obj.half_height, table_top(variation))
        instruction = str(rng.choice(TEMPLATES)).format(
            obj=obj.describe(with_size=bool(rng.random() < 0.4)), arm=arm_phrase(rng, arm)
        )
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=arm, objects={"object": obj},
            poses={"object": (pos, object_quat(obj, yaw))}, extra={"yaw": yaw},
        )

    def build_objects(self, spec):
        return {"object": build_small_object(spec.objects["object"], "object")}

    def success(self, scene) -> bool:
        obj = scene.spec.objects["object"]
        z = scene.body_pose("object")[0][2]
        return bool(z > scene.table_top + obj.half_height + LIFT_HEIGHT and scene.is_grasping(scene.spec.arm, "object"))

    def make_expert(self, view, rng):
        return GraspExpert(view, rng)

    def instructions(self) -> set[str]:
        return every_instruction(TEMPLATES, "arm", obj=small_object_phrases())


class GraspExpert(Expert):
    """Approach above the object, descend, close, lift."""

    def attention_points(self):
        pos = self.view.scene.body_pose("object")[0]
        return {"object": pos, "lift": pos + np.array([0.0, 0.0, 0.04])}

    def grasp_phases(self) -> list[Phase]:
        """approach, pre-grasp, settle, grasp, lift: the opening of every pick-up."""
        arm = self.view.spec.arm
        obj = self.view.spec.objects["object"]

        def grasp_pose(height: float, opening: float):
            def targets():
                pos, R = self.view.scene.body_pose("object")
                goal = pos + self.jitter(0.0015)
                goal[2] = grasp_height(pos[2], self.table_top) + height
                return {arm: (goal, grasp_rotation(R, obj), opening)}
            return targets

        return self.pick_up(arm, grasp_pose, "object", lift=0.10, lift_attend="lift")

    def plan(self):
        return self.grasp_phases() + [Phase("hold", 2, "lift", self.shift(self.view.spec.arm))]
