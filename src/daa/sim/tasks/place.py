"""place: pick up a small object and put it onto a plate."""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import CylinderObject

from daa.sim.experts import Phase
from daa.sim.objects import build_small_object, rgba, sample_small_object, small_object_phrases
from daa.sim.scene import table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, arm_phrase, every_instruction
from daa.sim.tasks.common import object_quat, other_colour, place_apart, place_on_side, sample_arm
from daa.sim.tasks.grasp import GraspExpert

PLATE_RADIUS = (0.055, 0.075)
PLATE_HALF_THICKNESS = 0.005
PLATE_COLOURS = ("white", "blue", "black", "orange", "pink")
PLATE_X, PLATE_Y = (-0.12, 0.06), (-0.16, 0.16)
MIN_DISTANCE = 0.15
"""Closest the plate's centre may be to the object (m), so the hand has to transport it."""

TEMPLATES = (
    "put the {obj} on the {plate} with the {arm}",
    "place the {obj} onto the {plate} using the {arm}",
    "with the {arm}, move the {obj} to the {plate}",
    "pick up the {obj} and set it on the {plate} with the {arm}",
    "use the {arm} to put the {obj} onto the {plate}",
)


class Place(TaskGroup):
    name = "place"
    description = "one arm picks up a small object and puts it onto a plate"

    def sample(self, rng, variation) -> EpisodeSpec:
        table_z = table_top(variation)
        arm = sample_arm(rng)
        obj = sample_small_object(rng, variation.object_set)
        pos = place_on_side(rng, arm, obj.half_height, table_z)
        plate_colour = other_colour(rng, PLATE_COLOURS, obj.colour)
        radius = float(rng.uniform(*PLATE_RADIUS))
        plate = place_apart(rng, PLATE_X, PLATE_Y, table_z + PLATE_HALF_THICKNESS, pos, MIN_DISTANCE)
        yaw = float(rng.uniform(-np.pi / 4, np.pi / 4))
        instruction = str(rng.choice(TEMPLATES)).format(
            obj=obj.describe(with_size=bool(rng.random() < 0.3)), plate=f"{plate_colour} plate",
            arm=arm_phrase(rng, arm))
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=arm,
            objects={"object": obj, "plate": {"colour": plate_colour, "radius": radius}},
            poses={"object": (pos, object_quat(obj, yaw)), "plate": (plate, np.array([1.0, 0, 0, 0]))},
        )

    def build_objects(self, spec):
        plate = spec.objects["plate"]
        return {
            "object": build_small_object(spec.objects["object"], "object"),
            "plate": CylinderObject(name="plate", size=(plate["radius"], PLATE_HALF_THICKNESS),
                                    rgba=rgba(plate["colour"]), joints=None, friction=(1.0, 0.01, 0.001)),
        }

    def success(self, scene) -> bool:
        obj = scene.spec.objects["object"]
        plate = scene.spec.objects["plate"]
        pos = scene.body_pose("object")[0]
        centre = scene.spec.poses["plate"][0]
        top = scene.table_top + 2 * PLATE_HALF_THICKNESS
        on_plate = np.linalg.norm(pos[:2] - centre[:2]) < plate["radius"] - 0.005
        resting = top < pos[2] < top + 2 * obj.half_height + 0.01
        return bool(on_plate and resting and not scene.is_grasping(scene.spec.arm, "object"))

    def make_expert(self, view, rng):
        return PlaceExpert(view, rng)

    def instructions(self) -> set[str]:
        plates = [f"{c} plate" for c in PLATE_COLOURS]
        return every_instruction(TEMPLATES, "arm", obj=small_object_phrases(), plate=plates)


class PlaceExpert(GraspExpert):
    """Pick up (as grasp), carry above the plate, lower, release, retreat."""

    def attention_points(self):
        points = super().attention_points()
        points["plate"] = self.view.spec.poses["plate"][0] + np.array([0.0, 0.0, PLATE_HALF_THICKNESS])
        return points

    def plan(self):
        arm = self.view.spec.arm
        obj = self.view.spec.objects["object"]
        plate = self.view.spec.poses["plate"][0]
        top = self.table_top + 2 * PLATE_HALF_THICKNESS

        def above_plate(clearance: float):
            def targets():
                p, R, g = self.command[arm]
                site_z = self.view.scene.eef_pose(arm)[0][2]
                below = site_z - self.view.scene.body_pose("object")[0][2]  # object centre under the site
                goal = plate + self.jitter(0.003)
                goal[2] = top + obj.half_height + below + clearance
                return {arm: (goal, R, g)}
            return targets

        return self.grasp_phases() + [
            Phase("transport", self.duration(12), "plate", above_plate(0.06)),
            Phase("lower", self.duration(6), "plate", above_plate(0.004), local=True),
            Phase("release", 3, "plate", self.shift(arm, opening=1.0), local=True),
            Phase("retreat", self.duration(5), "plate", self.shift(arm, 0.08)),
        ]
