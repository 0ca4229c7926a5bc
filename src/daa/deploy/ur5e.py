"""A dual UR5e + Robotiq robot behind `RobotInterface`, on `ur-rtde`.

The controller's absolute targets (the dataset's world frame: the head camera
calibration's) become, per arm, a tool pose in that arm's base frame sent with RTDE's
`servoL` once per 10 Hz period, after `daa.deploy.safety.limit_target` (workspace box,
speed, acceleration, rotation rate); a watchdog stops both arms when commands go stale.
The robots' TCP must be set to the gripper's grip point, where the dataset's state is.

`ArmDriver` is the boundary to the hardware: `RTDEArm` talks to a real arm (ur-rtde's
control and receive interfaces, the Robotiq URCap's socket for the gripper), `DryRunArm`
logs each command it would send and reports the pose it was sent, so a dry run closes the
loop without an arm. **None of this has run on robot hardware**: the conversions, limits
and timing are tested here, the RTDE calls only as far as their arguments.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from daa import geometry
from daa.data.schema import (
    ARM_OFFSET,
    ARMS,
    GRIPPER,
    IMAGE_LEFT,
    IMAGE_RIGHT,
    STATE,
    STATE_DIM,
    StereoCalibration,
)
from daa.deploy.safety import ArmLimits, Watchdog, limit_target
from daa.errors import ConfigError

CONTROL_PERIOD_S = 0.1


# --- frames: pure conversions ------------------------------------------------------------------


def base_pose(world_from_base: np.ndarray, p_world: np.ndarray, R_world: np.ndarray) -> np.ndarray:
    """(6,) the UR pose [x, y, z, rx, ry, rz] (base frame, rotation vector) of a world pose."""
    base_from_world = geometry.invert_transform(np.asarray(world_from_base, np.float64))
    p = base_from_world[:3, :3] @ np.asarray(p_world, np.float64) + base_from_world[:3, 3]
    R = base_from_world[:3, :3] @ np.asarray(R_world, np.float64)
    return np.concatenate([p, geometry.rotvec_from_matrix(R)])


def world_pose(world_from_base: np.ndarray, pose6: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), rotation (3, 3)) in the world of a UR pose in its base frame."""
    T = np.asarray(world_from_base, np.float64)
    pose6 = np.asarray(pose6, np.float64)
    return T[:3, :3] @ pose6[:3] + T[:3, 3], T[:3, :3] @ geometry.matrix_from_rotvec(pose6[3:])


# --- the hardware boundary ---------------------------------------------------------------------


class ArmDriver(Protocol):
    """One arm and its gripper, as the backend uses them."""

    def tcp_pose(self) -> np.ndarray:
        """(6,) the tool's pose in the base frame, as RTDE reports it."""
        ...

    def servo(self, pose6: np.ndarray, period_s: float) -> None:
        """Track `pose6` (base frame) over the next `period_s` (RTDE servoL)."""
        ...

    def gripper(self) -> float:
        """Gripper opening in [0, 1] (1 open)."""
        ...

    def grip(self, opening: float) -> None:
        """Move the gripper towards `opening` in [0, 1]."""
        ...

    def stop(self) -> None:
        """Stop the arm now (RTDE servoStop)."""
        ...


class RobotiqSocket:
    """The Robotiq URCap's text protocol on the arm controller's port 63352."""

    def __init__(self, host: str, port: int = 63352, timeout_s: float = 2.0):
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        for command in ("SET ACT 1", "SET GTO 1", "SET SPE 255", "SET FOR 100"):
            self._ask(command)

    def _ask(self, command: str) -> str:
        self.sock.sendall(f"{command}\n".encode())
        return self.sock.recv(64).decode().strip()

    def position(self) -> int:
        """0 (open) to 255 (closed)."""
        reply = self._ask("GET POS")
        try:
            return int(reply.split()[-1])
        except (IndexError, ValueError) as e:
            raise ConfigError(f"the Robotiq gripper answered {reply!r} to GET POS") from e

    def move(self, position: int) -> None:
        self._ask(f"SET POS {int(np.clip(position, 0, 255))}")


def robotiq_position(opening: float) -> int:
    """The Robotiq position (0 open, 255 closed) of an opening in [0, 1] (1 open)."""
    return int(round((1.0 - float(np.clip(opening, 0.0, 1.0))) * 255))


class RTDEArm:
    """A real UR arm through ur-rtde (`pip install ur-rtde`) and its Robotiq gripper."""

    def __init__(self, host: str, lookahead_s: float = 0.1, gain: float = 300.0):
        try:
            import rtde_control
            import rtde_receive
        except ImportError as e:
            raise ConfigError("a real UR arm needs ur-rtde: pip install ur-rtde") from e
        self.control = rtde_control.RTDEControlInterface(host)
        self.receive = rtde_receive.RTDEReceiveInterface(host)
        self.hand = RobotiqSocket(host)
        self.lookahead_s, self.gain = lookahead_s, gain

    def tcp_pose(self) -> np.ndarray:
        return np.asarray(self.receive.getActualTCPPose(), np.float64)

    def servo(self, pose6: np.ndarray, period_s: float) -> None:
        # speed and acceleration are unused by servoL; the period, look-ahead and gain are
        self.control.servoL([float(v) for v in pose6], 0.0, 0.0, period_s, self.lookahead_s, self.gain)

    def gripper(self) -> float:
        return 1.0 - self.hand.position() / 255.0

    def grip(self, opening: float) -> None:
        self.hand.move(robotiq_position(opening))

    def stop(self) -> None:
        self.control.servoStop()


class DryRunArm:
    """Logs each command instead of sending it (one JSON line to `log`) and reports the
    pose and opening it was last sent, starting from `start_pose6`."""

    def __init__(self, name: str, start_pose6: np.ndarray, log=None):
        self.name, self.log = name, log
        self.pose6 = np.asarray(start_pose6, np.float64).copy()
        self.opening = 1.0
        self.commands: list[tuple[str, list[float]]] = []

    def _record(self, kind: str, values) -> None:
        values = [float(v) for v in np.atleast_1d(values)]
        self.commands.append((kind, values))
        if self.log is not None:
            self.log.write(json.dumps({"arm": self.name, "command": kind, "values": values}) + "\n")

    def tcp_pose(self) -> np.ndarray:
        return self.pose6.copy()

    def servo(self, pose6: np.ndarray, period_s: float) -> None:
        self._record("servoL", pose6)
        self.pose6 = np.asarray(pose6, np.float64).copy()

    def gripper(self) -> float:
        return self.opening

    def grip(self, opening: float) -> None:
        self._record("gripper", robotiq_position(opening))
        self.opening = float(np.clip(opening, 0.0, 1.0))

    def stop(self) -> None:
        self._record("servoStop", [])


# --- the robot ---------------------------------------------------------------------------------


@dataclass
class DualUR5eConfig:
    """A dual UR5e rig: where each arm's base is in the head camera's world, and its limits."""

    calibration: StereoCalibration
    """The stereo head camera's calibration; its world frame is the dataset's."""
    world_from_base: dict[str, np.ndarray]
    """Per arm (`left`, `right`): the 4x4 pose of its base in that world."""
    limits: dict[str, ArmLimits] = field(default_factory=lambda: {a: ArmLimits() for a in ARMS})
    """Per arm: what it may be asked (`daa.deploy.safety`)."""
    period_s: float = CONTROL_PERIOD_S
    """The control period the commands are paced at."""

    def __post_init__(self):
        for arm in ARMS:
            T = np.asarray(self.world_from_base.get(arm), np.float64)
            if T.shape != (4, 4):
                raise ConfigError(f"world_from_base of the {arm} arm must be a 4x4 transform")
            self.world_from_base[arm] = T


class DualUR5e:
    """Two arms and a side-by-side stereo camera as one `RobotInterface`."""

    def __init__(self, config: DualUR5eConfig, arms: dict[str, ArmDriver], camera, clock=time.monotonic,
                 sleep=time.sleep):
        self.config, self.arms, self.camera = config, arms, camera
        self.calibration = config.calibration
        self.clock, self.sleep = clock, sleep
        self._last: dict[str, tuple] = {}
        self._velocity = {arm: np.zeros(3) for arm in ARMS}
        self._deadline: float | None = None
        self.watchdog = Watchdog(min(lim.watchdog_s for lim in config.limits.values()), self.stop, clock)
        self._watching = False

    def observe(self) -> dict[str, np.ndarray]:
        left, right = self.camera.read()
        state = np.zeros(STATE_DIM, np.float32)
        for arm in ARMS:
            p, R, g = self._pose(arm)
            o = ARM_OFFSET[arm]
            state[o : o + 3] = p
            state[o + 3 : o + 9] = geometry.rot6d_from_matrix(R)
            state[o + GRIPPER] = g
        return {IMAGE_LEFT: left, IMAGE_RIGHT: right, STATE: state}

    def _pose(self, arm: str) -> tuple[np.ndarray, np.ndarray, float]:
        """The arm's tool pose in the world and its gripper opening, as measured now."""
        p, R = world_pose(self.config.world_from_base[arm], self.arms[arm].tcp_pose())
        return p, R, float(self.arms[arm].gripper())

    def act(self, target_state: np.ndarray) -> None:
        """Send both arms one limited command, then wait for the next control period."""
        target = geometry.orthonormalize_state(np.asarray(target_state, np.float64).reshape(STATE_DIM))
        period = self.config.period_s
        for arm in ARMS:
            o = ARM_OFFSET[arm]
            wanted = (target[o : o + 3], geometry.matrix_from_rot6d(target[o + 3 : o + 9]), target[o + GRIPPER])
            if arm not in self._last:  # the first command steps from where the arm is
                self._last[arm] = self._pose(arm)
            command, self._velocity[arm] = limit_target(wanted, self._last[arm], self._velocity[arm], period,
                                                        self.config.limits[arm])
            self._last[arm] = command
            self.arms[arm].servo(base_pose(self.config.world_from_base[arm], command[0], command[1]), period)
            self.arms[arm].grip(command[2])
        self.watchdog.feed()
        now = self.clock()
        self._deadline = now + period if self._deadline is None or self._deadline < now else self._deadline + period
        self.sleep(max(0.0, self._deadline - self.clock()))

    def stop(self) -> None:
        """Stop both arms (the watchdog's action, and the end of a run)."""
        for arm in ARMS:
            self.arms[arm].stop()
        self._velocity = {arm: np.zeros(3) for arm in ARMS}

    def start_watchdog(self, every_s: float = 0.01) -> None:
        """Check the watchdog on a background thread until `close()`."""
        self._watching = True

        def watch():
            while self._watching:
                self.watchdog.check()
                time.sleep(every_s)

        self.watchdog.feed()
        threading.Thread(target=watch, daemon=True, name="daa-watchdog").start()

    def close(self) -> None:
        self._watching = False
        self.stop()
        self.camera.close()


# --- a rig from its JSON file ------------------------------------------------------------------


def load_rig(path, dry_run: bool, camera: str | None = None, log=None) -> DualUR5e:
    """The `DualUR5e` a rig file describes (docs/deploy.md): `calibration` (the head camera,
    as a dataset's `info.json` holds it), `camera` (a `/dev/video*` device or a video file),
    and per arm under `arms.left` / `arms.right`: `host`, `world_from_base` (4x4), optional
    `limits` (`ArmLimits` fields) and `start` (the world position a dry run starts from)."""
    from pathlib import Path

    from daa.deploy.camera import SideBySideCamera

    path = Path(path)
    try:
        spec = json.loads(path.read_text())
        calibration = StereoCalibration.from_dict(spec["calibration"])
        arms_spec = {arm: spec["arms"][arm] for arm in ARMS}
        frames = {arm: np.asarray(arms_spec[arm]["world_from_base"], np.float64) for arm in ARMS}
        limits = {arm: ArmLimits(**arms_spec[arm].get("limits", {})) for arm in ARMS}
        source = camera or spec["camera"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ConfigError(f"{path}: not a robot rig file ({type(e).__name__}: {e}); see docs/deploy.md") from e
    config = DualUR5eConfig(calibration, frames, limits)
    if dry_run:
        down = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        arms = {arm: DryRunArm(arm, base_pose(config.world_from_base[arm],
                                              np.asarray(arms_spec[arm].get("start", (0.0, 0.0, 1.0))), down), log)
                for arm in ARMS}
    else:
        arms = {arm: RTDEArm(arms_spec[arm]["host"]) for arm in ARMS}
    cam = calibration.left
    return DualUR5e(config, arms, SideBySideCamera(source, cam.width, cam.height))
