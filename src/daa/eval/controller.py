"""The dual-action controller: gaze -> stereo gaze -> mode -> global trajectory or local delta.

This is how a trained DAA policy acts, on the simulator and on a real robot alike. Each
control step the controller

1. asks the policy where to look in the left global view (`Policy.gaze`);
2. finds the right gaze by triangulation, x_r = x_l - f B / Z, with Z the depth at the
   fixation (the depth image, a robot-supplied depth, or stereo matching of the pair),
   measured where the gaze lands and held through the fixation (`daa.vergence`: the arm
   reaching in front of the object must not move the gaze the policy is given);
3. decides the mode: p(local) from a `ModeSource` (the online dual-action annotator)
   when one is given, else the paper's rule "an end effector is inside the fovea"
   (`daa.fovea.dual_action_mode`, the very function that labelled the recordings);
4. in **global** mode executes the predicted trajectory open-loop, one state per step,
   and asks the policy for a new one (`Policy.plan`) only when it runs out or the mode
   changed; in **local** mode asks the policy every step and applies its delta, or, for a
   policy that predicts a chunk of local steps, the blend of every prediction made for
   this step so far (ACT's temporal ensembling, `TemporalEnsemble`).

The inference state (the trajectory being executed and the position in it, the current
mode, the language embedding of the instruction) lives here, not in the network, so the
policy stays a pure function of one observation. The interfaces are small protocols so
that tests drive the controller with a scripted fake policy and a real robot plugs in
through `RobotInterface` the way the simulator does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from daa.data.schema import (
    ARM_OFFSET,
    ARMS,
    DEPTH_LEFT,
    GRIPPER,
    IMAGE_LEFT,
    IMAGE_RIGHT,
    STATE,
    StereoCalibration,
)
from daa.errors import ConfigError
from daa.eval.depth import depth_from_map, depth_from_stereo
from daa.fovea import GLOBAL, LOCAL, Fovea, dual_action_mode
from daa.geometry import orthonormalize_state
from daa.vergence import FALLBACK_DEPTH, Vergence

MODE_NAMES = {GLOBAL: "global", LOCAL: "local"}

PREVIOUS_STATE = "observation.state.previous"
"""Key under which `Policy.plan` finds the previous step's (20,) state (this step's own at
an episode's first step): two states give the arms' velocity."""

PREVIOUS_COMMAND = "action.previous"
"""Key under which `Policy.plan` finds the (20,) target the controller sent last step (the
state itself at an episode's first step)."""


@dataclass
class Plan:
    """One answer of the policy, in absolute (de-normalised) units."""

    local_delta: np.ndarray
    """(20,) the reactive action: the command relative to the current state, a(t) - s(t)."""
    trajectory: np.ndarray | None = None
    """(H, 20) absolute commands a(t..t+H-1), one per step; None without a global head."""
    length: int = 0
    """Leading steps of `trajectory` that belong to the global action (at least 1 if any)."""
    local_chunk: np.ndarray | None = None
    """(K, 20) the local commands of this and the next K-1 steps, relative to the current
    state (row 0 is `local_delta`); None for a one-step local action."""


@runtime_checkable
class Policy(Protocol):
    """What the controller needs from a policy (the trained DAA, the expert, a baseline).

    Contract: `gaze` is called exactly once per control step, before `plan`; `plan` is
    called at most once per step, with the gaze the controller settled on.
    """

    def encode(self, instruction: str) -> Any:
        """The language context of an instruction, computed once per episode."""
        ...

    def gaze(self, obs: dict[str, np.ndarray], lang: Any) -> np.ndarray:
        """(2,) left gaze in [0, 1] (NaN = nowhere in particular)."""
        ...

    def plan(self, obs: dict[str, np.ndarray], gaze: np.ndarray, lang: Any) -> Plan:
        """The dual action for this observation and 4-D gaze (left x, y, right x, y);
        `obs[PREVIOUS_COMMAND]` holds the last target sent."""
        ...


@runtime_checkable
class ModeSource(Protocol):
    """An online mode classifier (the streaming dual-action annotator).

    `step(frame)` gets the frame in the dataset's keys: `observation.images.left`,
    `observation.images.right` (H x W x 3 uint8), `observation.state` (20,) and `gaze`
    (4,) (the gaze the controller uses this step), and returns p(local) in [0, 1].
    """

    def reset(self) -> None: ...

    def step(self, frame: dict[str, np.ndarray]) -> float: ...


@runtime_checkable
class RobotInterface(Protocol):
    """A robot the controller can drive: the simulator adapter or a real dual-arm robot."""

    calibration: StereoCalibration
    """The stereo head camera's calibration (for triangulation and the fovea rule)."""

    def observe(self) -> dict[str, np.ndarray]:
        """The current frame: both images, the 20-D state, optionally `depth.left`."""
        ...

    def act(self, target_state: np.ndarray) -> None:
        """Move towards the absolute 20-D target state (one 10 Hz control step)."""
        ...


@dataclass
class ControllerConfig:
    """How the controller turns predictions into motion."""

    fovea: Fovea = Fovea()
    """The fovea the policy was trained with (its run's `DaaConfig.fovea`; `trained_with`
    takes it from the policy): the side the mode rule and the crop use, and the vergence
    hold that derives the right gaze (`daa.vergence`; 0 measures every step, and the arm
    reaching in front of the object then drags the right gaze onto itself)."""
    mode_threshold: float = 0.5
    """A mode source's p(local) at or above this selects local mode."""
    fallback_depth: float = FALLBACK_DEPTH
    """Depth (m) used for the right gaze where none can be measured at the left gaze."""
    stereo_matching: bool = True
    """Without a depth image or robot depth, estimate depth by matching the stereo pair."""
    max_horizon: int = 5
    """Execute at most this many steps of a global trajectory before re-planning (0 = all,
    the paper's ballistic reach). Re-planning from where the arm is corrects a plan's error
    instead of carrying it for 20 steps, and every plan stays in the training distribution
    (targets are the next commands from every frame). Measured in docs/training.md §7."""
    ensemble_decay: float = 0.01
    """ACT's m: a chunked local action blends the predictions made for a step with weights
    exp(-m i), i = 0 for the oldest (0.01, ACT's value, is nearly an even mean)."""
    fixation_frac: float = 0.25
    """Hold the fixation: a predicted left gaze within this fraction of the fovea side of
    the current fixation keeps the fixation where it is; a farther one is a saccade and
    moves it. 0 follows every prediction (the paper). The demonstrator's gaze stays on
    the object through a manipulation; a predicted gaze that wanders a cell at a time
    as the gripper covers the object drags the crop, and the hand, after it. 0.25: a
    quarter of the fovea (measured in docs/training.md §7)."""

    def __post_init__(self):
        if not 0 <= self.mode_threshold <= 1:
            raise ConfigError(f"controller mode_threshold must be in [0, 1], got {self.mode_threshold}")
        if self.fallback_depth <= 0:
            raise ConfigError(f"controller fallback_depth must be positive, got {self.fallback_depth}")
        if self.max_horizon < 0:
            raise ConfigError(f"controller max_horizon must be >= 0, got {self.max_horizon}")
        if self.ensemble_decay < 0:
            raise ConfigError(f"controller ensemble_decay must be >= 0, got {self.ensemble_decay}")
        if not 0 <= self.fixation_frac <= 4:
            raise ConfigError(f"controller fixation_frac must be in [0, 4], got {self.fixation_frac}")

    def trained_with(self, policy) -> ControllerConfig:
        """This config with the policy's `fovea`, where it has one: the controller must
        crop and derive the gaze as training did."""
        fovea = getattr(policy, "fovea", None)
        return replace(self, fovea=fovea) if fovea is not None else self


@dataclass
class StepInfo:
    """What the controller did in one step (for logging, metrics and video overlays)."""

    target: np.ndarray
    """(20,) absolute target state sent to the robot."""
    gaze: np.ndarray
    """(4,) the gaze used: left x, y, right x, y."""
    mode: int
    """GLOBAL (0) or LOCAL (1)."""
    replanned: bool
    """Whether the policy predictor was queried this step."""
    latency_s: float
    """Wall time of this step's inference (gaze, mode, policy), seconds."""
    p_local: float | None = None
    """The mode source's p(local), or None under the fovea rule."""


class TemporalEnsemble:
    """The targets several chunked predictions made for the same steps, blended (ACT).

    A prediction made at step t for steps t..t+K-1 is added once; `target(t)` is the mean
    of every prediction for step t, weighted exp(-m i) with i = 0 for the oldest, so a
    chunk commits the arm to a motion and each new observation still corrects it.
    """

    def __init__(self, decay: float):
        self.decay = decay
        self.pending: dict[int, list[np.ndarray]] = {}

    def clear(self) -> None:
        self.pending.clear()

    def add(self, step: int, targets: np.ndarray) -> None:
        """Absolute (K, 20) targets for steps step .. step + K - 1."""
        for k, target in enumerate(np.asarray(targets, np.float64)):
            self.pending.setdefault(step + k, []).append(target)

    def target(self, step: int) -> np.ndarray:
        """The blended target of `step`; forgets it and every earlier step."""
        found = self.pending.pop(step)
        for old in [s for s in self.pending if s < step]:
            del self.pending[old]
        w = np.exp(-self.decay * np.arange(len(found)))
        return np.tensordot(w / w.sum(), np.stack(found), axes=1)


class DualActionController:
    """Holds one episode's inference state and turns observations into target states."""

    def __init__(
        self,
        policy: Policy,
        calibration: StereoCalibration,
        config: ControllerConfig | None = None,
        mode_source: ModeSource | None = None,
        depth_fn: Callable[[np.ndarray], float] | None = None,
    ):
        self.policy, self.calibration = policy, calibration
        self.config = config or ControllerConfig()
        self.mode_source = mode_source
        self.depth_fn = depth_fn
        """Optional robot-supplied depth (m) at a normalised left-image point."""
        self.lang: Any = None
        self.trajectory: np.ndarray | None = None
        self.cursor = 0
        self.mode: int | None = None
        self.fixation: np.ndarray | None = None
        self.previous: np.ndarray | None = None
        self.previous_state: np.ndarray | None = None
        self.ensemble = TemporalEnsemble(self.config.ensemble_decay)
        self.vergence = Vergence(calibration, self.config.fovea.side_frac, self.config.fovea.vergence_hold,
                                 self.config.fallback_depth)
        self.t = 0
        self.instruction = ""

    def reset(self, instruction: str) -> None:
        """Start an episode: encode the instruction once, forget the previous plan and mode."""
        self.instruction = instruction
        self.lang = self.policy.encode(instruction)
        self.trajectory, self.cursor, self.mode, self.fixation = None, 0, None, None
        self.previous = self.previous_state = None
        self.ensemble.clear()
        self.vergence.reset()
        self.t = 0
        if self.mode_source is not None:
            self.mode_source.reset()

    # --- the pieces of one step ----------------------------------------------------------

    def fixate(self, left_xy: np.ndarray) -> np.ndarray:
        """The left gaze to use this step: the held fixation, or `left_xy` after a saccade."""
        left_xy = np.asarray(left_xy, np.float64).reshape(2)
        frac = self.config.fixation_frac
        if frac <= 0 or not np.all(np.isfinite(left_xy)):
            self.fixation = None
            return left_xy
        if self.fixation is not None:
            aspect = self.calibration.left.width / self.calibration.left.height
            side = self.config.fovea.side_frac * np.array([1.0, aspect])  # the fovea in [0, 1] units
            if np.all(np.abs(left_xy - self.fixation) <= frac * side):
                return self.fixation
        self.fixation = left_xy
        return left_xy

    def _depth(self, obs: dict[str, np.ndarray], left_xy: np.ndarray) -> float:
        if DEPTH_LEFT in obs:
            return depth_from_map(obs[DEPTH_LEFT], left_xy)
        if self.depth_fn is not None:
            return float(self.depth_fn(left_xy))
        if self.config.stereo_matching and IMAGE_RIGHT in obs:
            cal = self.calibration
            fx = cal.left.fx * obs[IMAGE_LEFT].shape[1] / cal.left.width
            return depth_from_stereo(obs[IMAGE_LEFT], obs[IMAGE_RIGHT], left_xy, fx, cal.baseline)
        return float("nan")

    def stereo_gaze(self, obs: dict[str, np.ndarray], left_xy: np.ndarray) -> np.ndarray:
        """(4,) left and right gaze from the left gaze, by triangulation at the fixation's
        depth (measured where the gaze lands, then held: `daa.vergence`)."""
        return self.vergence(left_xy, lambda xy: self._depth(obs, xy))

    def decide_mode(self, obs: dict[str, np.ndarray], gaze: np.ndarray) -> tuple[int, float | None]:
        """(mode, p_local): from the mode source when there is one, else the fovea rule."""
        if self.mode_source is not None:
            frame = {k: obs[k] for k in (IMAGE_LEFT, IMAGE_RIGHT, STATE) if k in obs}
            frame["gaze"] = gaze.astype(np.float32)
            p = float(self.mode_source.step(frame))
            return (LOCAL if p >= self.config.mode_threshold else GLOBAL), p
        return dual_action_mode(obs[STATE], gaze[:2], self.calibration, self.config.fovea.side_frac), None

    def _new_trajectory(self, plan: Plan) -> bool:
        """Take the plan's global trajectory; False when the policy has none."""
        if plan.trajectory is None or plan.length <= 0:
            self.trajectory = None
            return False
        n = int(plan.length)
        if self.config.max_horizon:
            n = min(n, self.config.max_horizon)
        self.trajectory = np.asarray(plan.trajectory, np.float64)[:n]
        self.cursor = 0
        return True

    def _local_target(self, plan: Plan, state: np.ndarray) -> np.ndarray:
        """This step's local command: state + delta, or the blend of the chunks so far."""
        if plan.local_chunk is None:
            return state + np.asarray(plan.local_delta, np.float64)
        self.ensemble.add(self.t, state + np.asarray(plan.local_chunk, np.float64))
        return self.ensemble.target(self.t)

    # --- one step -------------------------------------------------------------------------

    def step(self, obs: dict[str, np.ndarray]) -> StepInfo:
        """The target state for this observation (and what led to it)."""
        if self.lang is None and self.instruction == "":
            self.reset("")
        t0 = time.perf_counter()
        state = np.asarray(obs[STATE], np.float64)
        now = state.astype(np.float32)
        obs = {**obs, PREVIOUS_COMMAND: now if self.previous is None else self.previous,
               PREVIOUS_STATE: now if self.previous_state is None else self.previous_state}
        self.previous_state = now
        gaze = self.stereo_gaze(obs, self.fixate(self.policy.gaze(obs, self.lang)))
        mode, p_local = self.decide_mode(obs, gaze)
        changed = mode != self.mode
        self.mode = mode
        replanned = False
        target = None
        if mode == GLOBAL:
            exhausted = self.trajectory is None or self.cursor >= len(self.trajectory)
            if exhausted or changed:
                plan = self.policy.plan(obs, gaze, self.lang)
                replanned = True
                if not self._new_trajectory(plan):  # no global head (No-dual): act locally
                    target = self._local_target(plan, state)
            if target is None:
                self.ensemble.clear()  # a later local phase starts from fresh predictions
                target = self.trajectory[self.cursor]
                self.cursor += 1
        else:
            plan = self.policy.plan(obs, gaze, self.lang)
            replanned = True
            self.trajectory = None  # a later global phase starts from a fresh plan
            target = self._local_target(plan, state)
        target = np.asarray(orthonormalize_state(np.asarray(target, np.float64)))
        for arm in ARMS:
            g = ARM_OFFSET[arm] + GRIPPER
            target[g] = np.clip(target[g], 0.0, 1.0)
        self.previous = target.astype(np.float32)
        self.t += 1
        return StepInfo(
            self.previous, gaze, mode, replanned, time.perf_counter() - t0, p_local
        )

    def drive(
        self,
        robot: RobotInterface,
        instruction: str,
        max_steps: int,
        on_step: Callable[[dict[str, np.ndarray], StepInfo], bool] | None = None,
    ) -> list[StepInfo]:
        """Run one episode on `robot` (`drive`)."""
        return drive(self, robot, instruction, max_steps, on_step)


def drive(
    controller,
    robot: RobotInterface,
    instruction: str,
    max_steps: int,
    on_step: Callable[[dict[str, np.ndarray], StepInfo], bool] | None = None,
) -> list[StepInfo]:
    """Run one episode on `robot`: observe, step, act, until `max_steps` or `on_step`
    returns True (e.g. the task succeeded). Returns every step's info. `controller` has
    `reset(instruction)` and `step(obs) -> StepInfo`: the in-process controller, or a
    remote one (`daa.deploy.client.RemoteController`)."""
    controller.reset(instruction)
    infos = []
    for _ in range(max_steps):
        obs = robot.observe()
        info = controller.step(obs)
        infos.append(info)
        robot.act(info.target)
        if on_step is not None and on_step(obs, info):
            break
    return infos
