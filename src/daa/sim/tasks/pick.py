"""pick: one arm lifts a thin object (a coin <= 3 mm, a card <= 2 mm) off the table."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.objects import BoxObject

from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, NOVEL_COLOURS, TRAIN_COLOURS
from daa.sim.scene import R_DOWN, table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, arm_phrase, every_instruction, yaw_quat
from daa.sim.tasks.common import close_across_x, place_on_side, sample_arm

METALS = {"gold": (0.85, 0.68, 0.2), "silver": (0.75, 0.75, 0.78), "copper": (0.72, 0.4, 0.22)}
NOVEL_METALS = ("purple", "pink")
# Thin objects: half extents (min, max) in metres. A coin: (radius, half thickness); a card
# and a token: box half extents (across, along, half thickness). Fingers close across x.
THIN_SHAPES = {
    "coin": ((0.0115, 0.014), (0.001, 0.0015)),
    "card": ((0.015, 0.024), (0.027, 0.04), (0.0006, 0.001)),
    "token": ((0.0115, 0.014), (0.0115, 0.014), (0.001, 0.0015)),  # novel: a square chip
}
TRAIN_THIN, NOVEL_THIN = ("coin", "card"), ("token",)
COIN_DENSITY, CARD_DENSITY = 8000.0, 1400.0
"""kg/m^3: a metal coin, a plastic card."""
PICK_X = (-0.14, 0.04)
"""Range of x (m) the object lies in: nearer than grasp's, as the pinch takes the grip site
about 1.5 cm lower, beyond the arms' reach at the table's far side."""
LIFT_HEIGHT = 0.03
"""How far (m) above the table the object's centre must be for success."""

TEMPLATES = (
    "pick up the {obj} with the {arm}",
    "lift the {obj} off the table using the {arm}",
    "use the {arm} to pick up the {obj}",
    "with the {arm}, pick the {obj} up from the table",
    "take the {obj} off the table with the {arm}",
)


def colours_for(shape: str, object_set: str) -> tuple[str, ...]:
    if shape == "coin":
        return tuple(METALS) if object_set == "train" else NOVEL_METALS
    return TRAIN_COLOURS if object_set == "train" else NOVEL_COLOURS


def rgb(colour: str) -> tuple[float, float, float]:
    return METALS.get(colour) or COLOURS[colour]


class Pick(TaskGroup):
    name = "pick"
    description = "one arm lifts a thin object (coin, card) off the table"

    def sample(self, rng, variation) -> EpisodeSpec:
        table_z = table_top(variation)
        object_set = variation.object_set
        arm = sample_arm(rng)
        if object_set == "train":
            shape = str(rng.choice(TRAIN_THIN))
        else:
            shape = str(rng.choice(TRAIN_THIN + NOVEL_THIN))
        colour = str(rng.choice(colours_for(shape, object_set)))
        u = rng.random()
        size = [float(lo + u * (hi - lo)) for lo, hi in THIN_SHAPES[shape]]
        yaw = float(rng.uniform(-np.pi / 4, np.pi / 4))
        pos = place_on_side(rng, arm, size[-1], table_z, x_range=PICK_X)
        size_word = "large" if u >= 0.5 else "small"
        noun = f"{size_word} {colour} {shape}" if rng.random() < 0.3 else f"{colour} {shape}"
        instruction = str(rng.choice(TEMPLATES)).format(obj=noun, arm=arm_phrase(rng, arm))
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=arm,
            objects={"object": {"shape": shape, "colour": colour, "size": size, "size_word": size_word}},
            poses={"object": (pos, yaw_quat(yaw))}, extra={"yaw": yaw},
        )

    def build_objects(self, spec):
        return {"object": build_thin_object(spec.objects["object"], "object")}

    def success(self, scene) -> bool:
        z = scene.body_pose("object")[0][2]
        return bool(z > scene.table_top + LIFT_HEIGHT and scene.is_grasping(scene.spec.arm, "object", pads_only=False))

    def make_expert(self, view, rng):
        return PickExpert(view, rng)

    def instructions(self) -> set[str]:
        nouns = [f"{c} {s}" for s in THIN_SHAPES for c in set(colours_for(s, "train") + colours_for(s, "novel"))]
        nouns += [f"{w} {n}" for w in ("small", "large") for n in nouns]
        return every_instruction(TEMPLATES, "arm", obj=nouns)


def build_thin_object(obj: dict, name: str):
    """A thin free body built from boxes, with stiff contacts (see `stiff`).

    A MuJoCo cylinder gets a single contact point against the table box and a 2 mm disc
    sinks 9 mm into it; box-box contacts are exact with several points. So the coin's
    collision is a 16-sided prism: 8 strips turned by 22.5 degrees whose ends are its flats.
    It is drawn as a true cylinder.
    """
    rgba = (*rgb(obj["colour"]), 1.0)
    density = COIN_DENSITY if obj["shape"] == "coin" else CARD_DENSITY
    common = dict(rgba=rgba, friction=(1.5, 0.01, 0.001), solref=(0.005, 1.0), solimp=(0.95, 0.99, 0.0005))
    if obj["shape"] != "coin":
        return stiff(BoxObject(name=name, size=obj["size"], density=density, **common))
    radius, half = obj["size"]
    apothem = radius * np.cos(np.pi / 16)
    strip = (apothem, apothem * np.tan(np.pi / 16), half)
    overlap = 8 * 4 * strip[0] * strip[1] / (16 * apothem * strip[1])  # strips cover the centre 8 times
    body = BoxObject(name=name, size=strip, density=density / overlap, **common)
    root = body.get_obj()
    collision = next(g for g in root.iter("geom") if g.get("group") == "0")
    for k in range(1, 8):
        geom = ET.SubElement(root, "geom", dict(collision.attrib))
        geom.set("name", f"{name}_strip{k}")
        geom.set("euler", f"0 0 {k * np.pi / 8:.6f}")
    visual = next(g for g in root.iter("geom") if g.get("group") == "1")
    visual.set("type", "cylinder")
    visual.set("size", f"{radius:.6f} {half:.6f}")
    return stiff(body)


def stiff(body):
    """Give the object's contacts its own stiff solver parameters (geom priority): MuJoCo
    scales contact stiffness by mass, so a few-gram object would otherwise sink a
    millimetre into the table under a fingertip's push and slip out of the pinch."""
    for g in body.get_obj().iter("geom"):
        if g.get("group") == "0":
            g.set("priority", "1")
    return body


class PickExpert(Expert):
    """Approach above the object with the fingers pre-shaped, lower the fingertips onto the
    table beside it, close while keeping them on the table (the fingertips sweep up as the
    Robotiq fingers close, so the arm follows them down), lift."""

    PRESS = 0.0025
    """How far (m) the commanded fingertips go below the table top: a light press."""
    SQUEEZE = 0.15
    """How far the opening command goes past the one at which both fingers touched."""

    def __init__(self, env, rng, gaze=None):
        self._touched_at: float | None = None  # opening command when both fingers first touched
        super().__init__(env, rng, gaze)

    def attention_points(self):
        pos = self.view.scene.body_pose("object")[0]
        return {"object": pos, "lift": pos + np.array([0.0, 0.0, 0.04])}

    def plan(self):
        arm = self.view.spec.arm
        obj = self.view.spec.objects["object"]
        scene = self.view.scene
        across = 2 * obj["size"][0]
        preshape = float(np.clip(opening_for(across + 0.024), 0.0, 1.0))

        def above(height: float):
            def targets():
                pos, R = scene.body_pose("object")
                goal = pos + self.jitter(0.001)
                goal[2] = self.table_top + height
                R_grip = R_DOWN if obj["shape"] == "coin" else close_across_x(R)  # a disc: any yaw
                return {arm: (goal, R_grip, preshape)}
            return targets

        def onto_table(opening: float):
            """Pinch edges PRESS below the table, from where they are now; once both fingers
            touch the object, squeeze no harder than SQUEEZE past that command: the
            converging fingertips would pop a thin object up and out."""
            def targets():
                p, R, g = self.command[arm]
                if self._touched_at is None and scene.is_grasping(arm, "object", pads_only=False):
                    self._touched_at = g
                site = scene.eef_pose(arm)[0][2]
                tip = scene.fingertip_height(arm)
                goal = p.copy()
                goal[2] = site - (tip - self.table_top) - self.PRESS
                squeezed = opening if self._touched_at is None else max(opening, self._touched_at - self.SQUEEZE)
                return {arm: (goal, R, squeezed)}
            return targets

        # One step per phase: every step re-reads where the pinch edges are.
        pinch = [Phase("pinch", 1, "object", onto_table(g), local=True) for g in np.linspace(preshape, 0.0, 11)[1:]]
        return [
            Phase("approach", self.duration(15), "object", above(0.10)),
            Phase("pre-grasp", self.duration(7), "object", above(0.025), local=True),
            Phase("descend", self.duration(5), "object", onto_table(preshape), local=True),
            *pinch,
            Phase("hold", 2, "object", onto_table(0.0), local=True),
            Phase("lift", self.duration(6), "lift", self.shift(arm, 0.08)),
            Phase("hold", 2, "lift", self.shift(arm)),
        ]


PAD_GAP_COMMANDS = (0.0, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
PAD_GAP = (0.0136, 0.0174, 0.0303, 0.045, 0.0599, 0.0726, 0.0834, 0.0918, 0.1015, 0.1088)
"""Distance (m) between the pads at each of PAD_GAP_COMMANDS, measured in free space."""


def opening_for(width: float) -> float:
    """Gripper opening in [0, 1] whose pads are about `width` (m) apart (Robotiq 85)."""
    return float(np.interp(width, PAD_GAP, PAD_GAP_COMMANDS))

