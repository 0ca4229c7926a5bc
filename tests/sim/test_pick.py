"""The pick group: thin objects, the fingers fitted for them, and the physics they rely on."""

import numpy as np
import pytest

import daa.sim
from daa.data.schema import ARM_OFFSET, GRIPPER
from daa.geometry import rot6d_from_matrix
from daa.sim.scene import R_DOWN, TABLE_TOP_Z
from daa.sim.tasks import get_task
from daa.sim.tasks.pick import NOVEL_METALS, NOVEL_THIN, THIN_SHAPES, opening_for
from daa.sim.variations import Variation


def test_thin_objects_are_within_the_papers_limits():
    """A coin is at most 3 mm thick, a card at most 2 mm; the novel set is a new shape or colour."""
    pick = get_task("pick")
    for seed in range(200):
        train = pick.sample(np.random.default_rng(seed), Variation()).objects["object"]
        thickness = 2 * train["size"][-1]
        assert thickness <= {"coin": 0.003, "card": 0.002}[train["shape"]] + 1e-12
        assert train["shape"] not in NOVEL_THIN and train["colour"] not in NOVEL_METALS + ("purple", "pink")
        novel = pick.sample(np.random.default_rng(seed), Variation(object_set="novel")).objects["object"]
        assert novel["shape"] in NOVEL_THIN or novel["colour"] in NOVEL_METALS + ("purple", "pink")
        assert 2 * novel["size"][-1] <= 0.003 + 1e-12


def test_opening_for_is_monotonic_and_spans_the_gripper():
    widths = np.linspace(0.0, 0.12, 50)
    openings = [opening_for(w) for w in widths]
    assert np.all(np.diff(openings) >= 0)
    assert openings[0] == 0.0 and openings[-1] == 1.0
    assert set(THIN_SHAPES) == {"coin", "card", "token"}


@pytest.fixture(scope="module")
def pick_env():
    env = daa.sim.make("pick", height=36, width=64, depth=False)
    yield env
    env.close()


@pytest.mark.parametrize("seed", [2, 0])  # a coin, a card
def test_a_thin_object_rests_on_the_table_instead_of_sinking(pick_env, seed):
    pick_env.reset(seed=seed)
    scene = pick_env.unwrapped.scene
    half = scene.spec.objects["object"]["size"][-1]
    hold = pick_env.unwrapped.state()
    for _ in range(5):
        pick_env.step(hold)
    pos, R = scene.body_pose("object")
    assert abs(pos[2] - (TABLE_TOP_Z + half)) < 0.0003 and R[2, 2] > 0.999


@pytest.fixture(scope="module")
def pick_env_700():
    env = daa.sim.make("pick", height=36, width=64, depth=False, controller_kp=700.0)
    yield env
    env.close()


def test_fingertips_pressed_on_the_table_slide_closed(pick_env_700):
    """Low fingertip-table friction: pads pressed onto the table slide closed along it, as
    the pick expert needs; with the table's own friction they stick, dig in, then snap.
    On the arm the press was tuned for (kp 700). At the default kp 2500 the same 2.5 mm
    press is firmer: the pads dip up to 1.6 mm and close 0.07 in these 12 steps, not 0.1;
    the pick expert still succeeds there (24 of 24 demonstrations, 6 of 6 held-out seeds)."""
    pick_env = pick_env_700
    pick_env.reset(seed=0)
    env = pick_env.unwrapped
    arm = "left" if env.episode_spec.arm == "right" else "right"  # the idle arm, away from the object
    o = ARM_OFFSET[arm]
    action = env.state().copy()
    site = env.scene.eef_pose(arm)[0]
    action[o : o + 3] = (site[0], site[1], TABLE_TOP_Z + 0.03)
    action[o + 3 : o + 9] = rot6d_from_matrix(R_DOWN)
    action[o + GRIPPER] = 0.5
    for _ in range(12):
        pick_env.step(action)
    edges, openings = [], []
    for k in range(12):
        above = env.scene.fingertip_height(arm) - TABLE_TOP_Z
        action[o + 2] = env.scene.eef_pose(arm)[0][2] - above - 0.0025  # 2.5 mm into the table
        action[o + GRIPPER] = max(0.0, 0.5 - 0.05 * k)
        pick_env.step(action)
        edges.append(env.scene.fingertip_height(arm) - TABLE_TOP_Z)
        openings.append(env.scene.gripper_opening(arm))
    assert np.all(np.abs(edges[3:]) < 0.001)  # on the table, not digging in
    assert openings[-1] < openings[2] - 0.1  # and closing


def test_the_wrist_yaw_that_closes_across_a_card_is_continuous_over_the_sampled_yaws():
    """Nearby card yaws get nearby wrist rotations (no pi jump inside the sampled +-pi/4),
    and every one closes along the card's x axis."""
    from daa.sim.tasks.common import close_across_x, rot_z

    yaws = np.linspace(-np.pi / 4, np.pi / 4, 91)
    grips = [close_across_x(rot_z(y)) for y in yaws]
    for a, b in zip(grips, grips[1:], strict=False):
        step = np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1)))
        assert step < 2.0  # one degree of object yaw -> one degree of wrist
    for y, R in zip(yaws, grips, strict=True):
        closing = R @ np.linalg.inv(R_DOWN) @ np.array([0.0, 1.0, 0.0])
        assert abs(abs(closing @ np.array([np.cos(y), np.sin(y), 0.0])) - 1) < 1e-9
