"""Distractor objects (RoboTwin 2.0's clutter axis): small objects of the training catalogue
lying on the table away from the task's own objects, so the gaze has to find the right one.

Drawn after the task's own sample from the same seeded stream, so an episode with clutter
has the same task layout, objects and instruction as the one without: the two pair.
They are kept in the episode's spec (`extra["clutter"]`), hence in its metadata.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from daa.sim.objects import ObjectChoice, build_small_object, sample_small_object
from daa.sim.scene import table_top
from daa.sim.tasks.common import object_quat

DISTRACTORS = {"none": 0, "some": 3}
"""How many distractor objects each clutter level puts on the table."""
AREA_X, AREA_Y = (-0.16, 0.14), (-0.32, 0.32)
"""Where distractors may lie (m): the table in front of both arms."""
CLEARANCE = 0.10
"""Least distance (m, in the table plane) from a task object, a target or another distractor."""


def sample_clutter(rng: np.random.Generator, level: str, taken: list[np.ndarray]) -> list[dict]:
    """`DISTRACTORS[level]` distractors ({object, position, yaw}, JSON-serialisable), each at
    least CLEARANCE from the points in `taken` and from each other; fewer if no room is found."""
    out: list[dict] = []
    points = [np.asarray(p, float)[:2] for p in taken]
    for _ in range(DISTRACTORS[level]):
        obj = sample_small_object(rng, "train")
        for _attempt in range(100):
            xy = np.array([rng.uniform(*AREA_X), rng.uniform(*AREA_Y)])
            if all(np.linalg.norm(xy - p) >= CLEARANCE for p in points):
                break
        else:
            continue
        points.append(xy)
        out.append({"object": obj.to_dict(), "position": [float(xy[0]), float(xy[1])],
                    "yaw": float(rng.uniform(-np.pi / 4, np.pi / 4))})
    return out


def _choice(d: dict) -> ObjectChoice:
    return ObjectChoice(d["shape"], d["colour"], tuple(d["size"]), d["size_word"])


def clutter_objects(spec: Any) -> dict[str, Any]:
    """The robosuite models of the spec's distractors, by object name (`clutter0`, ...)."""
    return {f"clutter{i}": build_small_object(_choice(d["object"]), f"clutter{i}")
            for i, d in enumerate(spec.extra.get("clutter", []))}


def clutter_poses(spec: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Start (position, quaternion w-x-y-z) of the spec's distractors, by object name."""
    poses = {}
    for i, d in enumerate(spec.extra.get("clutter", [])):
        obj = _choice(d["object"])
        pos = np.array([*d["position"], table_top(spec.variation) + obj.half_height + 0.001])
        poses[f"clutter{i}"] = (pos, object_quat(obj, d["yaw"]))
    return poses


class WithClutter:
    """A task group as the scene sees it (`daa.sim.scene.SceneTask`), its scenes also holding
    the episode's distractors; success stays the task's own."""

    def __init__(self, task: Any):
        self.task = task

    def build_objects(self, spec: Any) -> dict[str, Any]:
        return {**self.task.build_objects(spec), **clutter_objects(spec)}

    def initial_poses(self, spec: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {**self.task.initial_poses(spec), **clutter_poses(spec)}

    def edit_model(self, root: Any, spec: Any) -> None:
        self.task.edit_model(root, spec)

    def control(self, scene: Any) -> None:
        self.task.control(scene)

    def success(self, scene: Any) -> bool:
        return self.task.success(scene)
