"""The simulator behind `RobotInterface`: the loop that evaluates is the loop that drives a robot."""

import numpy as np
import pytest


def test_the_simulator_is_a_robot_the_controller_drives_to_the_experts_success(grasp_env):
    from daa.eval.controller import DualActionController, RobotInterface
    from daa.eval.policies import ExpertPolicy
    from daa.sim.robot import SimRobot

    robot = SimRobot(grasp_env)
    assert isinstance(robot, RobotInterface)
    robot.reset(3)
    ctrl = DualActionController(ExpertPolicy(grasp_env.unwrapped, np.random.default_rng([3, 7])),
                                robot.calibration)
    infos = ctrl.drive(robot, robot.instruction, 120, on_step=lambda obs, info: robot.done)
    assert robot.success() and robot.done and 0 < len(infos) < 120
    with pytest.raises(Exception, match="reset"):
        robot.act(infos[-1].target)


def test_a_target_the_simulator_refuses_ends_the_episode_with_its_error(grasp_env):
    from daa.sim.robot import SimRobot

    robot = SimRobot(grasp_env)
    robot.reset(3)
    robot.act(np.full(20, np.nan))
    assert robot.done and "finite" in str(robot.error)
    robot.reset(3)
    assert not robot.done and robot.error is None
