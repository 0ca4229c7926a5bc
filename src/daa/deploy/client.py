"""The robot side of `daa serve`: a small client a robot process imports.

    from daa.deploy.client import RemoteController
    ctrl = RemoteController("ws://gpu-host:8000/?token=...", robot.calibration)
    ctrl.drive(robot, "grasp the red nut with the right gripper", max_steps=300)

`RemoteController` has the in-process controller's `reset`, `step` and `drive`, so a robot
loop does not change when the policy moves to another machine. A robot never executes a
stale command: when the reply to an observation comes later than `max_age_s` (two control
periods by default), or the server cannot be reached, the step answers *hold* (the last
target sent, or the observed state before any) and the next step reconnects and resets
the episode on the server. A simulator waits for its policy, so `daa eval --agent remote:NAME=URL` runs
with `max_age_s=None`.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import asdict

import numpy as np

from daa.config import dataclass_from_dict
from daa.data.schema import STATE, StereoCalibration
from daa.deploy.protocol import VERSION, ProtocolError, pack, unpack
from daa.errors import DaaError
from daa.eval.controller import ControllerConfig, StepInfo, drive

CONTROL_PERIOD_S = 0.1
"""The 10 Hz control period of the data and the controller."""


class ServerError(DaaError):
    """The server answered an error, or could not be reached."""


class PolicyClient:
    """One connection to a policy server: `reset`, then `step` once per control period."""

    def __init__(self, url: str, timeout_s: float = 10.0, jpeg_quality: int | None = None):
        from websockets.sync.client import connect

        self.url, self.jpeg_quality = url, jpeg_quality
        self._stack = contextlib.ExitStack()
        try:
            self.ws = self._stack.enter_context(
                connect(url, open_timeout=timeout_s, max_size=64 << 20, compression=None))
        except Exception as e:  # refused, wrong token (403), unreachable
            raise ServerError(f"cannot connect to {url.split('?')[0]}: {e}") from e
        self.timeout_s = timeout_s
        self._id = 0

    def _ask(self, message: dict, timeout_s: float | None = None) -> dict:
        try:
            self.ws.send(pack(message, self.jpeg_quality))
            reply = unpack(self.ws.recv(timeout=timeout_s or self.timeout_s))
        except ProtocolError:
            raise
        except Exception as e:  # closed, timed out
            raise ServerError(f"the policy server did not answer: {type(e).__name__}: {e}") from e
        if reply["type"] == "error":
            raise ServerError(f"the policy server refused the {message['type']}: {reply.get('message')}")
        return reply

    def reset(self, instruction: str, calibration: StereoCalibration, seed: int = 0,
              controller: ControllerConfig | None = None) -> dict:
        """Start an episode on the server; its `ready` reply (agent, controller config)."""
        reply = self._ask({"type": "reset", "instruction": instruction, "seed": int(seed),
                           "calibration": calibration.to_dict(),
                           "controller": asdict(controller) if controller is not None else {}})
        if reply.get("version") != VERSION:
            raise ServerError(f"the server speaks protocol {reply.get('version')}, this client {VERSION}")
        return reply

    def step(self, obs: dict[str, np.ndarray], timeout_s: float | None = None) -> StepInfo:
        self._id += 1
        reply = self._ask({"type": "step", "id": self._id, "obs": obs}, timeout_s)
        if reply.get("id") != self._id:
            raise ServerError(f"the reply answers step {reply.get('id')}, not {self._id}")
        return StepInfo(np.asarray(reply["target"], np.float32), np.asarray(reply["gaze"], np.float64),
                        int(reply["mode"]), bool(reply["replanned"]), float(reply["latency_s"]),
                        reply.get("p_local"))

    def close(self) -> None:
        self._stack.close()


class RemoteController:
    """The dual-action controller, run by a policy server, as the robot loop sees it."""

    def __init__(self, url: str, calibration: StereoCalibration, controller: ControllerConfig | None = None,
                 seed: int = 0, max_age_s: float | None = 2 * CONTROL_PERIOD_S, jpeg_quality: int | None = None,
                 timeout_s: float = 10.0):
        self.url, self.calibration, self.requested = url, calibration, controller
        self.seed, self.max_age_s, self.jpeg_quality = seed, max_age_s, jpeg_quality
        self.timeout_s = timeout_s
        self.client: PolicyClient | None = None
        self.config = controller or ControllerConfig()
        """The server's controller settings for this episode (after its `ready`)."""
        self.agent = ""
        self.instruction = ""
        self.mode: int | None = None
        self.held = 0
        """Steps answered with *hold* (stale reply, server unreachable) since the reset."""
        self._last_target: np.ndarray | None = None
        self._must_reset = True

    def _connect_and_reset(self) -> None:
        if self.client is None:
            self.client = PolicyClient(self.url, self.timeout_s, self.jpeg_quality)
        ready = self.client.reset(self.instruction, self.calibration, self.seed, self.requested)
        self.agent = ready.get("agent", "")
        self.config = dataclass_from_dict(ControllerConfig, ready["controller"], "the server's controller")
        self._must_reset = False

    def _drop(self) -> None:
        if self.client is not None:
            with contextlib.suppress(Exception):  # already gone
                self.client.close()
        self.client, self._must_reset = None, True

    def reset(self, instruction: str) -> None:
        """Start an episode (on the server: a fresh controller state)."""
        self.instruction, self.mode, self.held, self._last_target = instruction, None, 0, None
        self._must_reset = True
        try:
            self._connect_and_reset()
        except ServerError:
            if self.max_age_s is None:  # an evaluation cannot go on without its policy
                raise
            self._drop()

    def _hold(self, obs: dict[str, np.ndarray]) -> StepInfo:
        self.held += 1
        target = self._last_target if self._last_target is not None else np.asarray(obs[STATE], np.float32)
        return StepInfo(target, np.full(4, np.nan), self.mode or 0, False, 0.0)

    def step(self, obs: dict[str, np.ndarray]) -> StepInfo:
        """This step's target from the server, or *hold* when it is late or unreachable."""
        sent = time.perf_counter()
        try:
            if self._must_reset:
                self._connect_and_reset()
            info = self.client.step(obs, self.max_age_s)  # a late reply is dropped with its connection
        except ServerError:
            if self.max_age_s is None:
                raise
            self._drop()
            return self._hold(obs)
        if self.max_age_s is not None and time.perf_counter() - sent > self.max_age_s:
            return self._hold(obs)  # too old to execute: the arm may have moved since
        self.mode, self._last_target = info.mode, info.target
        return info

    def drive(self, robot, instruction: str, max_steps: int, on_step=None) -> list[StepInfo]:
        return drive(self, robot, instruction, max_steps, on_step)

    def close(self) -> None:
        self._drop()
