"""Scripted experts: waypoint followers that also produce the gaze and the dual-action label.

An expert plans its phases (approach, pre-grasp, grasp, lift, transport, release, ...)
with randomised durations when the episode starts; each phase resolves its end pose from
the objects' poses when it begins, and the arm moves there on a minimum-jerk profile with
small human-like offsets. Each phase names what the eyes attend; the gaze looks at the
attention target of the phase `lead_steps` ahead, so it leads the hand.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from daa import geometry
from daa.data.schema import (
    ACTION,
    ARM_OFFSET,
    ARMS,
    DUAL_ACTION,
    GAZE,
    GRIPPER,
    STATE,
)
from daa.fovea import dual_action_mode
from daa.sim.gaze import GazeConfig, GazeModel
from daa.sim.scene import table_top
from daa.sim.tasks.base import SceneView

Pose = tuple[np.ndarray, np.ndarray, float]  # position (3,), rotation (3, 3), gripper opening
Targets = Callable[[], dict[str, Pose]]
"""A phase's end poses by arm, resolved when the phase begins."""


@dataclass
class Phase:
    """One segment of an expert's plan."""

    name: str
    steps: int
    """Control steps the segment lasts."""
    attend: str
    """Name of the attention target (a key of `Expert.attention_points()`)."""
    targets: Targets
    """End poses of the arms that move in this phase, resolved when it begins."""
    local: bool = False
    """Informational: whether the phase is precise interaction (the label uses the fovea rule)."""


@dataclass
class _Motion:
    start: dict[str, Pose]
    end: dict[str, Pose]
    steps: int
    t: int = 0
    wobble: dict[str, np.ndarray] = field(default_factory=dict)


def min_jerk(s: float) -> float:
    """Minimum-jerk time scaling of s in [0, 1]: smooth start and stop, as human reaches."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def slerp_matrix(R0: np.ndarray, R1: np.ndarray, s: float) -> np.ndarray:
    """Rotation a fraction `s` of the way from R0 to R1 (geodesic)."""
    q0, q1 = geometry.quat_from_matrix(R0), geometry.quat_from_matrix(R1)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    dot = float(np.clip(np.dot(q0, q1), -1.0, 1.0))
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
    else:
        th = np.arccos(dot)
        q = (np.sin((1 - s) * th) * q0 + np.sin(s * th) * q1) / np.sin(th)
    return geometry.matrix_from_quat(q / np.linalg.norm(q))


class Expert:
    """Base scripted expert. Subclasses implement `plan()` and `attention_points()`."""

    def __init__(self, view: SceneView, rng: np.random.Generator, gaze: GazeConfig | None = None):
        self.view = view
        self.rng = rng
        self.table_top = self.table_height()
        """Height (world z, m) of the episode's table top: every height the expert plans
        above the table is measured from it."""
        self.gaze = GazeModel(gaze or GazeConfig(), rng)
        state = self.view.state()
        self.command: dict[str, Pose] = {}
        for arm in ARMS:
            o = ARM_OFFSET[arm]
            self.command[arm] = (state[o : o + 3].astype(float), geometry.matrix_from_rot6d(state[o + 3 : o + 9]),
                                 float(state[o + GRIPPER]))
        self.phases: list[Phase] = self.plan()
        self._starts = np.cumsum([0] + [p.steps for p in self.phases])
        self._motion: _Motion | None = None
        self._phase_index = -1
        self.t = 0

    # --- to override -----------------------------------------------------------------------

    def plan(self) -> list[Phase]:
        raise NotImplementedError

    def attention_points(self) -> dict[str, np.ndarray]:
        """Current world position of every attention target the phases name."""
        raise NotImplementedError

    def table_height(self) -> float:
        """World z (m) of the table top of this episode's scene."""
        return table_top(self.view.spec.variation)

    # --- helpers for subclasses ------------------------------------------------------------

    def duration(self, nominal: int, spread: float = 0.2) -> int:
        """A phase length with human-like variation around `nominal` steps."""
        return max(1, int(round(nominal * (1 + self.rng.uniform(-spread, spread)))))

    def jitter(self, sigma: float = 0.002) -> np.ndarray:
        """A small position offset (m) for a waypoint."""
        return self.rng.normal(0.0, sigma, 3)

    def hold(self, arm: str) -> Pose:
        """The arm's current command, unchanged."""
        return self.command[arm]

    def stay(self, arms: tuple[str, ...] = (), opening: float | None = None) -> Targets:
        """Phase targets: both arms stay where they are commanded; the grippers of `arms`
        go to `opening` (None: as they are)."""
        def targets():
            return {a: (p, R, opening if a in arms and opening is not None else g)
                    for a, (p, R, g) in ((a, self.command[a]) for a in ARMS)}
        return targets

    def let_go_and_rise(self, height: float = 0.06) -> Targets:
        """Phase targets: both grippers open and both hands rise by `height`."""
        def targets():
            return {a: (p + np.array([0.0, 0.0, height]), R, 1.0)
                    for a, (p, R, _) in ((a, self.command[a]) for a in ARMS)}
        return targets

    def shift(self, arm: str, up: float = 0.0, opening: float | None = None) -> Targets:
        """Phase targets of `arm` alone (the other arm's motion runs on): its command raised
        by `up` (m), its gripper to `opening` (None: as it is)."""
        def targets():
            p, R, g = self.command[arm]
            return {arm: (p + np.array([0.0, 0.0, up]), R, g if opening is None else opening)}
        return targets

    def pick_up(self, arm: str, at: Callable[[float, float], Targets], attend: str, *, lift: float,
                lift_attend: str | None = None, opening: float = 1.0,
                steps: tuple[int, int, int] = (14, 7, 6)) -> list[Phase]:
        """The phases of a one-arm pick-up: approach 8 cm above the grasp, descend, settle,
        close, lift by `lift` (m). `at(height, opening)` gives the targets of `arm` `height`
        above the grasp with the fingers at `opening`; `steps` the approach's, descent's and
        lift's nominal lengths; `attend` is looked at, then `lift_attend` (where given)
        while lifting."""
        approach, descend, rise = steps
        return [
            Phase("approach", self.duration(approach), attend, at(0.08, opening)),
            Phase("pre-grasp", self.duration(descend), attend, at(0.0, opening), local=True),
            Phase("settle", 3, attend, self.shift(arm), local=True),
            Phase("grasp", self.duration(4, 0.1), attend, self.shift(arm, opening=0.0), local=True),
            Phase("lift", self.duration(rise), lift_attend or attend, self.shift(arm, lift)),
        ]

    def take_hold(self, arm: str, at: Callable[[float, float], Targets], attend: str, *, what: str = "",
                  steps: tuple[int, int, int] = (13, 6, 2), approach_attend: str | None = None) -> list[Phase]:
        """The phases of a grasp that must hold while the other hand works: approach 8 cm
        above the grasp, descend open, settle, close `arm`'s fingers, and secure, the grasp
        still looked at until the fingers have closed (the gaze leads the hand by 3 steps,
        and the policy sees only the fovea). `at(height, opening)` gives the targets of
        `arm` `height` above the grasp; `steps` the approach's, descent's and settling's
        nominal lengths; `what` ends the phases' names; `attend` is looked at throughout,
        but the approach looks at `approach_attend` where given."""
        approach, descend, settle = steps
        named = (lambda phase: f"{phase} {what}") if what else (lambda phase: phase)
        return [
            Phase(named("approach"), self.duration(approach), approach_attend or attend, at(0.08, 1.0)),
            Phase(named("pre-grasp"), self.duration(descend), attend, at(0.0, 1.0), local=True),
            Phase(named("settle"), settle, attend, self.stay(), local=True),
            Phase(named("grasp"), self.duration(4, 0.1), attend, self.stay((arm,), 0.0), local=True),
            Phase(named("secure"), 3, attend, self.stay(), local=True),
        ]

    def above_table(self, point: np.ndarray) -> np.ndarray:
        """The world point of `point` given with z above the episode's table top."""
        return np.asarray(point, float) + (0.0, 0.0, self.table_top)

    def holding_still(self) -> tuple[str, ...]:
        """The arms that hold something still in the current phase: gripper commanded
        closed, the phase moving its hand by under a millimetre (an arm steadying a
        body while the other works)."""
        m = self._motion
        still = []
        for arm in ARMS:
            if self.command[arm][2] >= 0.5:
                continue
            if m is None or arm not in m.end or np.linalg.norm(m.end[arm][0] - m.start[arm][0]) < 1e-3:
                still.append(arm)
        return tuple(still)

    # --- running ---------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        return self.t >= self._starts[-1]

    def _phase_at(self, t: int) -> Phase:
        i = int(np.searchsorted(self._starts, t, side="right") - 1)
        return self.phases[min(max(i, 0), len(self.phases) - 1)]

    def _advance(self) -> None:
        i = int(np.searchsorted(self._starts, self.t, side="right") - 1)
        i = min(i, len(self.phases) - 1)
        if i != self._phase_index:
            self._phase_index = i
            phase = self.phases[i]
            end = phase.targets()
            sigma = 0.0005 if phase.local else 0.004  # precise phases barely wobble
            wobble = {arm: self.rng.normal(0.0, sigma, 3) for arm in end}
            self._motion = _Motion(start={a: self.command[a] for a in end}, end=end, steps=phase.steps, wobble=wobble)

    def act(self, obs=None) -> tuple[np.ndarray, np.ndarray, int]:
        """(action (20,) float32, gaze (4,) float32, dual-action label) for this step."""
        self._advance()
        m = self._motion
        m.t += 1
        s = min_jerk(m.t / m.steps)
        for arm, (p1, R1, g1) in m.end.items():
            p0, R0, g0 = m.start[arm]
            bump = np.sin(np.pi * s) * m.wobble[arm]  # a curved, not ruler-straight, path
            self.command[arm] = (p0 + s * (p1 - p0) + bump, slerp_matrix(R0, R1, s), g0 + s * (g1 - g0))
        action = np.zeros(20, np.float32)
        for arm in ARMS:
            p, R, g = self.command[arm]
            o = ARM_OFFSET[arm]
            action[o : o + 3] = p
            action[o + 3 : o + 9] = geometry.rot6d_from_matrix(R)
            action[o + GRIPPER] = g
        attend = self._phase_at(self.t + self.gaze.config.lead_steps).attend  # the gaze leads
        gaze = self.gaze.attend(attend, self.attention_points()[attend], self.view.project)
        state = self.view.state() if obs is None else obs[STATE]
        label = dual_action_mode(state, gaze[:2], self.view.calibration, self.view.config.fovea_frac)
        self.t += 1
        return action, gaze, label


@dataclass(frozen=True)
class CommandNoise:
    """DART-style noise injection (Laskey et al. 2017): the executed command is the expert's
    plus a slowly drifting position offset per arm, while the recorded `action` stays the
    clean command. The states then leave the demonstrated path and the recorded targets
    lead back to it, so the demonstrations contain the recoveries a policy needs when its
    own small errors compound. Off (0) by default; the offset is an AR(1) process.

    Global-action (reaching) frames draw noise of std `sigma`, local frames of std
    `local_sigma` (default 0: there the offset only decays). A scripted expert does not
    re-plan after a pushed coin, so 1 cm during contact only discards episodes (84 of 161
    attempts failed, the pick group no longer finished), while the reach is where a
    policy's errors compound; a small `local_sigma` adds recoveries to long local phases
    (thread carries the rod up and over the ring on local actions alone). An arm that holds a body still
    (`Expert.holding_still`: zipper's case, peel's fruit, thread's ring while the other hand
    reaches, ~10 reaching frames an episode) draws no fresh noise with `spare_holding`, its
    offset only decays: a drift drags the body, which the expert does not re-plan for, so
    it only discarded episodes (peel kept 24 of 29)."""

    sigma: float = 0.0
    """Stationary std (m) of each arm's position offset while reaching; 0 = no noise."""
    local_sigma: float = 0.0
    """Stationary std (m) of the offset in local frames; 0 = the offset decays there."""
    correlation: float = 0.8
    """AR(1) coefficient per 10 Hz step (smooth drifts the arm's controller can follow)."""
    spare_holding: bool = True
    """No fresh offset on an arm while it holds something still (`Expert.holding_still`)."""

    @property
    def active(self) -> bool:
        return self.sigma > 0 or self.local_sigma > 0

    def offsets(self, rng: np.random.Generator, offset: np.ndarray, local: bool) -> np.ndarray:
        """The next (2, 3) offsets from the current ones (in a local frame of std local_sigma)."""
        rho = self.correlation
        fresh = rng.standard_normal(offset.shape)  # drawn always: same stream either way
        std = self.local_sigma if local else self.sigma
        return rho * offset + np.sqrt(1 - rho**2) * (std * fresh)  # as N(0, std): same bits


def make_expert(env, rng: np.random.Generator) -> Expert:
    """The scripted expert of the environment's task group."""
    u = env.unwrapped
    return u.task_group.make_expert(u.scene_view(), rng)


def rollout(env, seed: int, options: dict | None = None, gaze: GazeConfig | None = None,
            noise: CommandNoise | None = None) -> tuple[dict[str, np.ndarray], bool]:
    """Run the expert for one episode on `env` from `reset(seed=seed, options=options)`.

    Returns (frames, success); the frames hold every schema feature for each step (the
    observation before the action) and the clean command as `action` (with `noise`, the
    arm was sent that command plus the noise offset).
    """
    obs, _ = env.reset(seed=seed, options=options)
    expert = make_expert(env, np.random.default_rng([seed, 7]))
    if gaze is not None:
        expert.gaze = GazeModel(gaze, expert.rng)
    noisy = noise is not None and noise.active
    noise_rng, offset = np.random.default_rng([seed, 11]), np.zeros((len(ARMS), 3))
    rows: dict[str, list] = {}
    success = False
    while not expert.done:
        action, g, label = expert.act(obs)
        for k, v in obs.items():
            rows.setdefault(k, []).append(v)
        rows.setdefault(ACTION, []).append(action)
        rows.setdefault(GAZE, []).append(g)
        rows.setdefault(DUAL_ACTION, []).append(np.array([label], np.int64))
        executed = action
        if noisy:
            previous, offset = offset, noise.offsets(noise_rng, offset, local=bool(label))
            if noise.spare_holding:
                still = expert.holding_still()
                for i, arm in enumerate(ARMS):
                    if arm in still:  # its offset only decays
                        offset[i] = noise.correlation * previous[i]
            executed = action.copy()
            for i, arm in enumerate(ARMS):
                executed[ARM_OFFSET[arm] : ARM_OFFSET[arm] + 3] += offset[i].astype(np.float32)
        obs, _, terminated, truncated, info = env.step(executed)
        success = info["is_success"]
        if truncated:
            break
    frames = {k: np.stack(v) for k, v in rows.items()}
    return frames, bool(success)


def run_expert_episode(task: str, seed: int, **options):
    """One expert demonstration: (frames for `DatasetWriter.write_episode`, instruction, meta, success).

    `options` are `daa.sim.make`'s; with a dataset episode's seed and variation (its
    metadata) this regenerates that episode.
    """
    from daa.sim import make

    env = make(task, **options)
    try:
        frames, success = rollout(env, seed)
        meta = env.unwrapped.episode_meta()
        return frames, env.unwrapped.instruction, meta, success
    finally:
        env.close()
