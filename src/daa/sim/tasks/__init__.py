"""Task groups, one module each (same outline), registered by name.

The registry names modules, not classes, so listing tasks (`daa --help`, argument
checks) does not import robosuite; `get_task` imports the group it returns.
"""

from __future__ import annotations

import importlib

from daa.errors import UnknownNameError

GROUPS: dict[str, str] = {
    "grasp": "daa.sim.tasks.grasp:Grasp",
    "place": "daa.sim.tasks.place:Place",
    "pick": "daa.sim.tasks.pick:Pick",
    "bottle": "daa.sim.tasks.bottle:Bottle",
    "move-bowl": "daa.sim.tasks.move_bowl:MoveBowl",
    "thread": "daa.sim.tasks.thread:Thread",
    "handover": "daa.sim.tasks.handover:Handover",
    "zipper": "daa.sim.tasks.zipper:Zipper",
    "peel": "daa.sim.tasks.peel:Peel",
    "fold": "daa.sim.tasks.fold:Fold",
    "lego": "daa.sim.tasks.lego:Lego",
    "t-shirt": "daa.sim.tasks.tshirt:TShirt",
    "aloha-transfer-cube": "daa.sim.aloha.tasks:TransferCube",
    "aloha-insertion": "daa.sim.aloha.tasks:Insertion",
}
"""Task group name -> `module:class` of its TaskGroup."""

BASE_GROUPS: tuple[str, ...] = ("grasp", "place", "pick", "bottle", "move-bowl", "thread")
"""The groups `daa demo`, `daa reference`, `daa experiment` and `daa eval` take when no
`--tasks` is given: the shipped reference policy was trained on these six, and their
figures stay comparable across releases. Groups added later are chosen by name."""


def get_task(name: str):
    """The task group called `name` (a TaskGroup); UnknownNameError lists the valid ones."""
    if name not in GROUPS:
        raise UnknownNameError("task", name, GROUPS)
    module, cls = GROUPS[name].split(":")
    return getattr(importlib.import_module(module), cls)()


__all__ = ["BASE_GROUPS", "GROUPS", "get_task"]
