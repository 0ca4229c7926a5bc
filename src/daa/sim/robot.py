"""The simulator as a robot: `daa.eval.controller.RobotInterface` over a `DaaEnv`.

Every agent acts through this one interface, so the episode loop that evaluates a policy
in the simulator is the loop that drives a real robot (`DualActionController.drive`).
What only a simulator can tell (the task's success test, whether a gripper holds
something) sits beside the interface, for the evaluation runner.
"""

from __future__ import annotations

import numpy as np

from daa.data.schema import StereoCalibration
from daa.errors import DaaError, SimError


class SimRobot:
    """One environment driven as a robot, episode after episode."""

    def __init__(self, env):
        self.env = env
        self.sim = env.unwrapped
        self._obs: dict[str, np.ndarray] | None = None
        self.error: DaaError | None = None
        self.done = False
        """Whether the last step ended the episode (the success test, or the env's horizon)."""

    @property
    def calibration(self) -> StereoCalibration:
        return self.sim.calibration

    @property
    def instruction(self) -> str:
        return self.sim.instruction

    def reset(self, seed: int, options: dict | None = None) -> None:
        """Start the episode of `seed` (its variation in `options`)."""
        self._obs, _ = self.env.reset(seed=seed, options=options)
        self.done = False
        self.error: DaaError | None = None
        """What stopped the episode in `act` (e.g. a target the arms cannot take), if anything."""

    def observe(self) -> dict[str, np.ndarray]:
        if self._obs is None:
            raise SimError("observe() before reset()")
        return self._obs

    def act(self, target_state: np.ndarray) -> None:
        """One control step towards the target. A target the simulator refuses ends the
        episode (`done`, the error in `error`) instead of raising: an evaluation counts it
        as that episode's failure."""
        if self.done:
            raise SimError("act() after the episode ended; reset() first")
        try:
            self._obs, _, terminated, truncated, _ = self.env.step(target_state)
        except DaaError as e:
            self.error, self.done = e, True
            return
        self.done = bool(terminated or truncated)

    def success(self) -> bool:
        return self.sim.success()

    def holding(self) -> bool:
        return self.sim.holding()
