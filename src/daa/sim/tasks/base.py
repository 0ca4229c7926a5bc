"""What every task group provides, and the episode spec it samples.

A task group module has the same outline as its neighbours: the objects and their
placement ranges (`sample`, `build_objects`, `initial_poses`), the language templates
(`sample` writes the instruction), the success check (`success`) and the scripted
expert (`make_expert`). Copy a neighbour to add a group.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from daa.sim.scene import GRIPPER_NAME
from daa.sim.variations import Variation

if TYPE_CHECKING:
    from daa.sim.env import DaaEnv
    from daa.sim.experts import Expert
    from daa.sim.scene import TabletopScene

ARM_PHRASES = {
    "left": ("left black gripper", "left gripper", "black gripper", "left arm"),
    "right": ("right white gripper", "right gripper", "white gripper", "right arm"),
}


@dataclass
class EpisodeSpec:
    """Everything an episode's scene is built from; sampled from the seed alone."""

    task: str
    """Task name (the group's name)."""
    instruction: str
    """The language instruction of the episode."""
    variation: Variation
    """The objects, light and tablecloth the episode is built with."""
    arm: str | None = None
    """The arm that acts (`left` / `right`), or None when both do."""
    objects: dict[str, Any] = field(default_factory=dict)
    """Object name -> what it is (an ObjectChoice or a fixture description)."""
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Object name -> initial (position, quaternion w-x-y-z)."""
    extra: dict = field(default_factory=dict)
    """Task-specific values the expert and success check need (JSON-serialisable)."""


class TaskGroup:
    """Base of the task groups; subclasses override every method below."""

    name: str = ""
    description: str = ""

    def sample(self, rng: np.random.Generator, variation: Variation) -> EpisodeSpec:
        raise NotImplementedError

    def build_objects(self, spec: EpisodeSpec) -> dict[str, Any]:
        raise NotImplementedError

    def initial_poses(self, spec: EpisodeSpec) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return spec.poses

    def success(self, scene: TabletopScene) -> bool:
        raise NotImplementedError

    def make_expert(self, env: DaaEnv, rng: np.random.Generator) -> Expert:
        raise NotImplementedError

    def instructions(self) -> set[str]:
        """Every instruction this group can produce (for counting; may be large)."""
        raise NotImplementedError


def arm_phrase(rng: np.random.Generator, arm: str) -> str:
    """How an instruction names an arm: by side, by colour or both."""
    return str(rng.choice(ARM_PHRASES[arm]))


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by `yaw` about the world z axis."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def gripper_name(arm: str) -> str:
    return GRIPPER_NAME[arm]
