"""lego (press fit): one arm picks up a brick and presses it onto the studs of a base.

The brick's hollow underside fits over a 2 x 2 block of studs with 1.5 mm to spare on
each side, so the brick seats only within about 1.5 mm and 5 degrees of the studs' pose:
the last centimetres are precise interaction, servoed on the brick's measured pose.
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.objects import BoxObject

from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, TRAIN_COLOURS, rgba
from daa.sim.scene import R_DOWN, table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, arm_phrase, every_instruction, yaw_quat
from daa.sim.tasks.common import (
    add_box,
    other_colour,
    palette,
    place_apart,
    place_on_side,
    rot_z,
    sample_arm,
    wrap_yaw,
    yaw_of,
)
from daa.sim.tasks.pick import opening_for, stiff

BRICK_HALF = (0.02, 0.02, 0.016)
"""Outer half extents (m) of the brick: a 4 cm square, 3.2 cm tall."""
WALL, TOP = 0.0035, 0.004
"""Thickness (m) of the brick's four walls and of its top: the underside is hollow."""
STUD_HALF, STUD_PITCH = (0.005, 0.005, 0.0045), 0.01
"""Half extents of each square stud and the offset (m) of the four from the base's centre:
they span 3 cm against the cavity's 3.3 cm, 1.5 mm of clearance on each side."""
BASE_HALF = (0.04, 0.04, 0.006)
"""Half extents (m) of the base plate the studs stand on (fixed to the table)."""
SEATED = BASE_HALF[2] + BRICK_HALF[2]
"""Height (m) of the brick's centre above the base's when its walls rest on the base."""
SEAT_TOLERANCE = 0.002
"""How far (m) above SEATED the brick may be and count as pressed on; resting on top of
the studs it stands 9 mm higher."""
STIFF_CONTACT = dict(friction="1.0 0.01 0.001", solref="0.005 1", solimp="0.95 0.99 0.0005", priority="1")
"""The added walls' and studs' contacts: pick's stiff ones (`pick.stiff`), which govern."""
BASE_X, BASE_Y = (-0.12, 0.04), (-0.12, 0.12)
MIN_DISTANCE = 0.13
"""Closest the base's centre may be to the brick's (m), so the hand has to carry it."""
NOUNS = ("brick", "block", "lego brick")
BASE_NOUNS = ("base", "baseplate", "studs")

TEMPLATES = (
    "press the {brick} onto the {base} with the {arm}",
    "put the {brick} on the {base} and press it down using the {arm}",
    "with the {arm}, fit the {brick} onto the {base}",
    "use the {arm} to snap the {brick} onto the {base}",
    "pick up the {brick} and press it onto the {base} with the {arm}",
)


class Lego(TaskGroup):
    name = "lego"
    description = "one arm picks up a brick and presses it onto the studs of a base (press fit)"

    def sample(self, rng, variation) -> EpisodeSpec:
        table_z = table_top(variation)
        arm = sample_arm(rng)
        colour = str(rng.choice(palette(variation)))
        base_colour = other_colour(rng, TRAIN_COLOURS, colour)
        brick = place_on_side(rng, arm, BRICK_HALF[2], table_z)
        base = place_apart(rng, BASE_X, BASE_Y, table_z + BASE_HALF[2], brick, MIN_DISTANCE)
        brick_yaw, base_yaw = (float(rng.uniform(-np.pi / 4, np.pi / 4)) for _ in range(2))
        instruction = str(rng.choice(TEMPLATES)).format(
            brick=f"{colour} {rng.choice(NOUNS)}", base=f"{base_colour} {rng.choice(BASE_NOUNS)}",
            arm=arm_phrase(rng, arm))
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=arm,
            objects={"brick": {"colour": colour}, "base": {"colour": base_colour}},
            poses={"brick": (brick, yaw_quat(brick_yaw)), "base": (base, yaw_quat(base_yaw))},
        )

    def build_objects(self, spec):
        return {"brick": build_brick(spec.objects["brick"]["colour"]),
                "base": build_base(spec.objects["base"]["colour"])}

    def success(self, scene) -> bool:
        return bool(seated(*scene.body_pose("brick"), *scene.body_pose("base"))
                    and not scene.is_grasping(scene.spec.arm, "brick", pads_only=False))

    def make_expert(self, view, rng):
        return LegoExpert(view, rng)

    def instructions(self) -> set[str]:
        return every_instruction(TEMPLATES, "arm", brick=[f"{c} {n}" for c in COLOURS for n in NOUNS],
                                 base=[f"{c} {n}" for c in TRAIN_COLOURS for n in BASE_NOUNS])


def seated(brick: np.ndarray, R_brick: np.ndarray, base: np.ndarray, R_base: np.ndarray) -> bool:
    """Whether the brick sits pressed over the base's studs: upright, centred on them, its
    walls on the base (it can only get that low with the studs inside its cavity)."""
    rel = R_base.T @ (brick - base)
    upright = R_brick[2, 2] > np.cos(np.radians(5))
    return bool(upright and np.linalg.norm(rel[:2]) < 0.003 and abs(rel[2] - SEATED) < SEAT_TOLERANCE)


def build_brick(colour: str) -> BoxObject:
    """A free body: the top plate (the BoxObject's own geoms, moved up), four walls and
    four drawn studs on top; the body's origin is the brick's centre."""
    hx, hy, hz = BRICK_HALF
    paint = rgba(colour)
    body = stiff(BoxObject(name="brick", size=(hx, hy, TOP / 2), density=1000.0, rgba=paint,
                           friction=(1.0, 0.01, 0.001)))
    root = body.get_obj()
    for g in root.iter("geom"):
        g.set("pos", f"0 0 {hz - TOP / 2:g}")
    colour_attr = " ".join(f"{v:g}" for v in paint)
    wall_h, wall_z = hz - TOP / 2, -TOP / 2  # walls hang from the top to the bottom
    walls = {"px": ((hx - WALL / 2, 0, wall_z), (WALL / 2, hy, wall_h)),
             "nx": ((-(hx - WALL / 2), 0, wall_z), (WALL / 2, hy, wall_h)),
             "py": ((0, hy - WALL / 2, wall_z), (hx - WALL, WALL / 2, wall_h)),
             "ny": ((0, -(hy - WALL / 2), wall_z), (hx - WALL, WALL / 2, wall_h))}
    for side, (pos, size) in walls.items():
        add_box(root, f"brick_wall_{side}", pos, size, paint, density="1000", **STIFF_CONTACT)
    for i, (sx, sy) in enumerate(itertools.product((-STUD_PITCH, STUD_PITCH), repeat=2)):
        ET.SubElement(root, "geom", name=f"brick_knob{i}_vis", type="cylinder", pos=f"{sx:g} {sy:g} {hz + 0.002:g}",
                      size="0.005 0.002", group="1", contype="0", conaffinity="0", mass="0", rgba=colour_attr)
    return body


def build_base(colour: str) -> BoxObject:
    """A plate fixed to the table with four square studs on top (collision boxes: box-box
    contacts are exact, where a cylinder's against the brick's walls is a single point)."""
    paint = rgba(colour)
    body = BoxObject(name="base", size=BASE_HALF, rgba=paint, joints=None, friction=(1.0, 0.01, 0.001))
    root = body.get_obj()
    for i, (sx, sy) in enumerate(itertools.product((-STUD_PITCH, STUD_PITCH), repeat=2)):
        add_box(root, f"base_stud{i}", (sx, sy, BASE_HALF[2] + STUD_HALF[2]), STUD_HALF, paint, **STIFF_CONTACT)
    return body


class LegoExpert(Expert):
    """Grasp the brick across two walls, carry it above the base turned to the studs'
    yaw, align it on its measured pose, lower it over the studs, press, let go, retreat."""

    PRESS = 0.004
    """How far (m) below the seated height the hand is commanded while pressing."""

    def attention_points(self):
        brick = self.view.scene.body_pose("brick")[0]
        base = self.view.scene.body_pose("base")[0]
        return {"brick": brick, "lift": brick + np.array([0.0, 0.0, 0.04]),
                "studs": base + np.array([0.0, 0.0, BASE_HALF[2] + 2 * STUD_HALF[2]])}

    def plan(self):
        arm = self.view.spec.arm
        scene = self.view.scene
        preshape = opening_for(2 * BRICK_HALF[0] + 0.025)

        def at_brick(height: float, opening: float):
            def targets():
                pos, R = scene.body_pose("brick")
                goal = pos + self.jitter(0.0015)
                goal[2] = max(pos[2], self.table_top + 0.012) + height
                return {arm: (goal, rot_z(wrap_yaw(yaw_of(R), np.pi / 2)) @ R_DOWN, opening)}
            return targets

        def over_studs(clearance: float, jitter: float = 0.0):
            """The hand where the held brick's centre comes `clearance` above its seated
            pose, turned by the brick's yaw error to the studs (modulo a quarter turn):
            from the measured poses, so a brick that slipped in the fingers still fits."""
            def targets():
                p, R, g = self.command[arm]
                site = scene.eef_pose(arm)[0]
                brick, R_brick = scene.body_pose("brick")
                base, R_base = scene.body_pose("base")
                turn = wrap_yaw(yaw_of(R_base) - yaw_of(R_brick), np.pi / 2)
                held = rot_z(turn) @ (site - brick)  # the hand seen from the brick, once turned
                goal = base + np.array([0.0, 0.0, SEATED + clearance]) + held + self.jitter(jitter)
                return {arm: (goal, rot_z(turn) @ R, g)}
            return targets

        # Alignment re-reads the poses every few steps: the brick must come within 1.5 mm.
        align = [Phase("align", 3, "studs", over_studs(0.015), local=True) for _ in range(4)]
        lower = [Phase("lower", 2, "studs", over_studs(h), local=True) for h in (0.010, 0.006, 0.003, 0.0)]
        return [
            *self.pick_up(arm, at_brick, "brick", lift=0.08, lift_attend="lift", opening=preshape),
            Phase("transport", self.duration(12), "studs", over_studs(0.05, 0.003)),
            *align,
            *lower,
            Phase("press", 4, "studs", self.shift(arm, -self.PRESS), local=True),
            # Open in place, in two steps: fingers opening while the hand rose dragged the
            # brick up, and opened at once from a full squeeze they flick it off the studs.
            Phase("loosen", 4, "studs", self.shift(arm, opening=opening_for(2 * BRICK_HALF[0])), local=True),
            Phase("release", 3, "studs", self.shift(arm, opening=preshape), local=True),
            Phase("retreat", self.duration(5), "studs", self.shift(arm, 0.08)),
        ]
