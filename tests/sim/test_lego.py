"""The lego group is a press fit: the brick seats only over the studs, within millimetres."""

import mujoco
import numpy as np
import pytest

import daa.sim
from daa.data.schema import STATE
from daa.sim.tasks import lego
from daa.sim.tasks.base import yaw_quat
from daa.sim.tasks.common import rot_z


def test_seated_needs_the_brick_down_over_the_studs_and_upright():
    base, R = np.array([0.0, 0.1, 0.8]), rot_z(0.3)
    down = base + np.array([0.0, 0.0, lego.SEATED])
    assert lego.seated(down, R, base, R)
    assert lego.seated(down, rot_z(0.3 + np.pi / 2), base, R)  # a square brick: a quarter turn fits
    on_studs = down + np.array([0.0, 0.0, 2 * lego.STUD_HALF[2]])
    assert not lego.seated(on_studs, R, base, R)
    tilted = R @ np.array([[1.0, 0, 0], [0, np.cos(0.2), -np.sin(0.2)], [0, np.sin(0.2), np.cos(0.2)]])
    assert not lego.seated(down, tilted, base, R)


@pytest.mark.parametrize(("shift", "turn", "seats"), [
    (0.001, 0.0, True),  # inside the 1.5 mm clearance
    (0.004, 0.0, False),  # a wall lands on the studs
    (0.0, np.radians(10), False),  # turned: the studs' corners hit the walls
])
def test_a_dropped_brick_seats_only_within_the_clearance(shift, turn, seats):
    env = daa.sim.make("lego", height=36, width=64, depth=False)
    try:
        obs, _ = env.reset(seed=2)
        scene = env.unwrapped.scene
        base, R_base = scene.body_pose("base")
        yaw = float(np.arctan2(R_base[1, 0], R_base[0, 0])) + turn
        pos = base + R_base @ np.array([shift, 0.0, lego.SEATED + 2 * lego.STUD_HALF[2] + 0.002])  # above the studs
        m, d = scene.mj_model, scene.mj_data
        joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, scene.objects["brick"].joints[0])
        adr = m.jnt_qposadr[joint]
        d.qpos[adr:adr + 7] = np.concatenate([pos, yaw_quat(yaw)])
        d.qvel[m.jnt_dofadr[joint]:m.jnt_dofadr[joint] + 6] = 0.0
        mujoco.mj_forward(m, d)
        hold = obs[STATE].copy()  # the arms stay where they are, far from the brick
        for _ in range(15):
            obs, *_ = env.step(hold)
        brick, R_brick = scene.body_pose("brick")
        assert lego.seated(brick, R_brick, base, R_base) == seats
        if not seats:  # held up on a stud (flat or tilted), not merely off-centre
            assert (brick - base)[2] > lego.SEATED + 0.003
    finally:
        env.close()
