"""gym-aloha's two bimanual tasks (transfer cube, insertion) in daa's observation schema and
commanded-target action space: a benchmark this project did not write (docs/aloha.md).

The physics, the arms, the objects, their initial draws and the success tests are
gym-aloha's (`gym_aloha.tasks.sim`); what is ours is the interface: a stereo head camera,
20-D end-effector states and targets at 10 Hz (turned into gym-aloha's 50 Hz joint targets
by inverse kinematics), and scripted experts with gaze and dual-action labels.
"""
