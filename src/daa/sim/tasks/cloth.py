"""What the cloth groups (fold's handkerchief, the t-shirt) share: a MuJoCo flex lying on
the table, pinched by an equality while closed fingers hold one of its vertices, and
folded in half by both hands at once, each swinging a near corner over the middle row.

A pinch is an equality, not friction: when the fingers close with a vertex between them,
`update_pinches` ties the vertex to the hand until they open (SoftGym's pickers attach
likewise; a contact-only pinch let a coarse cloth slip out and needed a 9 × 9 grid, 2.5×
the solver's cost). Cloth physics runs on robosuite's solver (Newton, elliptic cones): CG
went unstable with the pinch.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable

import mujoco
import numpy as np

from daa import geometry
from daa.sim.experts import Expert, Phase
from daa.sim.scene import R_DOWN, ROBOT_FOR_ARM
from daa.sim.tasks.common import rot_z, yaw_of

RADIUS = 0.004
"""Half a cloth's thickness (m): the radius of its vertices and elements in collisions."""
FRICTION = 1.2
"""Sliding friction of a cloth (the larger of two touching surfaces' counts): at 1.5 the
handkerchief's laid layer sprang back 2-3 cm towards the fold line as the fingers opened."""
SELFCOLLIDE = "auto"
"""A cloth's self-collision (MuJoCo flex `selfcollide`): without it the layers pass
through each other and the handkerchief's fold line slid 5.6 cm during the swing."""
PINCH_REACH = 0.02
"""A vertex is pinched when the fingers have closed (below `PINCH_CLOSED`) with it this
close (m) to the grip site, the point between the fingertips."""
PINCH_CLOSED, PINCH_OPEN = 0.5, 0.7
"""Measured gripper openings at which a pinch takes hold and lets go (hysteresis)."""


def add_physics(flex: ET.Element, bending: tuple[float, float] | None = None) -> ET.Element:
    """A flexcomp element with a cloth's physics: edges that keep their length, contacts
    with friction and self-collision, and, given `bending` (Young's modulus in Pa, thickness
    in m), a resistance to bending (MuJoCo flex `elasticity`, `elastic2d="bend"`)."""
    ET.SubElement(flex, "edge", equality="true", damping="0.001")
    if bending is not None:
        young, thickness = bending
        ET.SubElement(flex, "elasticity", young=f"{young:g}", poisson="0", thickness=f"{thickness:g}",
                      elastic2d="bend")
    ET.SubElement(flex, "contact", condim="3", solref="0.003 1", selfcollide=SELFCOLLIDE,
                  friction=f"{FRICTION:g} 0.005 0.0001")
    return flex


def pinch_equality(arm: str, flex: str, vertex: int) -> str:
    """Name of the (inactive until pinched) equality that ties a vertex to an arm's hand."""
    return f"pinch {arm} {flex} {vertex}"


def pinch_elements(flex: str, vertices: Iterable[int]) -> list[ET.Element]:
    """One inactive `connect` per arm and pinchable vertex: the vertex's body (flexcomp
    names it `{flex}_{index}`) to the hand (the gripper's eef body, which holds the grip
    site)."""
    return [ET.Element("connect", name=pinch_equality(arm, flex, v), body1=f"{flex}_{v}",
                       body2=f"gripper{robot}_right_eef", anchor="0 0 0", active="false", solref="0.01 1")
            for arm, robot in ROBOT_FOR_ARM.items() for v in vertices]


def add_pinches(root: ET.Element, flex: str, vertices: Iterable[int]) -> None:
    """Append the pinch equalities of `vertices` to the MJCF `root`."""
    equality = root.find("equality")
    if equality is None:
        equality = ET.SubElement(root, "equality")
    equality.extend(pinch_elements(flex, vertices))


def pinch_state(held: bool, distance: float, opening: float) -> bool:
    """Whether a vertex is held after this step: it takes hold when the fingers have closed
    with the vertex between them, and lets go only when they open again."""
    if held:
        return opening <= PINCH_OPEN
    return opening < PINCH_CLOSED and distance < PINCH_REACH


def update_pinches(scene, flex: str, vertices: tuple[int, ...]) -> None:
    """One step of the pinch: a pinchable vertex between closed fingers follows the hand
    until they open. A hand holds one vertex at most: the one nearest its grip site."""
    m, d = scene.mj_model, scene.mj_data
    positions = scene.flex_vertices(flex)
    for arm in ROBOT_FOR_ARM:
        site, _ = scene.eef_pose(arm)
        opening = scene.gripper_opening(arm)
        ids = {v: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, pinch_equality(arm, flex, v)) for v in vertices}
        held = [v for v, i in ids.items() if d.eq_active[i]]
        if held:
            if not pinch_state(True, 0.0, opening):
                d.eq_active[ids[held[0]]] = 0
            continue
        nearest = min(vertices, key=lambda v: np.linalg.norm(positions[v] - site))
        if pinch_state(False, float(np.linalg.norm(positions[nearest] - site)), opening):
            eq = ids[nearest]
            body = m.eq_obj2id[eq]
            R = d.xmat[body].reshape(3, 3)
            m.eq_data[eq, 3:6] = R.T @ (positions[nearest] - d.xpos[body])  # held where it is: no jump
            d.eq_active[eq] = 1


class SwingFoldExpert(Expert):
    """Both hands at once fold a cloth in half, near edge onto far edge: each pinches a
    near corner (fingers across its diagonal, pressed onto the table), swings it over the
    middle row on a half ellipse to just past its mirror and a little above the cloth,
    lets go there, and both rise.

    A group names its flex and the spec pose it lies at (`flex`, `pose`), its near corners
    and middle row (`near_corners`, `middle_row`: vertex indices) and its attention points
    (`near`, `middle`: the fold line, `far`), and may reshape the swing below."""

    flex: str
    """The cloth's MuJoCo flex name."""
    pose: str
    """The key of the cloth's start pose in the episode spec (its yaw is the cloth's frame)."""
    inset: float = 0.005
    """The pinch's centre lies this far (m) in from a corner along its diagonal; the fingers
    close across the diagonal, one on each side of the corner, and bunch it between the pads."""
    grip_turn: float = np.pi / 4
    """The fingers' closing axis, turned this far (rad) from the near edge (mirrored per hand;
    pi / 4: across the corner's diagonal)."""
    arc_height: float = 0.7
    """The swing's height as a fraction of its radius (1: a half circle)."""
    overshoot: float = 0.04
    """How far (m) past the pinch point's mirror the swing ends."""
    spread: float = 0.0
    """How far (m) each hand moves outward along the near edge over the swing's first quarter."""
    release_height: float = 0.012
    """The swing ends this far (m) above the pinch height: the fingers open above the layer
    beneath the laid one."""
    pinch_height: float = 0.008
    """Height (m) of the grip site above the table top while pinching."""
    arc_steps, steps_per_waypoint = 8, 4
    """Waypoints of the swing and control steps to each."""
    release_steps, clear_steps = 3, 1
    """Control steps the opened fingers wait before rising, and the steps of their first 2 cm."""
    pinch_attend, fold_attend = "near", "far"
    """The attention points looked at while pinching and while folding."""
    swing_attend: str | None = "middle"
    """The attention point looked at over the swing's first half (None: `fold_attend`):
    the fold line, where both held corners stay in the fovea; looking at the far edge as
    the swing began left them out of it for 4-7 frames, labelled global while the cloth was
    held (docs/simulator.md)."""

    def near_corners(self) -> dict[str, int]:
        """The vertex each hand pinches: the near edge's corner on its side."""
        raise NotImplementedError

    def middle_row(self) -> list[int]:
        """The vertices of the fold line."""
        raise NotImplementedError

    def frame(self) -> np.ndarray:
        """The cloth's rotation as it was laid: x from the near edge to the far one."""
        return rot_z(yaw_of(geometry.matrix_from_quat(self.view.spec.poses[self.pose][1])))

    def pinch_points(self) -> dict[str, np.ndarray]:
        """Each hand's pinch centre now: its corner, a little in along the diagonal."""
        R = self.frame()
        inward = {"left": R @ np.array([1.0, -1.0, 0.0]) / np.sqrt(2), "right": R @ np.array([1.0, 1.0, 0.0]) / np.sqrt(2)}
        v = self.view.scene.flex_vertices(self.flex)
        return {arm: v[i] + self.inset * inward[arm] + self.jitter(0.001) * np.array([1.0, 1.0, 0.0])
                for arm, i in self.near_corners().items()}

    def grips(self) -> dict[str, np.ndarray]:
        # R_DOWN closes along world y; turned by a, along (-sin a, cos a): across the diagonal
        yaw = yaw_of(self.frame())
        return {"left": rot_z(yaw - self.grip_turn) @ R_DOWN, "right": rot_z(yaw + self.grip_turn) @ R_DOWN}

    def fold_line(self) -> np.ndarray:
        """The middle of the fold line now."""
        return self.view.scene.flex_vertices(self.flex)[self.middle_row()].mean(0)

    def plan(self) -> list[Phase]:
        R = self.frame()
        grips, axis, spreads = self.grips(), R[:, 0], {"left": R[:, 1], "right": -R[:, 1]}
        swing: dict[str, tuple[np.ndarray, float]] = {}  # arm -> (pinch point, radius about its fold line)

        def pinch(height: float, opening: float):
            def targets():
                out = {}
                for arm, p in self.pinch_points().items():
                    p = p.copy()
                    p[2] = self.table_top + self.pinch_height + height  # the pinch edges on the table
                    out[arm] = (p, grips[arm], opening)
                return out
            return targets

        def mark():
            """Where each hand pinched, and its distance to the fold line."""
            line = self.fold_line()
            for arm in ("left", "right"):
                p = self.command[arm][0]
                swing[arm] = (p.copy(), float(np.dot(line - p, axis)))
            return self.stay()()

        def arc(theta: float):
            def targets():
                out = {}
                for arm in ("left", "right"):
                    p0, r = swing[arm]
                    along = axis * (r * (1 - np.cos(theta)) + self.overshoot * theta / np.pi)
                    along = along + spreads[arm] * self.spread * min(1.0, 4 * theta / np.pi)
                    up = self.arc_height * r * np.sin(theta) + self.release_height * theta / np.pi
                    out[arm] = (p0 + along + np.array([0.0, 0.0, up]), grips[arm], self.command[arm][2])
                return out
            return targets

        near, far = self.pinch_attend, self.fold_attend
        first_half = self.swing_attend or far
        arcs = [Phase(f"fold {k}", self.steps_per_waypoint, first_half if 2 * k <= self.arc_steps else far,
                      arc(np.pi * k / self.arc_steps), local=True)
                for k in range(1, self.arc_steps + 1)]
        return [
            Phase("approach", self.duration(14), near, pinch(0.08, 0.7)),
            Phase("descend", self.duration(7), near, pinch(0.0, 0.7), local=True),
            Phase("pinch", 5, near, pinch(0.0, 0.0), local=True),
            Phase("hold", 2, near, mark, local=True),
            *arcs,
            Phase("lay down", 3, far, self.stay(), local=True),
            Phase("release", self.release_steps, far, self.stay(("left", "right"), 1.0), local=True),
            Phase("clear", self.clear_steps, far, self.let_go_and_rise(0.02), local=True),
            Phase("retreat", self.duration(5), far, self.let_go_and_rise(0.06)),
        ]
