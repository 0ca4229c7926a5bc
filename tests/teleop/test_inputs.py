"""The operator's input moves absolute targets: by velocity, inside the workspace."""

import numpy as np
import pytest

from daa.teleop.inputs import (
    ArmInput,
    InputError,
    OperatorInput,
    TeleopSpeeds,
    action_from_pose,
    integrate,
    parse_input,
    pose_from_state,
    toggled,
)

R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def start():
    return {"left": (np.array([-0.3, 0.36, 1.0]), R_DOWN, 1.0),
            "right": (np.array([-0.3, -0.36, 1.0]), R_DOWN, 1.0)}


def test_a_full_deflection_moves_one_arm_by_speed_times_period_and_holds_the_other():
    speeds = TeleopSpeeds(linear=0.2)
    cmd = integrate(start(), {"left": 1.0, "right": 1.0},
                    OperatorInput({"left": ArmInput(move=(1.0, 0.0, -0.5))}), 0.1, speeds)
    np.testing.assert_allclose(cmd["left"][0], [-0.28, 0.36, 0.99])
    np.testing.assert_allclose(cmd["right"][0], start()["right"][0])
    fine = integrate(start(), {"left": 1.0, "right": 1.0},
                     OperatorInput({"left": ArmInput(move=(1.0, 0, 0))}, fine=True), 0.1, speeds)
    np.testing.assert_allclose(fine["left"][0][0], -0.3 + 0.02 * speeds.fine)


def test_positions_stay_in_the_workspace_box():
    speeds = TeleopSpeeds(linear=100.0)
    cmd = integrate(start(), {"left": 1, "right": 1},
                    OperatorInput({"left": ArmInput(move=(1, 1, -1))}), 0.1, speeds)
    np.testing.assert_allclose(cmd["left"][0], [speeds.workspace_high[0], speeds.workspace_high[1],
                                                 speeds.workspace_low[2]])


def test_yaw_turns_the_gripper_about_world_z():
    speeds = TeleopSpeeds(angular=np.pi / 2)
    cmd = integrate(start(), {"left": 1, "right": 1},
                    OperatorInput({"right": ArmInput(rotate=(0, 0, 1.0))}), 1.0, speeds)
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(cmd["right"][1], Rz @ R_DOWN, atol=1e-12)


def test_a_toggled_gripper_closes_at_its_speed_and_stops_at_the_goal():
    goals = toggled({"left": 1.0, "right": 1.0}, ("left",))
    assert goals == {"left": 0.0, "right": 1.0}
    cmd, openings = start(), []
    for _ in range(6):
        cmd = integrate(cmd, goals, OperatorInput(), 0.1, TeleopSpeeds(gripper=2.5))
        openings.append(cmd["left"][2])
    np.testing.assert_allclose(openings, [0.75, 0.5, 0.25, 0.0, 0.0, 0.0])
    assert cmd["right"][2] == 1.0 and toggled(goals, ("left",))["left"] == 1.0


def test_a_pose_round_trips_through_the_action_layout():
    action = action_from_pose(start())
    back = pose_from_state(action)
    for arm in ("left", "right"):
        np.testing.assert_allclose(back[arm][0], start()[arm][0], atol=1e-6)
        np.testing.assert_allclose(back[arm][1], R_DOWN, atol=1e-6)


def test_page_messages_are_parsed_and_clipped():
    op = parse_input({"type": "input", "device": "gamepad", "seq": 7, "fine": True,
                      "arms": {"right": {"move": [2, 0, -0.5], "rotate": [0, 0, 0]}}, "toggle": ["left"]})
    assert op.arms["right"].move == (1.0, 0.0, -0.5) and op.toggle == ("left",)
    assert op.device == "gamepad" and op.seq == 7 and op.fine


@pytest.mark.parametrize("message, field", [
    ({"arms": {"middle": {}}}, "arms"),
    ({"arms": {"left": {"move": [1, 2]}}}, "left move"),
    ({"arms": {"left": {"rotate": [0, "x", 0]}}}, "left rotate"),
    ({"arms": {"left": {"move": [float("nan"), 0, 0]}}}, "left move"),
    ({"toggle": "left"}, "toggle"),
    ({"device": "joystick"}, "device"),
    ({"seq": 1.5}, "seq"),
])
def test_a_malformed_message_names_its_field(message, field):
    with pytest.raises(InputError, match=field):
        parse_input(message)
