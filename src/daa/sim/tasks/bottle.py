"""bottle: knock a standing bottle over with one arm.

Outline shared by every task group: placement ranges, language templates, sample /
build_objects / success, then the expert. (Setting a lying bottle upright, the paper's
other bottle task, is not built.)
"""

from __future__ import annotations

import itertools

import numpy as np
from robosuite.models.objects import CylinderObject

from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, NOVEL_COLOURS, TRAIN_COLOURS
from daa.sim.scene import R_DOWN, TABLE_TOP_Z
from daa.sim.tasks.base import ARM_PHRASES, EpisodeSpec, TaskGroup, arm_phrase
from daa.sim.tasks.common import place_on_side

RADIUS = (0.022, 0.03)
HALF_HEIGHT = (0.06, 0.085)
TIPPED = np.cos(np.radians(60))
"""Success when the bottle's axis is more than 60 degrees from vertical."""

TEMPLATES = (
    "knock over the {bottle} with the {arm}",
    "push the {bottle} down using the {arm}",
    "tip over the {bottle} with the {arm}",
    "with the {arm}, knock down the {bottle}",
    "use the {arm} to topple the {bottle}",
)


class Bottle(TaskGroup):
    name = "bottle"
    description = "one arm knocks a standing bottle over"

    def sample(self, rng, lighting, background, object_set) -> EpisodeSpec:
        arm = str(rng.choice(("left", "right")))
        colour = str(rng.choice(TRAIN_COLOURS if object_set == "train" else NOVEL_COLOURS))
        u = rng.random()
        radius, half = RADIUS[0] + u * (RADIUS[1] - RADIUS[0]), HALF_HEIGHT[0] + u * (HALF_HEIGHT[1] - HALF_HEIGHT[0])
        size_word = "tall" if u >= 0.5 else "short"
        pos = place_on_side(rng, arm, half, x_range=(-0.1, 0.05))
        bottle = f"{size_word} {colour} bottle" if rng.random() < 0.4 else f"{colour} bottle"
        instruction = str(rng.choice(TEMPLATES)).format(bottle=bottle, arm=arm_phrase(rng, arm))
        return EpisodeSpec(
            task=self.name, instruction=instruction, lighting=lighting, background=background,
            object_set=object_set, arm=arm,
            objects={"bottle": {"colour": colour, "radius": radius, "half_height": half, "size_word": size_word}},
            poses={"bottle": (pos, np.array([1.0, 0.0, 0.0, 0.0]))},
        )

    def build_objects(self, spec):
        b = spec.objects["bottle"]
        return {"bottle": CylinderObject(name="bottle", size=(b["radius"], b["half_height"]),
                                         rgba=(*COLOURS[b["colour"]], 1.0), density=300.0,
                                         friction=(0.8, 0.01, 0.001))}

    def success(self, scene) -> bool:
        R = scene.body_pose("bottle")[1]
        return bool(R[2, 2] < TIPPED)

    def make_expert(self, env, rng):
        return BottleExpert(env, rng)

    def instructions(self) -> set[str]:
        bottles = [f"{w}{c} bottle" for c in COLOURS for w in ("", "tall ", "short ")]
        arms = [p for side in ARM_PHRASES.values() for p in side]
        return {t.format(bottle=b, arm=a) for t, b, a in itertools.product(TEMPLATES, bottles, arms)}


class BottleExpert(Expert):
    """Close the gripper, come down behind the bottle, push through its upper part, retreat."""

    def attention_points(self):
        pos, R = self.env.scene.body_pose("bottle")
        half = self.env.spec.objects["bottle"]["half_height"]
        return {"bottle": pos + R[:, 2] * half * 0.6, "fall": pos + np.array([2 * half, 0.0, 0.0])}

    def plan(self):
        arm = self.env.spec.arm
        b = self.env.spec.objects["bottle"]
        base = self.env.spec.poses["bottle"][0]
        push_z = TABLE_TOP_Z + 2 * b["half_height"] * 0.75
        behind = base - np.array([b["radius"] + 0.045, 0.0, 0.0])

        def at(point, opening=0.0):
            def targets():
                return {arm: (np.asarray(point, float) + self.jitter(0.002), R_DOWN, opening)}
            return targets

        return [
            Phase("approach", self.duration(14), "bottle", at(behind + np.array([0, 0, push_z - base[2] + 0.08]))),
            Phase("descend", self.duration(6), "bottle", at(behind + np.array([0, 0, push_z - base[2]])), local=True),
            Phase("push", self.duration(8), "fall", at(base + np.array([0.12, 0, push_z - base[2]])), local=True),
            Phase("retreat", self.duration(5), "fall", at(base + np.array([0.06, 0, push_z - base[2] + 0.12]))),
        ]
