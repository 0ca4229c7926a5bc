"""thread (needle-threading analogue): the left arm holds up a ring, the right arm passes a
rod down through it.
"""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import CylinderObject
from robosuite.models.objects.composite import HollowCylinderObject

from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, rgba
from daa.sim.scene import R_DOWN, table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, every_instruction
from daa.sim.tasks.common import add_box, grasp_height, palette, place_in, rot_z, two_colours

R_ACROSS_STEM = rot_z(np.pi / 2) @ R_DOWN
"""Left gripper turned so its fingers close across the stem (along x)."""

RING_OUTER, RING_INNER, RING_HALF = 0.032, 0.022, 0.012
STEM_HALF = (0.008, 0.045, 0.008)
"""A handle on the ring's +y side: the holder grips its end, far from the rod's gripper."""
STEM_GRIP = RING_OUTER + 2 * STEM_HALF[1] - 0.015
ROD_RADIUS, ROD_HALF = 0.007, 0.05
RING_X, RING_Y = (-0.12, -0.04), (0.14, 0.22)
ROD_X, ROD_Y = (-0.12, -0.04), (-0.24, -0.16)
"""Where the ring and the rod lie (m): each in front of the arm that grasps it."""
MEET = np.array([-0.02, -0.03, 0.11])
"""Where the ring is held up (its centre), roughly between the arms (z above the table top)."""

TEMPLATES = (
    "thread the {rod} through the {ring}",
    "hold up the {ring} with the left gripper and pass the {rod} through it with the right",
    "pass the {rod} through the {ring} held by the black gripper",
    "use both arms to put the {rod} through the {ring}",
    "insert the {rod} into the {ring} while holding the ring up",
)


class Thread(TaskGroup):
    name = "thread"
    description = "the left arm holds up a ring, the right arm passes a rod through it"

    def sample(self, rng, variation) -> EpisodeSpec:
        table_z = table_top(variation)
        ring_colour, rod_colour = two_colours(rng, palette(variation))
        ring = place_in(rng, RING_X, RING_Y, RING_HALF, table_z)
        rod = place_in(rng, ROD_X, ROD_Y, ROD_HALF, table_z)
        instruction = str(rng.choice(TEMPLATES)).format(ring=f"{ring_colour} ring", rod=f"{rod_colour} rod")
        one = np.array([1.0, 0, 0, 0])
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=None,
            objects={"ring": {"colour": ring_colour}, "rod": {"colour": rod_colour}},
            poses={"ring": (ring, one), "rod": (rod, one)},
        )

    def build_objects(self, spec):
        ring = HollowCylinderObject(name="ring", outer_radius=RING_OUTER, inner_radius=RING_INNER,
                                         height=RING_HALF, ngeoms=12, density=300.0, friction=(1.5, 0.01, 0.001),
                                         rgba=rgba(spec.objects["ring"]["colour"]))
        add_box(ring.get_obj(), "ring_stem", (0, RING_OUTER + STEM_HALF[1] - 0.002, 0), STEM_HALF,
                rgba(spec.objects["ring"]["colour"]), density="300", friction="1.5 0.01 0.001")
        return {
            "ring": ring,
            "rod": CylinderObject(name="rod", size=(ROD_RADIUS, ROD_HALF), density=300.0,
                                  friction=(1.5, 0.01, 0.001), rgba=rgba(spec.objects["rod"]["colour"])),
        }

    def success(self, scene) -> bool:
        ring, R_ring = scene.body_pose("ring")
        rod, R_rod = scene.body_pose("rod")
        bottom = rod - R_rod[:, 2] * ROD_HALF
        # where the rod's axis crosses the ring's plane, relative to the ring's centre
        axis = R_rod[:, 2]
        n = R_ring[:, 2]
        denom = float(np.dot(axis, n))
        if abs(denom) < 0.3:
            return False
        s = float(np.dot(ring - rod, n)) / denom
        crossing = rod + s * axis
        inside = np.linalg.norm((crossing - ring) - np.dot(crossing - ring, n) * n) < RING_INNER - ROD_RADIUS
        through = float(np.dot(bottom - ring, n)) < -RING_HALF
        return bool(inside and through and abs(s) < ROD_HALF and ring[2] > scene.table_top + 0.05)

    def make_expert(self, view, rng):
        return ThreadExpert(view, rng)

    def instructions(self) -> set[str]:
        return every_instruction(TEMPLATES, ring=[f"{c} ring" for c in COLOURS], rod=[f"{c} rod" for c in COLOURS])


class ThreadExpert(Expert):
    """Left: grasp the ring's handle, hold it up at MEET. Right: grasp the rod near its top,
    bring it above the ring, lower it through.

    One grasp after the other, each looked at, as a demonstrator does: the policy sees only
    the fovea, and with both grasps at once (the gaze on the ring) the right hand closes on
    the rod outside it, so no policy could see where the rod is."""

    def attention_points(self):
        ring = self.view.scene.body_pose("ring")[0]
        return {"ring": ring, "handle": ring + np.array([0.0, STEM_GRIP, 0.0]),
                "rod": self.view.scene.body_pose("rod")[0] + np.array([0, 0, ROD_HALF]),
                "hole": ring + np.array([0.0, 0.0, RING_HALF])}

    def plan(self):
        scene = self.view.scene
        def ring_grasp(height: float, opening: float):
            def targets():
                ring = scene.body_pose("ring")[0]
                left = ring + np.array([0.0, STEM_GRIP, 0.0]) + self.jitter(0.001)
                left[2] = grasp_height(ring[2], self.table_top) + height
                return {"left": (left, R_ACROSS_STEM, opening)}
            return targets

        def rod_grasp(height: float, opening: float):
            def targets():
                rod = scene.body_pose("rod")[0]
                right = rod + self.jitter(0.001)
                right[2] = rod[2] + ROD_HALF - 0.02 + height
                return {"right": (right, R_DOWN, opening)}
            return targets

        def rod_over(centre: np.ndarray, clearance: float, depth: float = 0.0) -> np.ndarray:
            """The rod hand's position that puts the rod's axis on a ring centred at `centre`,
            its bottom `clearance` above the ring's top, lowered by `depth`."""
            p_r, rod = self.command["right"][0], scene.body_pose("rod")[0]
            goal = p_r + (centre - rod)
            goal[2] = centre[2] + RING_HALF + clearance + ROD_HALF + (p_r[2] - rod[2]) - depth
            return goal

        def present():
            """Ring centre to MEET; the rod raised and brought over it, its bottom 3 cm above
            the ring's top: the two move together, so the rod clears the ring's rim long
            before it is above it (it is 21 cm aside when its bottom passes the rim's height)."""
            ring, meet = scene.body_pose("ring")[0], self.above_table(MEET)
            p_l, R_l, g_l = self.command["left"]
            _, R_r, g_r = self.command["right"]
            return {"left": (p_l + (meet - ring), R_l, g_l), "right": (rod_over(meet, 0.03), R_r, g_r)}

        def over_hole(depth: float):
            def targets():
                _, R_r, g_r = self.command["right"]
                goal = rod_over(scene.body_pose("ring")[0], 0.02, depth)
                return {"right": (goal + self.jitter(0.0005), R_r, g_r)}
            return targets

        return [
            *self.take_hold("left", ring_grasp, "handle", what="ring", steps=(14, 7, 3), approach_attend="ring"),
            *self.take_hold("right", rod_grasp, "rod", what="rod", steps=(14, 7, 3)),
            Phase("present", self.duration(12), "hole", present),
            Phase("align", self.duration(8), "hole", over_hole(0.0), local=True),
            Phase("insert", self.duration(8), "hole", over_hole(2 * RING_HALF + 0.035), local=True),
            Phase("hold", 2, "hole", self.stay(), local=True),
        ]
