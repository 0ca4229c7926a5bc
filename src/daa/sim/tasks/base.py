"""What every task group provides, and the episode spec it samples.

A task group module has the same outline as its neighbours: placement ranges and
language templates, then the group: the objects and their placement (`sample`,
`build_objects`, `initial_poses`; `sample` also writes the instruction), the success
check (`success`) and the scripted expert (`make_expert`), then the expert itself. Copy
a neighbour to add a group.

What groups do alike has one home: the draws and the placement and grasp geometry in
`tasks.common`, a body held still while the other arm works on it in `tasks.holding`,
the phases of a grasp in `daa.sim.experts.Expert`, and here the arms' phrases and the
instructions' products (`every_instruction`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from daa.data.schema import StereoCalibration
from daa.sim.camera import StereoRig
from daa.sim.config import SimConfig
from daa.sim.scene import GRIPPER_NAME, TabletopScene
from daa.sim.variations import Variation

Pose = tuple[np.ndarray, np.ndarray]
"""(position (3,), rotation matrix (3, 3)) in the world frame."""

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


class SceneReadings(Protocol):
    """The live measurements of the scene an expert may read (`TabletopScene` has them)."""

    def body_pose(self, name: str) -> Pose:
        """A task object's root body pose now, by object name."""
        ...

    def eef_pose(self, arm: str) -> Pose:
        """An arm's grip-site pose now (`left` / `right`)."""
        ...

    def gripper_opening(self, arm: str) -> float:
        """The measured gripper opening in [0, 1]."""
        ...

    def fingertip_height(self, arm: str) -> float:
        """World height of the lowest point of the arm's pinch edges."""
        ...

    def is_grasping(self, arm: str, name: str, pads_only: bool = True) -> bool:
        """Whether the object touches both fingers of the arm's gripper."""
        ...

    def site_position(self, name: str, site: str) -> np.ndarray:
        """World position of one of a task object's named sites (e.g. a handle)."""
        ...

    def joint_anchor(self, joint: str) -> np.ndarray:
        """World position of a robot joint's anchor, by MuJoCo joint name."""
        ...

    def geom_position(self, geom: str) -> np.ndarray:
        """World position of a task object's geom, by MuJoCo geom name."""
        ...

    def joint_position(self, joint: str) -> float:
        """Position of a hinge or slide joint (rad or m), by MuJoCo joint name."""
        ...

    def flex_vertices(self, flex: str) -> np.ndarray:
        """World positions (n, 3) of a flex's vertices (a cloth), by MuJoCo flex name."""
        ...


@dataclass(frozen=True)
class SceneView:
    """What a scripted expert may use of the environment, and all of it: the episode it
    plays, the scene's live readings, the arms' state, the cameras' projection and the
    simulator's settings. The readings and `state` come from the running simulation, so
    the view stays current as the episode runs (`DaaEnv.scene_view`); the expert never
    holds the gym env."""

    spec: EpisodeSpec
    """The episode's spec: objects, start poses, the acting arm, task-specific draws."""
    scene: SceneReadings
    """Poses, grasp contacts and gripper openings now."""
    state: Callable[[], np.ndarray]
    """The 20-D state of both arms now (schema layout)."""
    project: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    """World points [..., 3] -> (left, right) normalised image coordinates [..., 2]."""
    calibration: StereoCalibration
    """The stereo head camera."""
    config: SimConfig
    """The simulator's options (image size, fovea window of the labels, ...)."""


class ScriptedExpert(Protocol):
    """What an episode's users ask of its expert (`daa.sim.experts.Expert` is one)."""

    def act(self, obs: dict | None = None) -> tuple[np.ndarray, np.ndarray, int]:
        """(action (20,), gaze (4,), dual-action label) of the next step."""
        ...


class TaskGroup:
    """Base of the task groups; subclasses override every method below."""

    name: str = ""
    description: str = ""
    rig: StereoRig = StereoRig()
    """The head camera over this group's scene (a dataset holds one camera)."""
    robot_type: str = "dual_ur5e"
    """The robot of this group's scene, as datasets record it (LeRobot's `robot_type`)."""
    varies: bool = True
    """Whether the scene takes the variations (lighting, tablecloth, objects, ...)."""

    def make_env(self, config: SimConfig):
        """The gymnasium environment of this group (`daa.sim.make`): the robosuite tabletop."""
        from daa.sim.env import DaaEnv  # robosuite and OpenGL only load when an env is made

        return DaaEnv(self, config)

    def sample(self, rng: np.random.Generator, variation: Variation) -> EpisodeSpec:
        raise NotImplementedError

    def build_objects(self, spec: EpisodeSpec) -> dict[str, Any]:
        raise NotImplementedError

    def initial_poses(self, spec: EpisodeSpec) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return spec.poses

    def edit_model(self, root, spec: EpisodeSpec) -> None:
        """Add to the compiled scene's MJCF what is not a robosuite object (e.g. a flex)."""

    def control(self, scene: TabletopScene) -> None:
        """Called once per control step before its physics: what the task's own mechanics
        decide from the scene's state (a cloth's pinch); nothing for rigid groups."""

    def occupied(self, spec: EpisodeSpec) -> list[np.ndarray]:
        """Points (world) a distractor must keep clear of: the objects' start positions."""
        return [pos for pos, _ in spec.poses.values()]

    def success(self, scene: TabletopScene) -> bool:
        raise NotImplementedError

    def make_expert(self, view: SceneView, rng: np.random.Generator) -> ScriptedExpert:
        raise NotImplementedError

    def instructions(self) -> set[str]:
        """Every instruction this group can produce (for counting; may be large)."""
        raise NotImplementedError


SIDE = {"left": 1.0, "right": -1.0}
"""Sign of world y on each arm's side of the table."""
OTHER_ARM = {"left": "right", "right": "left"}


ALL_ARM_PHRASES = tuple(p for side in ARM_PHRASES.values() for p in side)
"""Every phrase that names one arm, either side."""


def arm_phrase_pairs() -> list[tuple[str, str]]:
    """Every (first arm's phrase, other arm's phrase) of two-arm instructions, both ways."""
    return [(a, b) for side in ARM_PHRASES for a in ARM_PHRASES[side] for b in ARM_PHRASES[OTHER_ARM[side]]]


def arm_phrase(rng: np.random.Generator, arm: str) -> str:
    """How an instruction names an arm: by side, by colour or both."""
    return str(rng.choice(ARM_PHRASES[arm]))


def every_instruction(templates: Sequence[str], arms: str | tuple[str, str] | None = None,
                      **slots: Iterable[str]) -> set[str]:
    """Every instruction `templates` make with each combination of one word per slot (a
    template leaves out slots it does not name). `arms` names the slot an arm phrase fills
    (any of `ALL_ARM_PHRASES`), or the two slots that name both arms, one phrase each
    (`arm_phrase_pairs`); None: no arm is named."""
    fills = [dict(zip(slots, words, strict=True)) for words in itertools.product(*slots.values())]
    if isinstance(arms, str):
        fills = [f | {arms: a} for f in fills for a in ALL_ARM_PHRASES]
    elif arms is not None:
        fills = [f | dict(zip(arms, pair, strict=True)) for f in fills for pair in arm_phrase_pairs()]
    return {t.format(**f) for t in templates for f in fills}


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by `yaw` about the world z axis."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def gripper_name(arm: str) -> str:
    return GRIPPER_NAME[arm]
