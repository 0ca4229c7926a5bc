"""fold (the paper's handkerchief): both arms pinch the near corners of a cloth lying on the
table and fold it in half, near edge onto far edge.

The cloth is a MuJoCo flex, not a robosuite object: a GRID × GRID grid of vertices 20 cm
square whose edges keep their length (equality constraints) and whose layers collide with
each other, added to the compiled scene by `edit_model` and read back by its vertices
(`scene.flex_vertices`). A corner is pinched by an equality, not by friction: when the
fingers close with a corner vertex between them, `control` ties the vertex to the hand
until they open (SoftGym's pickers attach likewise; a contact-only pinch let a coarse
cloth slip out and needed a 9 × 9 grid, 2.5× the solver's cost). Its physics runs
on robosuite's solver (Newton, elliptic cones): CG went unstable with the pinch. The flex
makes the solver's system 150 degrees of freedom larger, so this group runs slower than the
rigid ones (docs/benchmarks.md).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from daa import geometry
from daa.sim.experts import Expert, Phase
from daa.sim.objects import COLOURS, rgba
from daa.sim.scene import R_DOWN, ROBOT_FOR_ARM, table_top
from daa.sim.tasks.base import EpisodeSpec, TaskGroup, every_instruction, yaw_quat
from daa.sim.tasks.common import palette, place_in, rot_z, yaw_of

CLOTH_HALF = 0.10
"""Half the side of the square cloth (m)."""
GRID = 7
"""Vertices per side (3.3 cm apart): the solver's cost grows with the cube of the flex's
degrees of freedom (9 × 9 ran 2.5× slower)."""
RADIUS = 0.004
"""Half the cloth's thickness (m): the radius of its vertices and elements in collisions."""
MASS = 0.03
"""The cloth's mass (kg)."""
CLOTH_X, CLOTH_Y, CLOTH_YAW = (-0.03, 0.02), (-0.03, 0.03), 0.15
"""Ranges of the cloth's centre (m) and yaw (rad), in front of both arms."""
INSET = 0.005
"""The pinch's centre lies this far (m) in from a corner along its diagonal; the fingers
close across the diagonal, one on each side of the corner, and bunch it between the pads."""
GRIP_TURN = np.pi / 4
"""The fingers' closing axis, turned this far (rad) from the near edge (mirrored per hand;
pi / 4: across the corner's diagonal)."""
FRICTION = 1.2
"""Sliding friction of the cloth (the larger of two touching surfaces' counts): at 1.5 the
laid layer sprang back 2-3 cm towards the fold line as the fingers opened."""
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
ARC_STEPS, STEPS_PER_WAYPOINT = 8, 4
"""Waypoints of the swing and control steps to each."""
RELEASE_HEIGHT = 0.012
"""The swing ends this far (m) above the pinch height: the fingers open above the cloth
beneath the laid corner (opening on it, they pushed the bottom layer 2.7 cm)."""
SELFCOLLIDE = "auto"
"""The cloth's self-collision (MuJoCo flex `selfcollide`): without it the layers pass
through each other and the fold line slid 5.6 cm during the swing."""
RELEASE_STEPS, CLEAR_STEPS = 3, 1
"""Control steps the opened fingers wait before rising, and the steps of their first 2 cm."""
FOLD_TOL = 0.035
"""Success: the vertices of the near half lie within this mean distance (m, in the table
plane) of their mirror vertices of the far half (SoftGym's ClothFold measure)."""
LYING = 0.05
"""Success: no vertex more than this (m) above the table top: the fold lies, it is not
held up (a pinched corner lifted clear of the table is 8 cm up; the loose bend at the
fold line of a laid fold stands 2-5 cm)."""
PINCH_REACH = 0.02
"""A corner is pinched when the fingers have closed (below `PINCH_CLOSED`) with its vertex
this close (m) to the grip site, the point between the fingertips."""
PINCH_CLOSED, PINCH_OPEN = 0.5, 0.7
"""Measured gripper openings at which a pinch takes hold and lets go (hysteresis)."""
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
    ET.SubElement(flex, "edge", equality="true", damping="0.001")
    ET.SubElement(flex, "contact", condim="3", solref="0.003 1", selfcollide=SELFCOLLIDE, friction=f"{FRICTION:g} 0.005 0.0001")
    return flex


def pinch_equality(arm: str, corner: str) -> str:
    """Name of the (inactive until pinched) equality that ties a corner vertex to an arm's hand."""
    return f"pinch {arm} {corner}"


def pinch_elements() -> list[ET.Element]:
    """One inactive `connect` per arm and corner: the corner's vertex body to the hand (the
    gripper's eef body, which holds the grip site)."""
    out = []
    for arm, robot in ROBOT_FOR_ARM.items():
        for corner, index in CORNER_INDEX.items():
            out.append(ET.Element("connect", name=pinch_equality(arm, corner), body1=f"cloth_{index}",
                                  body2=f"gripper{robot}_right_eef", anchor="0 0 0", active="false",
                                  solref="0.01 1"))
    return out


def pinch_state(held: bool, distance: float, opening: float) -> bool:
    """Whether a corner is held after this step: it takes hold when the fingers have closed
    with the corner between them, and lets go only when they open again."""
    if held:
        return opening <= PINCH_OPEN
    return opening < PINCH_CLOSED and distance < PINCH_REACH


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
        equality = root.find("equality")
        if equality is None:
            equality = ET.SubElement(root, "equality")
        equality.extend(pinch_elements())

    def control(self, scene) -> None:
        """The pinch: a corner between closed fingers follows the hand until they open (a
        contact-only pinch let the corner slip out; SoftGym's pickers attach likewise)."""
        m, d = scene.mj_model, scene.mj_data
        vertices = scene.flex_vertices("cloth")
        for arm in ROBOT_FOR_ARM:
            site, _ = scene.eef_pose(arm)
            opening = scene.gripper_opening(arm)
            ids = {c: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, pinch_equality(arm, c)) for c in CORNER_INDEX}
            held = [c for c, i in ids.items() if d.eq_active[i]]
            if held:
                if not pinch_state(True, 0.0, opening):
                    d.eq_active[ids[held[0]]] = 0
                continue
            corner = min(CORNER_INDEX, key=lambda c: np.linalg.norm(vertices[CORNER_INDEX[c]] - site))
            v = vertices[CORNER_INDEX[corner]]
            if pinch_state(False, float(np.linalg.norm(v - site)), opening):
                eq = ids[corner]
                body = m.eq_obj2id[eq]
                R = d.xmat[body].reshape(3, 3)
                m.eq_data[eq, 3:6] = R.T @ (v - d.xpos[body])  # held where it is: no jump
                d.eq_active[eq] = 1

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


class FoldExpert(Expert):
    """Both hands: pinch a near corner each (fingers across its diagonal, pressed onto the
    table), swing it over the middle row on a half ellipse to just past its far corner and a
    little above the cloth, let go there, rise."""

    def attention_points(self):
        c = corners(self.view.scene.flex_vertices("cloth"))
        return {"near": (c["near left"] + c["near right"]) / 2, "far": (c["far left"] + c["far right"]) / 2}

    def plan(self):
        scene = self.view.scene
        yaw = yaw_of(geometry.matrix_from_quat(self.view.spec.poses["cloth"][1]))
        R_cloth = rot_z(yaw)
        inward = {"left": R_cloth @ np.array([1.0, -1.0, 0.0]) / np.sqrt(2),
                  "right": R_cloth @ np.array([1.0, 1.0, 0.0]) / np.sqrt(2)}
        outward = {"left": R_cloth[:, 1], "right": -R_cloth[:, 1]}
        # R_DOWN closes along world y; turned by a, along (-sin a, cos a): across the diagonal
        grip_R = {"left": rot_z(yaw - GRIP_TURN) @ R_DOWN, "right": rot_z(yaw + GRIP_TURN) @ R_DOWN}
        swing: dict[str, tuple[np.ndarray, float]] = {}  # arm -> (pinch point, radius about the middle row)

        def pinch(height: float, opening: float):
            def targets():
                c = corners(scene.flex_vertices("cloth"))
                out = {}
                for arm in ("left", "right"):
                    p = c[f"near {arm}"] + INSET * inward[arm] + self.jitter(0.001) * np.array([1.0, 1.0, 0.0])
                    p[2] = self.table_top + 0.008 + height  # the pinch edges on the table
                    out[arm] = (p, grip_R[arm], opening)
                return out
            return targets

        def mark():
            """Where each hand pinched, and its distance to the fold line (the middle row)."""
            vertices = scene.flex_vertices("cloth")
            middle = vertices[[grid_index(GRID // 2, iy) for iy in range(GRID)]].mean(0)
            axis = R_cloth[:, 0]
            for arm in ("left", "right"):
                p = self.command[arm][0]
                swing[arm] = (p.copy(), float(np.dot(middle - p, axis)))
            return self.stay()()

        def arc(theta: float):
            def targets():
                out = {}
                for arm in ("left", "right"):
                    p0, r = swing[arm]
                    along = R_cloth[:, 0] * (r * (1 - np.cos(theta)) + OVERSHOOT * theta / np.pi)
                    along = along + outward[arm] * SPREAD * min(1.0, 4 * theta / np.pi)
                    up = ARC_HEIGHT * r * np.sin(theta) + RELEASE_HEIGHT * theta / np.pi
                    out[arm] = (p0 + along + np.array([0.0, 0.0, up]), grip_R[arm],
                                self.command[arm][2])
                return out
            return targets

        arcs = [Phase(f"fold {k}", STEPS_PER_WAYPOINT, "far", arc(np.pi * k / ARC_STEPS), local=True)
                for k in range(1, ARC_STEPS + 1)]
        return [
            Phase("approach", self.duration(14), "near", pinch(0.08, 0.7)),
            Phase("descend", self.duration(7), "near", pinch(0.0, 0.7), local=True),
            Phase("pinch", 5, "near", pinch(0.0, 0.0), local=True),
            Phase("hold", 2, "near", mark, local=True),
            *arcs,
            Phase("lay down", 3, "far", self.stay(), local=True),
            Phase("release", RELEASE_STEPS, "far", self.stay(("left", "right"), 1.0), local=True),
            Phase("clear", CLEAR_STEPS, "far", self.let_go_and_rise(0.02), local=True),
            Phase("retreat", self.duration(5), "far", self.let_go_and_rise(0.06)),
        ]

