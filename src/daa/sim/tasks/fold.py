"""fold (the paper's handkerchief): both arms pinch the near corners of a cloth lying on the
table and fold it in half, near edge onto far edge.

The cloth is a MuJoCo flex, not a robosuite object: a GRID × GRID grid of vertices 20 cm
square whose edges keep their length (equality constraints) and whose layers collide with
each other, added to the compiled scene by `edit_model` and read back by its vertices
(`scene.flex_vertices`). A corner is pinched, and the cloth folded, as `tasks.cloth` does
for every cloth: by an equality while the fingers are closed on it, swung by both hands at
once. The flex makes the solver's system 150 degrees of freedom larger, so this group runs
slower than the rigid ones (docs/benchmarks.md).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from daa import geometry
from daa.sim.objects import COLOURS, rgba
from daa.sim.scene import table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, every_instruction, yaw_quat
from daa.sim.tasks.cloth import RADIUS, SwingFoldExpert, add_physics, add_pinches, update_pinches
from daa.sim.tasks.common import palette, place_in

CLOTH_HALF = 0.10
"""Half the side of the square cloth (m)."""
GRID = 7
"""Vertices per side (3.3 cm apart): the solver's cost grows with the cube of the flex's
degrees of freedom (9 × 9 ran 2.5× slower)."""
MASS = 0.03
"""The cloth's mass (kg)."""
CLOTH_X, CLOTH_Y, CLOTH_YAW = (-0.03, 0.02), (-0.03, 0.03), 0.15
"""Ranges of the cloth's centre (m) and yaw (rad), in front of both arms."""
ARC_HEIGHT = 0.7
"""The swing's height as a fraction of its radius (1: a half circle; lower lifts less of
the cloth's weight on the pinch: 5-6 cm from a fold at 0.6 against 8-10 at 1)."""
OVERSHOOT = 0.04
"""How far (m) past the pinch point's mirror the swing ends: the fold line is drawn a
little towards the far edge and the near edge sags between the hands, so a swing ending
at the mirror lays the top layer short, tented up to 5 cm high (of seeds 10-16, 5 folded
at 1.5 cm, all 7 at 3 and 4 cm; 4 cm left the lowest tents)."""
SPREAD = 0.004
"""How far (m) each hand moves outward, along the near edge, over the swing's first quarter:
the pinch points lie a little in from the corners, and an edge held slack sags and lands
crumpled."""
RELEASE_HEIGHT = 0.012
"""The swing ends this far (m) above the pinch height: the fingers open above the cloth
beneath the laid corner (opening on it, they pushed the bottom layer 2.7 cm)."""
FOLD_TOL = 0.035
"""Success: the vertices of the near half lie within this mean distance (m, in the table
plane) of their mirror vertices of the far half (SoftGym's ClothFold measure)."""
LYING = 0.05
"""Success: no vertex more than this (m) above the table top: the fold lies, it is not
held up (a pinched corner lifted clear of the table is 8 cm up; the loose bend at the
fold line of a laid fold stands 2-5 cm)."""
NOUNS = ("handkerchief", "cloth", "napkin")

TEMPLATES = (
    "fold the {cloth} in half",
    "fold the {cloth} in half away from you with both grippers",
    "pick up the two near corners of the {cloth} and fold it over",
    "use both arms to fold the {cloth}",
    "fold the near edge of the {cloth} onto its far edge",
)


def cloth_element(spec: EpisodeSpec) -> ET.Element:
    """The cloth's `flexcomp` element (MJCF) for the episode's pose and colour."""
    (pos, quat), c = spec.poses["cloth"], spec.objects["cloth"]
    spacing = 2 * CLOTH_HALF / (GRID - 1)
    fmt = lambda v: " ".join(f"{x:.6g}" for x in v)  # noqa: E731
    flex = ET.Element("flexcomp", name="cloth", type="grid", count=f"{GRID} {GRID} 1", dim="2",
                      spacing=fmt((spacing,) * 3), pos=fmt(pos), quat=fmt(quat), radius=f"{RADIUS:g}",
                      mass=f"{MASS:g}", rgba=fmt(rgba(c["colour"])))
    return add_physics(flex)


def grid_index(ix: int, iy: int) -> int:
    """The vertex at row `ix` (0 = the near edge) and column `iy` (0 = the right, -y side):
    flexcomp numbers a grid's vertices with y fastest."""
    return ix * GRID + iy


CORNER_INDEX = {"near left": (GRID - 1), "near right": 0, "far left": GRID * GRID - 1, "far right": GRID * (GRID - 1)}
"""The vertex index of each corner (rows from the near edge, columns from the right)."""


def corners(vertices: np.ndarray) -> dict[str, np.ndarray]:
    """The four corners (world) of the cloth's vertices: near/far × left/right."""
    return {name: vertices[index] for name, index in CORNER_INDEX.items()}


def fold_error(vertices: np.ndarray) -> float:
    """Mean distance (m, in the table plane) from each vertex of the near half to its mirror
    in the far half (folded in half along the middle row: 0 when perfectly folded)."""
    near = [grid_index(ix, iy) for ix in range(GRID // 2) for iy in range(GRID)]
    mirror = [grid_index(GRID - 1 - ix, iy) for ix in range(GRID // 2) for iy in range(GRID)]
    return float(np.linalg.norm(vertices[near, :2] - vertices[mirror, :2], axis=1).mean())


class Fold(TaskGroup):
    name = "fold"
    description = "both arms pinch the near corners of a handkerchief and fold it in half onto its far edge"

    def sample(self, rng, variation) -> EpisodeSpec:
        colour, noun = str(rng.choice(palette(variation))), str(rng.choice(NOUNS))
        centre = place_in(rng, CLOTH_X, CLOTH_Y, RADIUS, table_top(variation))
        yaw = float(rng.uniform(-CLOTH_YAW, CLOTH_YAW))
        instruction = str(rng.choice(TEMPLATES)).format(cloth=f"{colour} {noun}")
        return EpisodeSpec(task=self.name, instruction=instruction, variation=variation, arm=None,
                           objects={"cloth": {"colour": colour, "noun": noun}},
                           poses={"cloth": (centre, yaw_quat(yaw))})

    def build_objects(self, spec):
        return {}  # the cloth is a flex: `edit_model` adds it

    def initial_poses(self, spec):
        return {}  # the flex starts where its element puts it

    def edit_model(self, root: ET.Element, spec: EpisodeSpec) -> None:
        root.find("worldbody").append(cloth_element(spec))
        add_pinches(root, "cloth", CORNER_INDEX.values())

    def control(self, scene) -> None:
        update_pinches(scene, "cloth", tuple(CORNER_INDEX.values()))

    def occupied(self, spec: EpisodeSpec) -> list[np.ndarray]:
        """The cloth's centre, corners and edge midpoints: no point of it is farther than
        7 cm from one, so a distractor kept 10 cm from them lies off the cloth."""
        pos, quat = spec.poses["cloth"]
        R = geometry.matrix_from_quat(quat)
        return [pos + R @ np.array([u, v, 0.0]) for u in (-CLOTH_HALF, 0.0, CLOTH_HALF)
                for v in (-CLOTH_HALF, 0.0, CLOTH_HALF)]

    def success(self, scene) -> bool:
        vertices = scene.flex_vertices("cloth")
        lying = vertices[:, 2].max() < scene.table_top + LYING
        return bool(lying and fold_error(vertices) < FOLD_TOL)

    def make_expert(self, view, rng):
        return FoldExpert(view, rng)

    def instructions(self) -> set[str]:
        return every_instruction(TEMPLATES, cloth=[f"{c} {n}" for c in COLOURS for n in NOUNS])


class FoldExpert(SwingFoldExpert):
    """Both hands: pinch a near corner each, swing it over the middle row to just past its
    far corner, let go there, rise (`SwingFoldExpert`)."""

    flex, pose = "cloth", "cloth"
    arc_height, overshoot, spread, release_height = ARC_HEIGHT, OVERSHOOT, SPREAD, RELEASE_HEIGHT

    def attention_points(self):
        c = corners(self.view.scene.flex_vertices("cloth"))
        return {"near": (c["near left"] + c["near right"]) / 2, "far": (c["far left"] + c["far right"]) / 2,
                "middle": self.fold_line()}

    def near_corners(self):
        return {"left": CORNER_INDEX["near left"], "right": CORNER_INDEX["near right"]}

    def middle_row(self):
        return [grid_index(GRID // 2, iy) for iy in range(GRID)]
