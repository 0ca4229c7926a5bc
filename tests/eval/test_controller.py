import numpy as np
import pytest

from daa.data.schema import (
    DEPTH_LEFT,
    IMAGE_LEFT,
    IMAGE_RIGHT,
    STATE,
    CameraIntrinsics,
    StereoCalibration,
)
from daa.errors import ConfigError
from daa.eval.controller import (
    ControllerConfig,
    DualActionController,
    Plan,
    Policy,
    RobotInterface,
)
from daa.eval.depth import depth_from_stereo
from daa.fovea import GLOBAL, LOCAL, Fovea

W, H = 128, 72
EYE = tuple(tuple(float(v) for v in row) for row in np.eye(4))
CAL = StereoCalibration(
    CameraIntrinsics(100.0, 100.0, W / 2, H / 2, W, H),
    CameraIntrinsics(100.0, 100.0, W / 2, H / 2, W, H),
    0.063,
    EYE,
    EYE,
)
# With the left camera at the world origin looking along +z, (0, 0, 1) projects to the centre.
ON_AXIS = np.array([0.0, 0.0, 1.0])
FAR_GAZE = np.array([0.05, 0.05])
CENTRE_GAZE = np.array([0.5, 0.5])


def make_state(left_pos=ON_AXIS, right_pos=(3.0, 0.0, 1.0), grip=0.5) -> np.ndarray:
    arm = lambda p: np.concatenate([p, [1, 0, 0, 0, 1, 0], [grip]])  # noqa: E731
    return np.concatenate([arm(np.asarray(left_pos, float)), arm(np.asarray(right_pos, float))]).astype(np.float32)


def obs_of(state, depth_m=1.0):
    return {
        IMAGE_LEFT: np.zeros((H, W, 3), np.uint8),
        IMAGE_RIGHT: np.zeros((H, W, 3), np.uint8),
        STATE: state,
        DEPTH_LEFT: np.full((H, W), int(depth_m * 1000), np.uint16),
    }


class ScriptedPolicy:
    """Gaze from a script; each plan is a trajectory of `length` states tagged by plan number."""

    def __init__(self, gazes, length=3, delta=0.01, global_head=True):
        self.gazes, self.length, self.delta, self.global_head = list(gazes), length, delta, global_head
        self.plans = 0
        self.encoded = []
        self.t = 0

    def encode(self, instruction):
        self.encoded.append(instruction)
        return f"lang:{instruction}"

    def gaze(self, obs, lang):
        assert lang.startswith("lang:")
        g = self.gazes[min(self.t, len(self.gazes) - 1)]
        self.t += 1
        return g

    def plan(self, obs, gaze, lang):
        self.plans += 1
        delta = np.zeros(20)
        delta[1] = self.delta  # move the left arm along y
        if not self.global_head:
            return Plan(delta)
        traj = np.repeat(obs[STATE][None].astype(np.float64), 5, axis=0)
        traj[:, 0] = self.plans * 10 + np.arange(5)  # x encodes (plan, step)
        return Plan(delta, traj, self.length)


def run(ctrl, steps, state=None):
    state = make_state() if state is None else state
    return [ctrl.step(obs_of(state)) for _ in range(steps)]


def test_fake_policy_and_robot_fit_the_protocols():
    assert isinstance(ScriptedPolicy([FAR_GAZE]), Policy)

    class Robot:
        calibration = CAL

        def observe(self):
            return {}

        def act(self, target_state):
            pass

    assert isinstance(Robot(), RobotInterface)


def test_global_mode_executes_trajectory_open_loop_then_replans_when_it_runs_out():
    policy = ScriptedPolicy([FAR_GAZE], length=3)
    ctrl = DualActionController(policy, CAL)
    ctrl.reset("grasp the red cube")
    infos = run(ctrl, 7)
    assert [i.mode for i in infos] == [GLOBAL] * 7
    assert [i.replanned for i in infos] == [True, False, False, True, False, False, True]
    assert [float(i.target[0]) for i in infos] == [10, 11, 12, 20, 21, 22, 30]
    assert policy.encoded == ["grasp the red cube"]


def test_end_effector_in_fovea_switches_to_local_and_applies_one_delta_per_step():
    # two steps looking away, then three at the left end effector, then away again
    gazes = [FAR_GAZE, FAR_GAZE, CENTRE_GAZE, CENTRE_GAZE, CENTRE_GAZE, FAR_GAZE, FAR_GAZE]
    policy = ScriptedPolicy(gazes, length=4, delta=0.01)
    ctrl = DualActionController(policy, CAL)
    ctrl.reset("thread the needle")
    state = make_state()
    infos = run(ctrl, 7, state)
    assert [i.mode for i in infos] == [GLOBAL, GLOBAL, LOCAL, LOCAL, LOCAL, GLOBAL, GLOBAL]
    assert [i.replanned for i in infos] == [True, False, True, True, True, True, False]
    for i in infos[2:5]:
        np.testing.assert_allclose(i.target[1], state[1] + 0.01, atol=1e-6)
        np.testing.assert_allclose(i.target[0], state[0], atol=1e-6)
    # back in global mode: a fresh trajectory (plan 5), not the rest of the first one
    assert [float(i.target[0]) for i in infos[5:]] == [50, 51]


def test_mode_source_overrides_the_fovea_rule():
    class Annotator:
        def __init__(self):
            self.p = iter([0.9, 0.2, 0.7])
            self.frames = []
            self.resets = 0

        def reset(self):
            self.resets += 1

        def step(self, frame):
            self.frames.append(frame)
            return next(self.p)

    ann = Annotator()
    ctrl = DualActionController(ScriptedPolicy([FAR_GAZE]), CAL, mode_source=ann)
    ctrl.reset("x")
    infos = run(ctrl, 3)
    assert [i.mode for i in infos] == [LOCAL, GLOBAL, LOCAL]
    assert [i.p_local for i in infos] == [0.9, 0.2, 0.7]
    assert ann.resets == 1
    assert set(ann.frames[0]) == {IMAGE_LEFT, IMAGE_RIGHT, STATE, "gaze"}
    assert ann.frames[0]["gaze"].shape == (4,)


def test_policy_without_global_head_acts_locally_every_step():
    policy = ScriptedPolicy([FAR_GAZE], global_head=False)
    ctrl = DualActionController(policy, CAL)
    ctrl.reset("x")
    infos = run(ctrl, 3)
    assert all(i.replanned for i in infos) and policy.plans == 3


def test_max_horizon_cuts_the_executed_trajectory():
    policy = ScriptedPolicy([FAR_GAZE], length=5)
    ctrl = DualActionController(policy, CAL, ControllerConfig(max_horizon=2))
    ctrl.reset("x")
    assert [float(i.target[0]) for i in run(ctrl, 4)] == [10, 11, 20, 21]


def test_right_gaze_is_triangulated_from_the_depth_image():
    ctrl = DualActionController(ScriptedPolicy([FAR_GAZE]), CAL)
    gaze = ctrl.stereo_gaze(obs_of(make_state(), depth_m=0.5), np.array([0.6, 0.4]))
    disparity = 100.0 * 0.063 / 0.5 / W  # f B / Z in units of the width
    np.testing.assert_allclose(gaze, [0.6, 0.4, 0.6 - disparity, 0.4], atol=1e-3)


def test_targets_keep_gripper_in_range_and_rotation_orthonormal():
    class Wild(ScriptedPolicy):
        def plan(self, obs, gaze, lang):
            delta = np.zeros(20)
            delta[3:9] = [0.3, 0.2, 0.1, 0.0, 0.5, 0.0]
            delta[9] = 5.0
            return Plan(delta)

    ctrl = DualActionController(Wild([FAR_GAZE], global_head=False), CAL)
    ctrl.reset("x")
    t = run(ctrl, 1)[0].target
    assert 0.0 <= t[9] <= 1.0
    assert np.linalg.norm(t[3:6]) == pytest.approx(1.0, abs=1e-5)
    assert float(np.dot(t[3:6], t[6:9])) == pytest.approx(0.0, abs=1e-5)


def test_drive_runs_a_robot_until_told_to_stop():
    class Robot:
        calibration = CAL

        def __init__(self):
            self.state = make_state()
            self.actions = []

        def observe(self):
            o = obs_of(self.state)
            del o[DEPTH_LEFT]
            return o

        def act(self, target_state):
            self.actions.append(target_state)
            self.state = target_state

    robot = Robot()
    ctrl = DualActionController(ScriptedPolicy([FAR_GAZE], length=2), CAL)
    infos = ctrl.drive(robot, "x", max_steps=10, on_step=lambda obs, info: len(robot.actions) == 4)
    assert len(infos) == 4 and len(robot.actions) == 4


def test_stereo_matching_recovers_depth_of_a_shifted_texture():
    rng = np.random.default_rng(0)
    left = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
    d = 9
    right = np.zeros_like(left)
    right[:, : W - d] = left[:, d:]  # a point at column c appears at c - d on the right
    z = depth_from_stereo(left, right, np.array([0.6, 0.5]), fx=100.0, baseline=0.063)
    assert z == pytest.approx(100.0 * 0.063 / d, rel=0.02)


def test_controller_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="side_frac"):
        ControllerConfig(fovea=Fovea(side_frac=0.0))


def test_fixation_hold_ignores_drift_inside_the_fovea_and_follows_a_saccade():
    # fovea side 0.2 of the width; hold within half a side: 0.1 in x, 0.1 * W / H in y
    drift = [np.array([0.5, 0.5]), np.array([0.55, 0.5]), np.array([0.59, 0.45]), np.array([0.8, 0.5]),
             np.array([0.82, 0.5])]
    held = DualActionController(ScriptedPolicy(drift), CAL, ControllerConfig(fixation_frac=0.5))
    follows = DualActionController(ScriptedPolicy(drift), CAL, ControllerConfig(fixation_frac=0))
    obs = obs_of(make_state(left_pos=(3.0, 0.0, 1.0)))
    used = [held.step(obs).gaze[:2] for _ in drift]
    np.testing.assert_allclose(used, [[0.5, 0.5]] * 3 + [[0.8, 0.5]] * 2)
    np.testing.assert_allclose([follows.step(obs).gaze[:2] for _ in drift], drift)
    held.reset("again")  # a new episode starts without a fixation
    assert held.fixation is None


def test_fixation_hold_must_be_a_sane_fraction():
    with pytest.raises(ConfigError, match="fixation_frac"):
        ControllerConfig(fixation_frac=-0.1)


def test_the_policy_is_handed_the_previous_state_and_the_last_command():
    from daa.eval.controller import PREVIOUS_COMMAND, PREVIOUS_STATE

    seen = []

    class Recorder(ScriptedPolicy):
        def plan(self, obs, gaze, lang):
            seen.append((obs[PREVIOUS_STATE].copy(), obs[PREVIOUS_COMMAND].copy()))
            return super().plan(obs, gaze, lang)

    ctrl = DualActionController(Recorder([CENTRE_GAZE], global_head=False), CAL)
    ctrl.reset("go")
    s0, s1 = make_state(), make_state(left_pos=ON_AXIS + [0.0, 0.02, 0.0])
    first = ctrl.step(obs_of(s0))
    ctrl.step(obs_of(s1))
    assert np.array_equal(seen[0][0], s0) and np.array_equal(seen[0][1], s0)  # an episode's start
    assert np.array_equal(seen[1][0], s0) and np.array_equal(seen[1][1], first.target)
    ctrl.reset("again")
    ctrl.step(obs_of(s1))
    assert np.array_equal(seen[2][0], s1)  # a new episode forgets the last one


class ChunkPolicy(ScriptedPolicy):
    """Local chunks whose step k moves the left arm's y by (plan number) * (k + 1) mm."""

    def plan(self, obs, gaze, lang):
        self.plans += 1
        chunk = np.zeros((3, 20))
        chunk[:, 1] = self.plans * 0.001 * np.arange(1, 4)
        traj = obs[STATE][None].astype(np.float64)
        return Plan(chunk[0], traj, 1, local_chunk=chunk)


def test_temporal_ensemble_blends_every_prediction_made_for_a_step():
    from daa.eval.controller import TemporalEnsemble

    ens = TemporalEnsemble(decay=0.0)
    ens.add(0, np.zeros((3, 20)))
    ens.add(1, np.ones((3, 20)))
    np.testing.assert_allclose(ens.target(1), 0.5)  # step 1: the first chunk's 0, the second's 1
    assert 0 not in ens.pending  # earlier steps are forgotten
    weighted = TemporalEnsemble(decay=np.log(3.0))  # the older weighs 3 times the newer
    weighted.add(0, np.zeros((2, 20)))
    weighted.add(1, np.ones((2, 20)))
    np.testing.assert_allclose(weighted.target(1), 0.25)


def test_local_chunks_are_blended_across_steps_and_forgotten_in_global_mode():
    # the state stays put, so the targets show the blend: step t sees chunks 1..t+1
    gazes = [CENTRE_GAZE] * 3 + [FAR_GAZE] + [CENTRE_GAZE]
    ctrl = DualActionController(ChunkPolicy(gazes), CAL, ControllerConfig(ensemble_decay=0.0))
    ctrl.reset("x")
    state = make_state()
    infos = run(ctrl, 5, state)
    assert [i.mode for i in infos] == [LOCAL, LOCAL, LOCAL, GLOBAL, LOCAL]
    y = [1000 * (float(i.target[1]) - float(state[1])) for i in infos]
    # step 0: chunk 1 step 0 (1 mm); step 1: mean(chunk 1 step 1 = 2, chunk 2 step 0 = 2);
    # step 2: mean(3, 4, 3); after the global step, chunk 5 alone (5 mm)
    np.testing.assert_allclose([y[0], y[1], y[2], y[4]], [1.0, 2.0, 10 / 3, 5.0], atol=1e-4)


def test_ensemble_decay_must_not_be_negative():
    with pytest.raises(ConfigError, match="ensemble_decay"):
        ControllerConfig(ensemble_decay=-1.0)
