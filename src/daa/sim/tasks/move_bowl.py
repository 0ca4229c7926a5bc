"""move-bowl: both arms hold a pot by its two handles, lift it and set it down on a plate."""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import CylinderObject, PotWithHandlesObject

from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, rgba
from daa.sim.scene import R_DOWN, table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, every_instruction, yaw_quat
from daa.sim.tasks.common import other_colour, palette, place_in, rot_z

POT_HALF = (0.055, 0.055, 0.045)
HANDLE_LENGTH = 0.07
PLATE_RADIUS, PLATE_HALF_THICKNESS = 0.1, 0.004
POT_X, POT_Y = (-0.13, -0.07), (-0.04, 0.04)
MOVE_X, MOVE_Y = (0.12, 0.18), (-0.05, 0.05)
PLATE_COLOURS = ("white", "blue", "black", "orange")

TEMPLATES = (
    "move the {pot} onto the {plate} with both arms",
    "use both grippers to carry the {pot} to the {plate}",
    "lift the {pot} by its handles and put it on the {plate}",
    "with both hands, place the {pot} on the {plate}",
    "hold the {pot} from both sides and move it onto the {plate}",
)


class MoveBowl(TaskGroup):
    name = "move-bowl"
    description = "both arms hold a pot by its handles and move it onto a plate"

    def sample(self, rng, variation) -> EpisodeSpec:
        table_z = table_top(variation)
        colour = str(rng.choice(palette(variation)))
        plate_colour = other_colour(rng, PLATE_COLOURS, colour)
        pot = place_in(rng, POT_X, POT_Y, POT_HALF[2], table_z)
        plate = pot + np.array([rng.uniform(*MOVE_X), rng.uniform(*MOVE_Y), 0.0])
        plate[2] = table_z + PLATE_HALF_THICKNESS
        yaw = float(rng.uniform(-0.2, 0.2))
        noun = str(rng.choice(("pot", "bowl")))
        instruction = str(rng.choice(TEMPLATES)).format(pot=f"{colour} {noun}", plate=f"{plate_colour} plate")
        return EpisodeSpec(
            task=self.name, instruction=instruction, variation=variation, arm=None,
            objects={"pot": {"colour": colour, "noun": noun}, "plate": {"colour": plate_colour}},
            poses={"pot": (pot, yaw_quat(yaw)),
                   "plate": (plate, np.array([1.0, 0, 0, 0]))},
        )

    def build_objects(self, spec):
        pot_rgba = list(rgba(spec.objects["pot"]["colour"]))
        pot = PotWithHandlesObject(name="pot", body_half_size=POT_HALF, handle_length=HANDLE_LENGTH,
                                   density=250, use_texture=False, rgba_body=pot_rgba, rgba_handle_0=pot_rgba,
                                   rgba_handle_1=pot_rgba, handle_friction=1.5)
        plate = CylinderObject(name="plate", size=(PLATE_RADIUS, PLATE_HALF_THICKNESS), joints=None,
                               rgba=rgba(spec.objects["plate"]["colour"]))
        return {"pot": pot, "plate": plate}

    def success(self, scene) -> bool:
        pos, R = scene.body_pose("pot")
        target = scene.spec.poses["plate"][0]
        on_plate = np.linalg.norm(pos[:2] - target[:2]) < 0.05
        resting = pos[2] < scene.table_top + 2 * PLATE_HALF_THICKNESS + POT_HALF[2] + 0.01
        released = not (scene.is_grasping("left", "pot") or scene.is_grasping("right", "pot"))
        return bool(on_plate and resting and R[2, 2] > 0.95 and released)

    def make_expert(self, view, rng):
        return MoveBowlExpert(view, rng)

    def instructions(self) -> set[str]:
        return every_instruction(TEMPLATES, pot=[f"{c} {n}" for c in COLOURS for n in ("pot", "bowl")],
                                 plate=[f"{c} plate" for c in PLATE_COLOURS])


def handle_position(scene, index: int) -> np.ndarray:
    """World position of the pot's handle `index` (0 at the pot's +y, held by the left arm)."""
    return scene.site_position("pot", f"handle{index}")


class MoveBowlExpert(Expert):
    """Both arms: approach the handles, grasp, lift together, carry, lower, release, retreat."""

    HANDLE = {"left": 0, "right": 1}

    def attention_points(self):
        pos = self.view.scene.body_pose("pot")[0]
        return {"pot": pos + np.array([0.0, 0.0, POT_HALF[2]]),
                "plate": self.view.spec.poses["plate"][0] + np.array([0.0, 0.0, POT_HALF[2]])}

    def plan(self):
        scene = self.view.scene
        delta = self.view.spec.poses["plate"][0][:2] - self.view.spec.poses["pot"][0][:2]

        def at_handles(height: float, opening: float):
            def targets():
                R = rot_z(float(np.arctan2(*scene.body_pose("pot")[1][[1, 0], 0]))) @ R_DOWN
                out = {}
                for arm, i in self.HANDLE.items():
                    h = handle_position(scene, i) + self.jitter(0.0015)
                    h[2] += 0.002 + height  # shallow: a deep bar gets hooked by the finger linkage
                    out[arm] = (h, R, opening)
                return out
            return targets

        def shift(dx: float, dy: float, dz: float, opening: float | None = None):
            def targets():
                out = {}
                for arm in self.HANDLE:
                    p, R, g = self.command[arm]
                    out[arm] = (p + np.array([dx, dy, dz]), R, g if opening is None else opening)
                return out
            return targets

        lift = 0.08
        ajar = 0.55  # fully open, the inner finger wedges against the pot wall
        return [
            Phase("approach", self.duration(14), "pot", at_handles(0.08, ajar)),
            Phase("pre-grasp", self.duration(7), "pot", at_handles(0.0, ajar), local=True),
            Phase("settle", 3, "pot", shift(0, 0, 0), local=True),
            Phase("grasp", self.duration(4, 0.1), "pot", shift(0, 0, 0, 0.0), local=True),
            Phase("lift", self.duration(7), "pot", shift(0, 0, lift)),
            Phase("transport", self.duration(12), "plate", shift(delta[0], delta[1], 0.0)),
            Phase("lower", self.duration(7), "plate", shift(0, 0, -lift + 2 * PLATE_HALF_THICKNESS + 0.004),
                  local=True),
            Phase("release", 3, "plate", shift(0, 0, 0, ajar), local=True),
            Phase("retreat", self.duration(5), "plate", shift(0, 0, 0.08)),
        ]
