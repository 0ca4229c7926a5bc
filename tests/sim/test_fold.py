"""The fold group: a flex cloth folded in half by both hands at once."""

import numpy as np
import pytest

import daa.geometry
import daa.sim
from daa.sim.experts import rollout
from daa.sim.tasks import fold as fold_task


def flat_grid(half: float = fold_task.CLOTH_HALF) -> np.ndarray:
    g = fold_task.GRID
    u = np.linspace(-half, half, g)
    return np.array([[u[ix], u[iy], 0.8] for ix in range(g) for iy in range(g)])


def test_the_fold_measure_is_zero_folded_and_large_flat():
    flat = flat_grid()
    folded = flat.copy()
    folded[:, 0] = np.abs(folded[:, 0])  # the near half laid onto the far half
    assert fold_task.fold_error(folded) == pytest.approx(0.0, abs=1e-12)
    assert fold_task.fold_error(flat) > 2 * fold_task.FOLD_TOL
    c = fold_task.corners(flat)
    assert c["near left"][0] < 0 < c["near left"][1] and c["far right"][0] > 0 > c["far right"][1]


def test_distractors_keep_off_the_cloth():
    env = daa.sim.make("fold", height=36, width=64, depth=False)
    try:
        for seed in range(4):
            env.reset(seed=seed, options={"clutter": "some"})
            spec = env.unwrapped.episode_spec
            centre, quat = spec.poses["cloth"]
            R = daa.geometry.matrix_from_quat(quat)
            for d in spec.extra["clutter"]:
                local = R.T @ (np.array([*d["position"], centre[2]]) - centre)
                assert np.abs(local[:2]).max() > fold_task.CLOTH_HALF  # outside the square
    finally:
        env.close()


def test_the_expert_folds_with_both_hands_and_one_hand_alone_does_not(monkeypatch):
    env = daa.sim.make("fold", height=36, width=64, depth=False)
    try:
        _, folded = rollout(env, 2)
        scene = env.unwrapped.scene
        assert folded and fold_task.fold_error(scene.flex_vertices("cloth")) < fold_task.FOLD_TOL
        plan = fold_task.FoldExpert.plan

        def right_hand_only(self):
            phases = plan(self)
            for p in phases:
                if p.name.startswith("fold"):  # the left hand keeps pinching its corner where it is
                    p.targets = (lambda t: lambda: {**t(), "left": self.command["left"]})(p.targets)
            return phases

        monkeypatch.setattr(fold_task.FoldExpert, "plan", right_hand_only)
        _, half = rollout(env, 2)
        assert not half and fold_task.fold_error(env.unwrapped.scene.flex_vertices("cloth")) > fold_task.FOLD_TOL
    finally:
        env.close()
