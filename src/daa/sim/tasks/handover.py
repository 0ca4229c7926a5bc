"""handover: one arm picks up a stick and hands it to the other arm, which puts it on a plate."""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import BoxObject, CylinderObject

from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, rgba
from daa.sim.scene import table_top
from daa.sim.tasks.base import (
    OTHER_ARM,
    SIDE,
    EpisodeSpec,
    TaskGroup,
    arm_phrase,
    every_instruction,
    yaw_quat,
)
from daa.sim.tasks.common import close_across_x, grasp_height, other_colour, palette, sample_arm

STICK_HALF = (0.011, 0.10, 0.011)
"""A stick lying along its local y: long enough for two grippers side by side."""
GRIP_OFFSET = 0.075
"""Each hand holds the stick this far (m) from its centre, at opposite ends."""
STICK_X, STICK_SIDE = (-0.12, 0.0), (0.13, 0.21)
"""The stick starts in front of the giver: x range and |y| range on its side (m)."""
PLATE_RADIUS, PLATE_HALF_THICKNESS = 0.07, 0.005
PLATE_X, PLATE_SIDE = (-0.12, 0.04), (0.14, 0.24)
"""The plate lies in front of the taker: x range and |y| range on its side (m)."""
PLATE_COLOURS = ("white", "blue", "black", "orange", "pink")
MEET = np.array([-0.04, 0.0, 0.14])
"""Where the giver presents the stick's centre, between the arms (z above the table top)."""
NOUNS = ("stick", "bar", "baton")

TEMPLATES = (
    "hand the {obj} from the {giver} to the {taker} and put it on the {plate}",
    "pick up the {obj} with the {giver}, pass it to the other gripper and place it on the {plate}",
    "pass the {obj} to the {taker} and set it on the {plate}",
    "with the {giver}, hand over the {obj}; then put it on the {plate}",
    "give the {obj} to the {taker}, which puts it onto the {plate}",
)


class Handover(TaskGroup):
    name = "handover"
    description = "one arm picks up a stick and hands it to the other, which puts it on a plate"

    def sample(self, rng, variation) -> EpisodeSpec:
        table_z = table_top(variation)
        giver = sample_arm(rng)
        taker = OTHER_ARM[giver]
        colour = str(rng.choice(palette(variation)))
        plate_colour = other_colour(rng, PLATE_COLOURS, colour)
        stick = np.array([rng.uniform(*STICK_X), SIDE[giver] * rng.uniform(*STICK_SIDE),
                          table_z + STICK_HALF[2] + 0.001])
        plate = np.array([rng.uniform(*PLATE_X), SIDE[taker] * rng.uniform(*PLATE_SIDE),
                          table_z + PLATE_HALF_THICKNESS])
        yaw = float(rng.uniform(-0.3, 0.3))
        noun = str(rng.choice(NOUNS))
        instruction = str(rng.choice(TEMPLATES)).format(
            obj=f"{colour} {noun}", plate=f"{plate_colour} plate",
            giver=arm_phrase(rng, giver), taker=arm_phrase(rng, taker))
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=None,
            objects={"stick": {"colour": colour, "noun": noun}, "plate": {"colour": plate_colour}},
            poses={"stick": (stick, yaw_quat(yaw)),
                   "plate": (plate, np.array([1.0, 0.0, 0.0, 0.0]))},
            extra={"giver": giver},
        )

    def build_objects(self, spec):
        return {
            "stick": BoxObject(name="stick", size=STICK_HALF, rgba=rgba(spec.objects["stick"]["colour"]),
                               friction=(1.5, 0.01, 0.001), density=300.0, solref=(0.01, 1.0),
                               solimp=(0.95, 0.99, 0.001)),
            "plate": CylinderObject(name="plate", size=(PLATE_RADIUS, PLATE_HALF_THICKNESS), joints=None,
                                    rgba=rgba(spec.objects["plate"]["colour"]),
                                    friction=(1.0, 0.01, 0.001)),
        }

    def success(self, scene) -> bool:
        pos, R = scene.body_pose("stick")
        centre = scene.spec.poses["plate"][0]
        top = scene.table_top + 2 * PLATE_HALF_THICKNESS
        on_plate = np.linalg.norm(pos[:2] - centre[:2]) < PLATE_RADIUS - 0.02
        resting = top < pos[2] < top + 2 * STICK_HALF[2] + 0.01 and abs(R[2, 1]) < 0.2
        released = not (scene.is_grasping("left", "stick") or scene.is_grasping("right", "stick"))
        return bool(on_plate and resting and released)

    def make_expert(self, view, rng):
        return HandoverExpert(view, rng)

    def instructions(self) -> set[str]:
        return every_instruction(TEMPLATES, ("giver", "taker"), obj=[f"{c} {n}" for c in COLOURS for n in NOUNS],
                                 plate=[f"{c} plate" for c in PLATE_COLOURS])


class HandoverExpert(Expert):
    """Giver: grasp the stick's outer end, present the stick between the arms. Taker: grasp
    its other end, the giver lets go and withdraws, the taker carries it onto the plate.

    Each grasp is looked at until its fingers have closed (the gaze leads the hand by 3
    steps), as thread's are: the policy sees only the fovea."""

    def attention_points(self):
        scene = self.view.scene
        pos, R = scene.body_pose("stick")
        s = SIDE[self.view.spec.extra["giver"]]
        along = R[:, 1]
        return {"give": pos + s * GRIP_OFFSET * along, "take": pos - s * GRIP_OFFSET * along,
                "meet": self.above_table(MEET), "plate": self.view.spec.poses["plate"][0]}

    def plan(self):
        scene = self.view.scene
        giver = self.view.spec.extra["giver"]
        taker = OTHER_ARM[giver]
        s = SIDE[giver]

        def end_grasp(arm: str, sign: float):
            """`at(height, opening)`: `arm` above (`height`) one end of the stick, fingers
            across it; `sign` picks the end."""
            def at(height: float, opening: float):
                def targets():
                    pos, R = scene.body_pose("stick")
                    goal = pos + sign * GRIP_OFFSET * R[:, 1] + self.jitter(0.001)
                    lying = pos[2] < self.table_top + 0.05
                    goal[2] = (grasp_height(pos[2], self.table_top) if lying else pos[2] - 0.004) + height
                    return {arm: (goal, close_across_x(R), opening)}
                return targets
            return at

        hold = self.stay
        def present():
            """The stick's centre to MEET (the giver's hand moves by as much); the taker
            hovers above where the stick's other end will be."""
            pos, R = scene.body_pose("stick")
            p_g, R_g, g_g = self.command[giver]
            meet = self.above_table(MEET)
            take = meet - s * GRIP_OFFSET * R[:, 1]
            take[2] = meet[2] - 0.004 + 0.08
            return {giver: (p_g + (meet - pos), R_g, g_g),
                    taker: (take, close_across_x(R), 1.0)}

        def withdraw():
            p, R, g = self.command[giver]
            return {giver: (p + np.array([0.0, s * 0.08, 0.06]), R, g), taker: self.command[taker]}

        def above_plate(clearance: float):
            def targets():
                pos, R = scene.body_pose("stick")
                p, R_t, g = self.command[taker]
                site = scene.eef_pose(taker)[0]
                goal = self.view.spec.poses["plate"][0] + (site - pos) + self.jitter(0.002)
                goal[2] = self.table_top + 2 * PLATE_HALF_THICKNESS + STICK_HALF[2] + (site[2] - pos[2]) + clearance
                return {taker: (goal, R_t, g)}
            return targets

        return [
            *self.take_hold(giver, end_grasp(giver, s), "give"),
            Phase("present", self.duration(12), "take", present),
            Phase("pre-grasp other end", self.duration(7), "take", end_grasp(taker, -s)(0.0, 1.0), local=True),
            Phase("settle other end", 2, "take", hold(), local=True),
            Phase("grasp other end", self.duration(4, 0.1), "take", hold((taker,), 0.0), local=True),
            Phase("secure other end", 3, "take", hold(), local=True),
            Phase("let go", 3, "take", hold((giver,), 1.0), local=True),
            Phase("withdraw", self.duration(5), "plate", withdraw),
            Phase("transport", self.duration(12), "plate", above_plate(0.06)),
            Phase("lower", self.duration(6), "plate", above_plate(0.004), local=True),
            Phase("release", 3, "plate", hold((taker,), 1.0), local=True),
            Phase("retreat", self.duration(4), "plate", self.shift(taker, 0.08)),
        ]

