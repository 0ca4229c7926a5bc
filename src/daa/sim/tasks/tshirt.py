"""t-shirt (the paper's t-shirt group): a t-shirt lies flat on the table, collar away from
the arms; both arms at once pinch the hem's corners and fold the shirt in half, hem onto
shoulders, its sleeves left lying.

The shirt is a MuJoCo flex (`tasks.cloth`): a body of BODY_ROWS × BODY_COLS vertices with a
sleeve of SLEEVE_COLS columns on each side of its shoulder rows, given vertex by vertex
(flexcomp `direct`) because a grid has no sleeves. The paper's t-shirt covered the edges
of the camera's view and broke its eye tracker; this one is scaled so that the hem's
corners lie in the fovea when the demonstrator looks between them.

Folding the sleeves in first, both hands at once, was tried and dropped: the cuffs' mirrors
across the seams lie 6 cm apart, and the wrists collided there.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import cache

import numpy as np

from daa import geometry
from daa.sim.objects import COLOURS, rgba
from daa.sim.scene import table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, every_instruction, yaw_quat
from daa.sim.tasks.cloth import RADIUS, SwingFoldExpert, add_physics, add_pinches, update_pinches
from daa.sim.tasks.common import palette, place_in

BODY_HALF_LENGTH, BODY_HALF_WIDTH = 0.09, 0.08
"""Half the body's length (hem to collar, along the shirt's x) and width (m)."""
BODY_ROWS, BODY_COLS = 7, 5
"""Vertices of the body along its length and across it (3 × 4 cm apart)."""
SLEEVE_ROWS = 3
"""The sleeves hang from the body's last SLEEVE_ROWS rows (the shoulders, by the collar)."""
SLEEVE_COLS, SLEEVE_SPACING = 2, 0.025
"""Vertex columns of each sleeve beyond its seam (the body's edge column), and their spacing
(m): a 5 cm sleeve."""
MASS = 0.03
"""The shirt's mass (kg)."""
BENDING = (1e4, 0.002)
"""Young's modulus (Pa) and thickness (m) of the shirt's resistance to bending (fold's
handkerchief has none). Without it the laid layer kept any tent that friction held up."""
SHIRT_X, SHIRT_Y, SHIRT_YAW = (-0.03, 0.02), (-0.03, 0.03), 0.15
"""Ranges of the shirt's centre (m) and yaw (rad), in front of both arms."""
OVERSHOOT, SPREAD = 0.03, 0.004
"""How far (m) past the hem's mirror the swing ends, and how far each hand moves outward
along the hem over the swing's first quarter (fold's reasons hold here). Fold's 4 cm
tented the shorter body's top layer above 5 cm on a clean seed; on it and three others 2 cm
laid the hem short (fold error up to 2.6 cm of 3), 3 cm gave the lowest errors and tents
(docs/simulator.md)."""
FOLD_TOL = 0.03
"""Success: the body's hem half lies within this mean distance (m, in the table plane) of
its mirror in the collar half."""
LYING = 0.05
"""Success: no vertex more than this (m) above the table top: the fold lies, it is not held
up (as fold's)."""
NOUNS = ("t-shirt", "shirt", "tee")

TEMPLATES = (
    "fold the {shirt} in half",
    "fold the {shirt} in half, bottom to top, with both grippers",
    "pick up the hem of the {shirt} by its corners and fold it onto the collar",
    "use both arms to fold the {shirt}",
    "fold the bottom of the {shirt} up to its shoulders",
)


@cache
def rest_shape() -> tuple[np.ndarray, dict[tuple[int, int], int]]:
    """The flat shirt's vertices in its own frame (n, 3; x from hem to collar, y to its
    left) and the index of each (row, column); columns count from the shirt's right cuff
    (0) to its left one, the body's between them."""
    xs = np.linspace(-BODY_HALF_LENGTH, BODY_HALF_LENGTH, BODY_ROWS)
    body_y = np.linspace(-BODY_HALF_WIDTH, BODY_HALF_WIDTH, BODY_COLS)
    sleeve = SLEEVE_SPACING * np.arange(1, SLEEVE_COLS + 1)
    ys = np.concatenate([-BODY_HALF_WIDTH - sleeve[::-1], body_y, BODY_HALF_WIDTH + sleeve])
    points, index = [], {}
    for row, x in enumerate(xs):
        for col, y in enumerate(ys):
            if is_body(col) or row >= BODY_ROWS - SLEEVE_ROWS:
                index[row, col] = len(points)
                points.append((x, y, 0.0))
    return np.array(points), index


def is_body(col: int) -> bool:
    """Whether a column is the body's (not a sleeve's)."""
    return SLEEVE_COLS <= col < SLEEVE_COLS + BODY_COLS


def triangles() -> list[tuple[int, int, int]]:
    """Two triangles for every square of neighbouring vertices of the shirt."""
    _, index = rest_shape()
    out = []
    for (row, col), a in index.items():
        b, c, d = index.get((row, col + 1)), index.get((row + 1, col)), index.get((row + 1, col + 1))
        if None not in (b, c, d):
            out += [(a, b, d), (a, d, c)]
    return out


def body_corners(row: int) -> dict[str, int]:
    """The body's left and right corner vertices on `row` (0: the hem)."""
    index = rest_shape()[1]
    return {"left": index[row, SLEEVE_COLS + BODY_COLS - 1], "right": index[row, SLEEVE_COLS]}


def hem_corners() -> dict[str, int]:
    """The vertex each hand pinches: the hem's left and right corners."""
    return body_corners(0)


def fold_error(vertices: np.ndarray) -> float:
    """Mean distance (m, in the table plane) from each vertex of the body's hem half to its
    mirror in the collar half (0 when folded in half)."""
    index = rest_shape()[1]
    body = range(SLEEVE_COLS, SLEEVE_COLS + BODY_COLS)
    near = [index[row, col] for row in range(BODY_ROWS // 2) for col in body]
    mirror = [index[BODY_ROWS - 1 - row, col] for row in range(BODY_ROWS // 2) for col in body]
    return float(np.linalg.norm(vertices[near, :2] - vertices[mirror, :2], axis=1).mean())


def shirt_element(spec: EpisodeSpec) -> ET.Element:
    """The shirt's `flexcomp` element (MJCF) for the episode's pose and colour."""
    (pos, quat), c = spec.poses["shirt"], spec.objects["shirt"]
    fmt = lambda v: " ".join(f"{x:.6g}" for x in np.ravel(v))  # noqa: E731
    flex = ET.Element("flexcomp", name="shirt", type="direct", dim="2", point=fmt(rest_shape()[0]),
                      element=" ".join(str(i) for t in triangles() for i in t), pos=fmt(pos), quat=fmt(quat),
                      radius=f"{RADIUS:g}", mass=f"{MASS:g}", rgba=fmt(rgba(c["colour"])))
    return add_physics(flex, BENDING)


class TShirt(TaskGroup):
    name = "t-shirt"
    description = "both arms pinch the hem's corners of a t-shirt and fold it in half onto its shoulders"

    def sample(self, rng, variation) -> EpisodeSpec:
        colour, noun = str(rng.choice(palette(variation))), str(rng.choice(NOUNS))
        centre = place_in(rng, SHIRT_X, SHIRT_Y, RADIUS, table_top(variation))
        yaw = float(rng.uniform(-SHIRT_YAW, SHIRT_YAW))
        instruction = str(rng.choice(TEMPLATES)).format(shirt=f"{colour} {noun}")
        return EpisodeSpec(task=self.name, instruction=instruction, variation=variation, arm=None,
                           objects={"shirt": {"colour": colour, "noun": noun}},
                           poses={"shirt": (centre, yaw_quat(yaw))})

    def build_objects(self, spec):
        return {}  # the shirt is a flex: `edit_model` adds it

    def initial_poses(self, spec):
        return {}  # the flex starts where its element puts it

    def edit_model(self, root: ET.Element, spec: EpisodeSpec) -> None:
        root.find("worldbody").append(shirt_element(spec))
        add_pinches(root, "shirt", hem_corners().values())

    def control(self, scene) -> None:
        update_pinches(scene, "shirt", tuple(hem_corners().values()))

    def occupied(self, spec: EpisodeSpec) -> list[np.ndarray]:
        """Points of the shirt no point of it is farther than 6 cm from: its body's centre,
        corners and edge midpoints, and each cuff's ends, so a distractor kept 10 cm from
        them lies off the shirt."""
        pos, quat = spec.poses["shirt"]
        R = geometry.matrix_from_quat(quat)
        reach = BODY_HALF_WIDTH + SLEEVE_COLS * SLEEVE_SPACING
        local = [(u, v) for u in (-BODY_HALF_LENGTH, 0.0, BODY_HALF_LENGTH) for v in (-BODY_HALF_WIDTH, 0.0, BODY_HALF_WIDTH)]
        top = BODY_HALF_LENGTH
        bottom = top - 2 * BODY_HALF_LENGTH * (SLEEVE_ROWS - 1) / (BODY_ROWS - 1)
        local += [(u, s * reach) for u in (bottom, top) for s in (-1, 1)]
        return [pos + R @ np.array([u, v, 0.0]) for u, v in local]

    def success(self, scene) -> bool:
        vertices = scene.flex_vertices("shirt")
        lying = vertices[:, 2].max() < scene.table_top + LYING
        return bool(lying and fold_error(vertices) < FOLD_TOL)

    def make_expert(self, view, rng):
        return TShirtExpert(view, rng)

    def instructions(self) -> set[str]:
        return every_instruction(TEMPLATES, shirt=[f"{c} {n}" for c in COLOURS for n in NOUNS])


class TShirtExpert(SwingFoldExpert):
    """Both hands: pinch a hem corner each, swing it over the body's middle row to just past
    the collar's corner, let go there, rise (`SwingFoldExpert`, as fold's handkerchief)."""

    flex, pose = "shirt", "shirt"
    overshoot, spread = OVERSHOOT, SPREAD

    def attention_points(self):
        v = self.view.scene.flex_vertices("shirt")
        hem, collar = hem_corners(), body_corners(BODY_ROWS - 1)
        return {"near": (v[hem["left"]] + v[hem["right"]]) / 2, "far": (v[collar["left"]] + v[collar["right"]]) / 2,
                "middle": self.fold_line()}

    def near_corners(self):
        return hem_corners()

    def middle_row(self):
        index = rest_shape()[1]
        return [index[row, col] for row in {(BODY_ROWS - 1) // 2, BODY_ROWS // 2}  # the middle row(s)
                for col in range(SLEEVE_COLS, SLEEVE_COLS + BODY_COLS)]
