"""Damped least-squares inverse kinematics of one arm's grip site (pure: reads a scratch
MjData, never the simulation's)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from daa import geometry


@dataclass(frozen=True)
class IKConfig:
    """How hard the solver tries."""

    iterations: int = 40
    """Gauss-Newton steps at most per solve."""
    damping: float = 0.03
    """Levenberg-Marquardt damping: bounded steps near singular configurations."""
    rotation_weight: float = 0.25
    """Metres of position error one radian of orientation error counts as."""
    tolerance: float = 1e-4
    """Stop once the weighted error norm is below this (m)."""


def solve(model: mujoco.MjModel, scratch: mujoco.MjData, site: int, qpos_ids: np.ndarray,
          dof_ids: np.ndarray, target_pos: np.ndarray, target_R: np.ndarray, q_start: np.ndarray,
          config: IKConfig = IKConfig()) -> tuple[np.ndarray, float]:
    """Joint positions that put `site` at (target_pos, target_R), starting from `q_start`
    and kept inside the joints' limits; returns (q, the remaining position error in m).
    `scratch` holds the rest of the robot's configuration and is overwritten."""
    q = np.array(q_start, float)
    lo, hi = model.jnt_range[model.dof_jntid[dof_ids]].T
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    w = config.rotation_weight
    for _ in range(config.iterations):
        scratch.qpos[qpos_ids] = q
        mujoco.mj_kinematics(model, scratch)
        mujoco.mj_comPos(model, scratch)
        e_pos = target_pos - scratch.site_xpos[site]
        e_rot = geometry.rotvec_from_matrix(target_R @ scratch.site_xmat[site].reshape(3, 3).T)  # world frame
        err = np.concatenate([e_pos, w * e_rot])
        if np.linalg.norm(err) < config.tolerance:
            break
        mujoco.mj_jacSite(model, scratch, jacp, jacr, site)
        J = np.vstack([jacp[:, dof_ids], w * jacr[:, dof_ids]])
        dq = J.T @ np.linalg.solve(J @ J.T + config.damping**2 * np.eye(6), err)
        q = np.clip(q + dq, lo, hi)
    scratch.qpos[qpos_ids] = q
    mujoco.mj_kinematics(model, scratch)
    return q, float(np.linalg.norm(target_pos - scratch.site_xpos[site]))
