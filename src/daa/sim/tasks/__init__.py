"""Task groups, one module each (same outline), registered by name."""

from __future__ import annotations

from daa.errors import UnknownNameError
from daa.sim.tasks.base import EpisodeSpec, TaskGroup
from daa.sim.tasks.bottle import Bottle
from daa.sim.tasks.grasp import Grasp
from daa.sim.tasks.move_bowl import MoveBowl
from daa.sim.tasks.place import Place

GROUPS: dict[str, type[TaskGroup]] = {cls.name: cls for cls in (Grasp, Place, Bottle, MoveBowl)}


def get_task(name: str) -> TaskGroup:
    """The task group called `name`; UnknownNameError lists the valid ones."""
    if name not in GROUPS:
        raise UnknownNameError("task", name, GROUPS)
    return GROUPS[name]()


__all__ = ["GROUPS", "EpisodeSpec", "TaskGroup", "get_task"]
