"""What the task groups draw alike (the acting arm, colours, resting places) and their
placement and grasp geometry (pure functions), and the one MJCF helper they share
(`add_box`).

The draws take the episode's generator and consume it in a fixed order, so a group that
calls them in the same order samples the same episode from the same seed.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from daa.sim.objects import NOVEL_COLOURS, SMALL_SHAPES, TRAIN_COLOURS, ObjectChoice
from daa.sim.scene import R_DOWN
from daa.sim.variations import Variation

# Where each arm works: x (towards the table's far side) and y ranges on its side (m).
WORK_X = (-0.14, 0.08)
WORK_Y = {"left": (0.06, 0.30), "right": (-0.30, -0.06)}


def sample_arm(rng: np.random.Generator) -> str:
    """Either arm, evenly: the one that acts (or holds, or gives first)."""
    return str(rng.choice(("left", "right")))


def palette(variation: Variation) -> tuple[str, ...]:
    """The colours the episode's bodies take: the training ones, or the novel ones."""
    return TRAIN_COLOURS if variation.object_set == "train" else NOVEL_COLOURS


def two_colours(rng: np.random.Generator, colours: tuple[str, ...]) -> tuple[str, str]:
    """Two colours for two bodies (or a body and its part), distinct where `colours` has two."""
    first, second = (str(c) for c in rng.choice(colours, 2, replace=len(colours) < 2))
    return first, second


def other_colour(rng: np.random.Generator, colours: tuple[str, ...], taken: str) -> str:
    """A colour of `colours` but `taken`: a plate or base that stands out from what goes on it."""
    return str(rng.choice([c for c in colours if c != taken]))


def place_in(rng: np.random.Generator, x_range: tuple[float, float], y_range: tuple[float, float],
             half_height: float, table_z: float, clearance: float = 0.001) -> np.ndarray:
    """A resting position drawn in the x and y ranges for a body `half_height` tall (half)
    on the table top at `table_z`: `clearance` above it (a free body drops the last
    millimetre; a fixed one, 0, sits on it)."""
    return np.array([rng.uniform(*x_range), rng.uniform(*y_range), table_z + half_height + clearance])


def place_on_side(rng: np.random.Generator, arm: str, half_height: float, table_z: float,
                  x_range=WORK_X, y_range=None) -> np.ndarray:
    """A resting position on the table (top at height `table_z`) in front of `arm`."""
    return place_in(rng, x_range, y_range or WORK_Y[arm], half_height, table_z)


def place_apart(rng: np.random.Generator, x_range: tuple[float, float], y_range: tuple[float, float],
                z: float, away_from: np.ndarray, distance: float) -> np.ndarray:
    """A position (height `z`) in the ranges at least `distance` (m, in the table plane) from
    `away_from`, so the hand has to carry a body from one to the other; redrawn up to 100
    times, then the last draw."""
    for _ in range(100):
        pos = np.array([rng.uniform(*x_range), rng.uniform(*y_range), z])
        if np.linalg.norm(pos[:2] - away_from[:2]) >= distance:
            break
    return pos


def yaw_towards(rng: np.random.Generator, arm: str, spread: float) -> float:
    """Yaw of a body lying along its local y between the arms, drawn within `spread` (rad)
    of pointing its +y end to `arm` (the holder's end)."""
    return float(rng.uniform(-spread, spread)) + (0.0 if arm == "left" else np.pi)


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix by `angle` about the unit vector `axis` (Rodrigues)."""
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def wrap_yaw(yaw: float, period: float) -> float:
    """The yaw equivalent to `yaw` modulo `period` closest to zero."""
    return float((yaw + period / 2) % period - period / 2)


def yaw_of(R: np.ndarray) -> float:
    """Heading of a body's x axis in the world xy plane."""
    return float(np.arctan2(R[1, 0], R[0, 0]))


def object_quat(obj: ObjectChoice, yaw: float) -> np.ndarray:
    """Resting orientation (w, x, y, z): yawed; a capsule lies on its side."""
    qz = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    if SMALL_SHAPES[obj.shape][0] != "capsule":
        return qz
    qx = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])  # axis from z to -y
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qx
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def grasp_rotation(R_object: np.ndarray, obj: ObjectChoice) -> np.ndarray:
    """Top-down gripper rotation whose fingers close across the object's narrow side.

    With R = rot_z(yaw) @ R_DOWN the fingers close along rot_z(yaw) @ (0, 1, 0).
    """
    kind = SMALL_SHAPES[obj.shape][0]
    if kind in ("cylinder", "ball"):
        return R_DOWN  # round: any yaw works, keep the wrist where it is
    if kind == "capsule":
        axis = R_object[:, 2]  # lying capsule: close across its axis
        return rot_z(wrap_yaw(float(np.arctan2(axis[1], axis[0])), np.pi)) @ R_DOWN
    if obj.shape == "cube":
        return rot_z(wrap_yaw(yaw_of(R_object), np.pi / 2)) @ R_DOWN
    return close_across_x(R_object)  # bar


def close_across_x(R_object: np.ndarray) -> np.ndarray:
    """Top-down gripper rotation whose fingers close along the object's local x axis.

    Of the two wrist yaws that do it (pi apart), the one in [0, pi): continuous in the
    object's yaw over the sampled +-pi/4, as a demonstrator turns the wrist the same way
    for the same card. The yaw nearest the start (in [-pi/2, pi/2)) jumps by pi at an
    object yaw of 0, the middle of the sampled range: near-identical scenes were then
    demonstrated with opposite wrist turns, and a policy regressing the two learns their
    mean, the one yaw that closes along the card's long side (docs/simulator.md).
    """
    return rot_z(np.pi / 2 + wrap_yaw(yaw_of(R_object), np.pi)) @ R_DOWN


def slippery(obj, friction: float) -> None:
    """Give a robosuite object's collision geoms `friction` and priority 1, so that friction
    (not the larger of the two geoms') governs all their contacts, the table's included."""
    for geom in obj.get_obj().iter("geom"):
        if geom.get("group") == "0":
            geom.set("friction", f"{friction:g} 0.01 0.001")
            geom.set("priority", "1")


def end_grasp(pos: np.ndarray, R: np.ndarray, along: float, height: float,
              table_z: float) -> tuple[np.ndarray, np.ndarray]:
    """(grip-site position, rotation) that grasps a body lying along its local y `along`
    metres from its centre (pose `pos`, `R`), fingers across its local x, `height` above the
    grasp, on a table whose top is at `table_z`."""
    goal = pos + along * R[:, 1]
    goal[2] = grasp_height(pos[2], table_z) + height
    return goal, close_across_x(R)


def grasp_height(center_z: float, table_z: float) -> float:
    """Grip-site height that puts the finger pads (centred ~1 cm above the site) on an
    object centred at `center_z`, without the fingertips (~0.8 cm below, sweeping lower as
    they close) touching the table top at `table_z`."""
    return max(center_z - 0.004, table_z + 0.012)


def add_box(body: ET.Element, name: str, pos, size, rgba, **collision: str) -> None:
    """A box part added to a robosuite object's MJCF `body`: the collision geom `name`
    (group 0, with the `collision` attributes: density, friction, solref, ...) and its drawn
    twin `name_vis` (group 1, no contacts, no mass). `pos`, `size` (half extents) and
    `rgba` are number sequences."""
    pos, size, rgba = (" ".join(f"{v:g}" for v in xs) for xs in (pos, size, rgba))
    ET.SubElement(body, "geom", name=name, type="box", pos=pos, size=size, group="0", rgba=rgba, **collision)
    ET.SubElement(body, "geom", name=f"{name}_vis", type="box", pos=pos, size=size, group="1",
                  contype="0", conaffinity="0", mass="0", rgba=rgba)
