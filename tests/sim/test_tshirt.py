"""The t-shirt group: a flex shirt with sleeves, folded in half by both hands at once."""

import numpy as np
import pytest

import daa.geometry
import daa.sim
from daa.sim.tasks import tshirt


def test_the_shirt_has_a_body_and_two_sleeves_by_its_collar_and_is_one_surface():
    rest, index = tshirt.rest_shape()
    sleeves = [rc for rc in index if not tshirt.is_body(rc[1])]
    assert len(rest) == tshirt.BODY_ROWS * tshirt.BODY_COLS + 2 * tshirt.SLEEVE_ROWS * tshirt.SLEEVE_COLS
    assert {row for row, _ in sleeves} == set(range(tshirt.BODY_ROWS - tshirt.SLEEVE_ROWS, tshirt.BODY_ROWS))
    assert np.abs(rest[:, 1]).max() == pytest.approx(tshirt.BODY_HALF_WIDTH + tshirt.SLEEVE_COLS * tshirt.SLEEVE_SPACING)
    tris = np.array(tshirt.triangles())
    assert set(np.unique(tris)) == set(range(len(rest)))  # every vertex is in the surface
    # every triangle is a half of a square of neighbours, none spans the gap under a sleeve
    sides = np.linalg.norm(rest[tris] - rest[np.roll(tris, 1, axis=1)], axis=-1)
    assert sides.max() < 1.5 * max(2 * tshirt.BODY_HALF_WIDTH / (tshirt.BODY_COLS - 1),
                                   2 * tshirt.BODY_HALF_LENGTH / (tshirt.BODY_ROWS - 1))
    hem = tshirt.hem_corners()
    assert rest[hem["left"], 1] > 0 > rest[hem["right"], 1] and rest[hem["left"], 0] < 0  # near, by each arm


def test_the_fold_measure_is_zero_folded_and_large_flat():
    rest, _ = tshirt.rest_shape()
    folded = rest.copy()
    folded[:, 0] = np.abs(folded[:, 0])  # the hem half laid onto the collar half
    assert tshirt.fold_error(folded) == pytest.approx(0.0, abs=1e-12)
    assert tshirt.fold_error(rest) > 2 * tshirt.FOLD_TOL


def test_a_laid_flat_shirt_is_not_folded_and_distractors_keep_off_it():
    env = daa.sim.make("t-shirt", height=36, width=64, depth=False)
    try:
        for seed in range(3):
            env.reset(seed=seed, options={"clutter": "some"})
            spec, scene = env.unwrapped.episode_spec, env.unwrapped.scene
            assert not env.unwrapped.success()
            centre, quat = spec.poses["shirt"]
            R = daa.geometry.matrix_from_quat(quat)
            local = (scene.flex_vertices("shirt") - centre) @ R
            assert np.abs(local[:, :2] - tshirt.rest_shape()[0][:, :2]).max() < 0.01  # it lies as built
            for d in spec.extra["clutter"]:
                xy = (R.T @ (np.array([*d["position"], centre[2]]) - centre))[:2]
                assert np.linalg.norm(tshirt.rest_shape()[0][:, :2] - xy, axis=1).min() > 0.03
    finally:
        env.close()

