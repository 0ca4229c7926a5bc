"""Deployment: a trained policy served to robots (`daa serve`) and the client a robot
process imports; `daa.sim.robot.SimRobot` is the first robot behind `RobotInterface`."""
