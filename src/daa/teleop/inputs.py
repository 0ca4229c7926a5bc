"""The operator's input and how it moves the arms' absolute targets, as pure functions.

The page turns keys, gamepad sticks and buttons into one `OperatorInput`: per arm a
velocity command in [-1, 1] for each world axis (x away from the head camera, y to the
image's left, z up) and an angular rate about each world axis, plus gripper toggles.
Each control step `integrate` moves the *commanded* pose by that velocity, so what the
arm is sent, and what is recorded as `action`, is an absolute target (the dataset's
action layout), never a delta the arm may lag behind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from daa import geometry
from daa.data.schema import ARM_OFFSET, ARMS, GRIPPER, STATE_DIM
from daa.errors import ConfigError, DaaError

Pose = tuple[np.ndarray, np.ndarray, float]
"""Position (3,) in world metres, rotation (3, 3), gripper opening in [0, 1]."""

DEVICES = ("keyboard", "gamepad", "none")
"""Input devices a page may report (`none`: nobody at the keys, as with `--assist expert`)."""


class InputError(DaaError):
    """A malformed input message from the page (answered with an error, never fatal)."""


@dataclass(frozen=True)
class ArmInput:
    """One arm's velocity command, each component in [-1, 1] of the full speed."""

    move: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Linear velocity along world x (away from the camera), y (image left), z (up)."""
    rotate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Angular velocity about world x, y and z (right-handed)."""


@dataclass(frozen=True)
class OperatorInput:
    """What the operator asks for at one instant."""

    arms: dict[str, ArmInput] = field(default_factory=dict)
    """Velocity commands by arm (`left`, `right`); an arm not named holds its target."""
    toggle: tuple[str, ...] = ()
    """Arms whose gripper should switch between open and closed (a key or button press)."""
    fine: bool = False
    """Slow, precise motion (`TeleopSpeeds.fine`)."""
    device: str = "keyboard"
    """The device the input came from (one of `DEVICES`), recorded with the episode."""
    seq: int = 0
    """The page's sequence number of this input, echoed with each frame (latency)."""


@dataclass(frozen=True)
class TeleopSpeeds:
    """How fast a full deflection moves the commanded pose."""

    linear: float = 0.15
    """Metres per second at full deflection (15 mm per 10 Hz step)."""
    angular: float = 0.8
    """Radians per second at full deflection."""
    gripper: float = 2.5
    """Gripper opening per second while it moves to its toggled goal (0.4 s closed to open)."""
    fine: float = 0.25
    """Speed factor of fine mode."""
    workspace_low: tuple[float, float, float] = (-0.55, -0.75, 0.74)
    """Lower corner (world m) of the box the commanded positions are kept in."""
    workspace_high: tuple[float, float, float] = (0.45, 0.75, 1.40)
    """Upper corner (world m) of that box."""

    def __post_init__(self):
        for name in ("linear", "angular", "gripper", "fine"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"teleop speed {name} must be positive, got {getattr(self, name)}")
        if not np.all(np.less(self.workspace_low, self.workspace_high)):
            raise ConfigError(f"teleop workspace_low {self.workspace_low} must be below "
                              f"workspace_high {self.workspace_high}")


def _vector(value, what: str) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise InputError(f"{what} must be a list of 3 numbers, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"{what} must hold finite numbers, got {value!r}")
        out.append(float(min(1.0, max(-1.0, v))))
    return tuple(out)


def parse_input(message: dict) -> OperatorInput:
    """The `OperatorInput` of a page's `{"type": "input", ...}` message; InputError names
    the field at fault."""
    arms = message.get("arms", {})
    if not isinstance(arms, dict) or not set(arms) <= set(ARMS):
        raise InputError(f"input arms must map {' or '.join(ARMS)} to a command, got {arms!r}")
    parsed = {}
    for arm, cmd in arms.items():
        if not isinstance(cmd, dict):
            raise InputError(f"input for the {arm} arm must be an object, got {cmd!r}")
        parsed[arm] = ArmInput(_vector(cmd.get("move", (0, 0, 0)), f"{arm} move"),
                               _vector(cmd.get("rotate", (0, 0, 0)), f"{arm} rotate"))
    toggle = message.get("toggle", [])
    if not isinstance(toggle, list) or not set(toggle) <= set(ARMS):
        raise InputError(f"input toggle must list arms among {', '.join(ARMS)}, got {toggle!r}")
    device = message.get("device", "keyboard")
    if device not in DEVICES:
        raise InputError(f"input device must be one of {', '.join(DEVICES)}, got {device!r}")
    seq = message.get("seq", 0)
    if isinstance(seq, bool) or not isinstance(seq, int):
        raise InputError(f"input seq must be an integer, got {seq!r}")
    return OperatorInput(parsed, tuple(toggle), bool(message.get("fine", False)), device, seq)


def pose_from_state(state: np.ndarray) -> dict[str, Pose]:
    """Each arm's pose in a 20-D state (the command an episode starts from)."""
    state = np.asarray(state, np.float64)
    out = {}
    for arm in ARMS:
        o = ARM_OFFSET[arm]
        out[arm] = (state[o : o + 3].copy(), geometry.matrix_from_rot6d(state[o + 3 : o + 9]),
                    float(state[o + GRIPPER]))
    return out


def action_from_pose(command: dict[str, Pose]) -> np.ndarray:
    """The 20-D absolute target (the dataset's `action`) of both arms' commanded poses."""
    action = np.zeros(STATE_DIM, np.float32)
    for arm in ARMS:
        p, R, g = command[arm]
        o = ARM_OFFSET[arm]
        action[o : o + 3] = p
        action[o + 3 : o + 9] = geometry.rot6d_from_matrix(R)
        action[o + GRIPPER] = g
    return action


def integrate(command: dict[str, Pose], goals: dict[str, float], operator: OperatorInput,
              dt: float, speeds: TeleopSpeeds) -> dict[str, Pose]:
    """The commanded poses one control period `dt` (s) later.

    Positions move by the arm's velocity (clamped to the workspace box), rotations turn
    about world axes (R' = exp(w dt) R), and each gripper moves towards its goal in
    `goals` (0 closed, 1 open) at `speeds.gripper`.
    """
    scale = speeds.fine if operator.fine else 1.0
    low, high = np.asarray(speeds.workspace_low), np.asarray(speeds.workspace_high)
    out = {}
    for arm in ARMS:
        p, R, g = command[arm]
        cmd = operator.arms.get(arm)
        if cmd is not None:
            p = np.clip(p + np.asarray(cmd.move) * speeds.linear * scale * dt, low, high)
            R = geometry.matrix_from_rotvec(np.asarray(cmd.rotate) * speeds.angular * scale * dt) @ R
        step = speeds.gripper * dt
        g = float(min(max(goals[arm], g - step), g + step))
        out[arm] = (p, R, g)
    return out


def toggled(goals: dict[str, float], arms: tuple[str, ...]) -> dict[str, float]:
    """Gripper goals after toggling `arms`: open (1) becomes closed (0) and back."""
    return {arm: (0.0 if g >= 0.5 else 1.0) if arm in arms else g for arm, g in goals.items()}
