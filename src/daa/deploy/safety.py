"""The one place a real arm's commands are limited: pure functions, tested by hand.

Every target the controller asks of a real arm passes `limit_target` before it is sent:
the position is kept inside the arm's workspace box, and the step from the last command
is cut to the maximum linear and angular speed, the speed growing by at most the maximum
acceleration per period (slowing down is never held back: a limiter that brakes late
overshoots the target), so no prediction, however wrong, asks the arm for a jump. The gripper
opening is clipped to [0, 1]. A watchdog (`Watchdog`) stops the arms when commands go
stale.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from daa import geometry
from daa.errors import ConfigError


@dataclass(frozen=True)
class ArmLimits:
    """What one arm may be asked to do, in the world frame of the head camera's calibration."""

    workspace_low: tuple[float, float, float] = (-0.55, -0.75, 0.76)
    """Lower corner (m) of the box the commanded tool position stays in."""
    workspace_high: tuple[float, float, float] = (0.45, 0.75, 1.40)
    """Upper corner (m) of that box."""
    max_speed: float = 0.25
    """Largest tool speed (m/s) a command may ask for."""
    max_acceleration: float = 1.0
    """Largest change of tool speed (m/s^2) from one command to the next."""
    max_angular_speed: float = 1.5
    """Largest tool rotation rate (rad/s)."""
    watchdog_s: float = 0.25
    """The arms are stopped when no command came for this long (2.5 control periods)."""

    def __post_init__(self):
        if not np.all(np.less(self.workspace_low, self.workspace_high)):
            raise ConfigError(f"arm workspace_low {self.workspace_low} must be below workspace_high "
                              f"{self.workspace_high}")
        for name in ("max_speed", "max_acceleration", "max_angular_speed", "watchdog_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"arm limit {name} must be positive, got {getattr(self, name)}")


def rotation_step(R_from: np.ndarray, R_to: np.ndarray, max_angle: float) -> np.ndarray:
    """R_to, or the rotation `max_angle` (rad) of the way from R_from towards it (geodesic)."""
    delta = R_to @ R_from.T
    angle = float(np.arccos(np.clip((np.trace(delta) - 1.0) / 2.0, -1.0, 1.0)))
    if angle <= max_angle or angle < 1e-12:
        return R_to
    axis = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]])
    norm = np.linalg.norm(axis)
    if norm < 1e-9:  # a half turn: any perpendicular axis; take the eigenvector of +1
        w, v = np.linalg.eigh(delta + delta.T)
        axis = v[:, np.argmax(w)]
    else:
        axis = axis / norm
    return geometry.matrix_from_rotvec(axis * max_angle) @ R_from


def limit_target(target: tuple[np.ndarray, np.ndarray, float], last: tuple[np.ndarray, np.ndarray, float],
                 last_velocity: np.ndarray, dt: float, limits: ArmLimits
                 ) -> tuple[tuple[np.ndarray, np.ndarray, float], np.ndarray]:
    """(the command to send, its velocity) for one arm's `target` pose (position, rotation,
    gripper) one period `dt` (s) after the `last` command, which moved at `last_velocity`."""
    p, R, g = target
    p_last, R_last, _ = last
    p = np.clip(np.asarray(p, np.float64), limits.workspace_low, limits.workspace_high)
    v = (p - p_last) / dt
    speed = float(np.linalg.norm(v))
    allowed = min(limits.max_speed, float(np.linalg.norm(last_velocity)) + limits.max_acceleration * dt)
    if speed > allowed:  # speeding up is ramped; slowing down never is (braking late overshoots)
        v = v * (allowed / speed)
    p = np.clip(p_last + v * dt, limits.workspace_low, limits.workspace_high)
    R = rotation_step(np.asarray(R_last, np.float64), np.asarray(R, np.float64), limits.max_angular_speed * dt)
    return (p, R, float(np.clip(g, 0.0, 1.0))), (p - p_last) / dt


class Watchdog:
    """Calls `stop()` once when `feed()` has not been called for `timeout_s`; checked by
    `check()` (a robot's background thread calls it every few milliseconds)."""

    def __init__(self, timeout_s: float, stop, clock=time.monotonic):
        self.timeout_s, self.stop, self.clock = timeout_s, stop, clock
        self.last = clock()
        self.stopped = False

    def feed(self) -> None:
        self.last, self.stopped = self.clock(), False

    def check(self) -> bool:
        """True when it has stopped the arms (now or before, with no command since)."""
        if not self.stopped and self.clock() - self.last > self.timeout_s:
            self.stop()
            self.stopped = True
        return self.stopped
