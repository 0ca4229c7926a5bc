"""The dual UR5e backend at the library boundary: frames converted both ways, every command
limited before it is sent, paced at 10 Hz, stopped by the watchdog, logged in a dry run;
the stereo camera split from side-by-side frames. (No arm is reachable here.)"""

import io
import json

import numpy as np
import pytest

from daa.deploy.safety import ArmLimits
from daa.deploy.ur5e import (
    DryRunArm,
    DualUR5e,
    DualUR5eConfig,
    base_pose,
    robotiq_position,
    world_pose,
)
from daa.geometry import matrix_from_rotvec, rot6d_from_matrix

R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def base(x, y, yaw):
    T = np.eye(4)
    T[:3, :3] = matrix_from_rotvec(np.array([0.0, 0.0, yaw]))
    T[:3, 3] = (x, y, 0.8)
    return T


def test_world_and_base_poses_convert_both_ways():
    T = base(-0.6, 0.4, 0.7)
    p, R = np.array([-0.2, 0.3, 1.0]), R_DOWN
    pose6 = base_pose(T, p, R)
    back_p, back_R = world_pose(T, pose6)
    np.testing.assert_allclose(back_p, p, atol=1e-12)
    np.testing.assert_allclose(back_R, R, atol=1e-12)
    np.testing.assert_allclose(base_pose(np.eye(4), p, np.eye(3)), [*p, 0, 0, 0], atol=1e-12)
    assert robotiq_position(1.0) == 0 and robotiq_position(0.0) == 255 and robotiq_position(2) == 0


class FakeCamera:
    def read(self):
        return np.zeros((36, 64, 3), np.uint8), np.ones((36, 64, 3), np.uint8)

    def close(self):
        pass


def rig(log=None, limits=None):
    from daa.sim.camera import StereoRig, calibration

    frames = {"left": base(-0.6, 0.5, 0.0), "right": base(-0.6, -0.5, 0.0)}
    home = {"left": np.array([-0.3, 0.36, 1.06]), "right": np.array([-0.3, -0.36, 1.06])}
    arms = {a: DryRunArm(a, base_pose(frames[a], home[a], R_DOWN), log) for a in frames}
    now = [0.0]
    config = DualUR5eConfig(calibration(StereoRig(), 64, 36), frames,
                            limits or {a: ArmLimits(max_speed=0.2, max_acceleration=10.0) for a in frames})
    robot = DualUR5e(config, arms, FakeCamera(), clock=lambda: now[0],
                     sleep=lambda s: now.__setitem__(0, now[0] + s))
    return robot, arms, now, home


def state_of(home, left_offset=(0.0, 0.0, 0.0)):
    s = np.zeros(20, np.float32)
    for arm, o in (("left", 0), ("right", 10)):
        s[o : o + 3] = home[arm] + (np.asarray(left_offset) if arm == "left" else 0)
        s[o + 3 : o + 9] = rot6d_from_matrix(R_DOWN)
        s[o + 9] = 1.0
    return s


def test_the_robot_reports_the_dataset_state_and_sends_limited_paced_commands():
    log = io.StringIO()
    robot, arms, now, home = rig(log)
    obs = robot.observe()
    np.testing.assert_allclose(obs["observation.state"], state_of(home), atol=1e-6)
    assert obs["observation.images.left"].shape == (36, 64, 3)
    robot.act(state_of(home, (0.5, 0.0, 0.0)))  # half a metre in one step: far too fast
    p, _ = world_pose(robot.config.world_from_base["left"], arms["left"].tcp_pose())
    np.testing.assert_allclose(p, home["left"] + [0.02, 0, 0], atol=1e-9)  # 0.2 m/s x 0.1 s
    assert now[0] == pytest.approx(0.1)  # paced at the control period
    robot.act(state_of(home, (0.5, 0.0, 0.0)))
    assert now[0] == pytest.approx(0.2)
    lines = [json.loads(line) for line in log.getvalue().splitlines()]
    assert [(x["arm"], x["command"]) for x in lines[:4]] == [("left", "servoL"), ("left", "gripper"),
                                                            ("right", "servoL"), ("right", "gripper")]
    np.testing.assert_allclose(robot.observe()["observation.state"][:3], home["left"] + [0.04, 0, 0], atol=1e-6)


def test_the_watchdog_stops_both_arms_when_commands_stop_coming():
    robot, arms, now, home = rig()
    robot.observe()
    robot.act(state_of(home))
    now[0] += 0.1
    assert not robot.watchdog.check()
    now[0] += 0.3
    assert robot.watchdog.check()
    assert all(arms[a].commands[-1][0] == "servoStop" for a in arms)


def test_a_side_by_side_video_splits_into_the_two_eyes(tmp_path):
    from daa.data.video import encode_video
    from daa.deploy.camera import SideBySideCamera

    frames = np.zeros((3, 72, 256, 3), np.uint8)
    frames[:, :, :128] = (200, 30, 30)  # left eye red, right eye blue
    frames[:, :, 128:] = (30, 30, 200)
    encode_video(tmp_path / "stereo.mp4", frames, fps=10)
    cam = SideBySideCamera(tmp_path / "stereo.mp4", width=64, height=36)
    for _ in range(4):  # a file starts over at its end
        left, right = cam.read()
    assert left.shape == right.shape == (36, 64, 3)
    assert left[..., 0].mean() > 150 > left[..., 2].mean() and right[..., 2].mean() > 150 > right[..., 0].mean()
    cam.close()


def test_a_dry_run_of_the_rig_drives_a_served_policy_and_logs_every_command(run, tmp_path, capsys):
    from daa.cli import main
    from daa.data.video import encode_video
    from daa.deploy.server import serving_in_thread
    from daa.eval.agents import AgentSpec, build_agent
    from daa.sim.camera import StereoRig, calibration

    encode_video(tmp_path / "stereo.mp4", np.full((2, 36, 128, 3), 90, np.uint8), fps=10)
    frames = {"left": base(-0.6, 0.5, 0.0), "right": base(-0.6, -0.5, 0.0)}
    rig = {"calibration": calibration(StereoRig(), 64, 36).to_dict(), "camera": str(tmp_path / "stereo.mp4"),
           "arms": {a: {"host": "10.0.0.1", "world_from_base": frames[a].tolist(),
                        "start": [-0.3, 0.36 if a == "left" else -0.36, 1.06],
                        "limits": {"max_speed": 0.1}} for a in frames}}
    (tmp_path / "rig.json").write_text(json.dumps(rig))
    log = tmp_path / "commands.jsonl"
    with serving_in_thread("tiny", build_agent(AgentSpec("tiny", "daa", str(run)), "cpu").policy) as server:
        assert main(["robot", "--rig", str(tmp_path / "rig.json"), "--server", server.url,
                     "--instruction", "grasp the cube", "--horizon", "5", "--dry-run", "--log", str(log)]) == 0
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    servo = [x for x in lines if x["command"] == "servoL"]
    assert len(servo) == 10 and lines[-1]["command"] == "servoStop"  # 5 steps x 2 arms, then stop
    left = [np.array(x["values"][:3]) for x in servo if x["arm"] == "left"]
    assert all(np.linalg.norm(b - a) <= 0.1 * 0.1 + 1e-9 for a, b in zip(left, left[1:], strict=False))
    assert "5 steps, 0 held" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{}")
    assert main(["robot", "--rig", str(tmp_path / "bad.json"), "--server", server.url,
                 "--instruction", "x", "--dry-run"]) == 1
