"""Pure geometry: 6D rotations, quaternions, camera projection, stereo gaze, fovea tests.

Every function is batched over leading dimensions and accepts numpy arrays or torch
tensors, returning the same kind, so the simulator (numpy) and the networks (torch,
with gradients) share one implementation.

Conventions (see docs/dataset-format.md): rotation 6D = the first two columns of R,
column after column; quaternions are (w, x, y, z) like MuJoCo; camera frames follow
OpenCV (x right, y down, z forward); normalised image coordinates are in [0, 1] of the
width / height with the origin at the top-left corner.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np


class _LazyTorch:
    """torch, imported when a tensor first reaches a function here (its owner has imported
    it already), so the numpy paths, and the commands that use only them, never pay
    torch's second-long import."""

    def __getattr__(self, name: str):
        import torch as real

        return getattr(real, name)


torch = _LazyTorch()

Array = Any  # np.ndarray | torch.Tensor

_EPS = 1e-8


def _is_torch(x: Array) -> bool:
    real = sys.modules.get("torch")
    return real is not None and isinstance(x, real.Tensor)


def _stack(xs: list[Array], axis: int) -> Array:
    return torch.stack(xs, dim=axis) if _is_torch(xs[0]) else np.stack(xs, axis=axis)


def _cat(xs: list[Array], axis: int) -> Array:
    return torch.cat(xs, dim=axis) if _is_torch(xs[0]) else np.concatenate(xs, axis=axis)


def _norm(x: Array) -> Array:
    """Euclidean norm over the last axis, kept, floored at a tiny value so division is safe."""
    if _is_torch(x):
        return torch.linalg.vector_norm(x, dim=-1, keepdim=True).clamp_min(_EPS)
    return np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), _EPS)


def _dot(a: Array, b: Array) -> Array:
    """Dot product over the last axis, keeping it (so it broadcasts back)."""
    return (a * b).sum(-1, keepdim=True) if _is_torch(a) else (a * b).sum(-1, keepdims=True)


def _cross(a: Array, b: Array) -> Array:
    return torch.linalg.cross(a, b, dim=-1) if _is_torch(a) else np.cross(a, b)


def _as_float(x: Array) -> Array:
    if _is_torch(x):
        return x if x.is_floating_point() else x.float()
    x = np.asarray(x)
    return x if np.issubdtype(x.dtype, np.floating) else x.astype(np.float64)


# --- rotations ---------------------------------------------------------------------------


def rot6d_from_matrix(R: Array) -> Array:
    """[..., 3, 3] -> [..., 6]: the first two columns of R, column after column."""
    return _cat([R[..., :, 0], R[..., :, 1]], axis=-1)


def matrix_from_rot6d(r6: Array) -> Array:
    """[..., 6] -> [..., 3, 3] by Gram-Schmidt (Zhou et al. 2019).

    Works on raw network outputs: the two 3-vectors need not be unit or orthogonal, only
    not parallel. Columns of the result are b1, b2, b1 x b2.
    """
    r6 = _as_float(r6)
    a1, a2 = r6[..., 0:3], r6[..., 3:6]
    b1 = a1 / _norm(a1)
    b2 = a2 - _dot(b1, a2) * b1
    b2 = b2 / _norm(b2)
    b3 = _cross(b1, b2)
    return _stack([b1, b2, b3], axis=-1)


def orthonormalize_rot6d(r6: Array) -> Array:
    """[..., 6] -> [..., 6]: the nearest valid 6D rotation in the Gram-Schmidt sense."""
    return rot6d_from_matrix(matrix_from_rot6d(r6))


def orthonormalize_state(state: Array, arm_dim: int = 10, rot: slice = slice(3, 9)) -> Array:
    """[..., 20] -> [..., 20]: both arms' 6D rotation parts orthonormalised, the rest kept."""
    parts = []
    for start in range(0, state.shape[-1], arm_dim):
        arm = state[..., start : start + arm_dim]
        parts += [arm[..., : rot.start], orthonormalize_rot6d(arm[..., rot]), arm[..., rot.stop :]]
    return _cat(parts, axis=-1)


def matrix_from_quat(q: Array) -> Array:
    """[..., 4] (w, x, y, z) -> [..., 3, 3]. The quaternion need not be unit."""
    q = _as_float(q)
    q = q / _norm(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return _stack([_stack(r, axis=-1) for r in rows], axis=-2)


def quat_from_matrix(R: Array) -> Array:
    """[..., 3, 3] -> [..., 4] (w, x, y, z) with w >= 0, by Shepperd's method.

    Evaluates all four branches and picks the best-conditioned one per element, so it
    stays batched without Python branching.
    """
    R = _as_float(R)
    m00, m01, m02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    m10, m11, m12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    m20, m21, m22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    trace = m00 + m11 + m22
    # Four candidate quaternions, each exact where its leading term is large.
    cands = _stack(
        [
            _stack([1 + trace, m21 - m12, m02 - m20, m10 - m01], axis=-1),
            _stack([m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20], axis=-1),
            _stack([m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21], axis=-1),
            _stack([m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22], axis=-1),
        ],
        axis=-2,
    )  # [..., 4 candidates, 4]
    lead = _stack([1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    if _is_torch(R):
        best = lead.argmax(-1)
        q = torch.gather(cands, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
        q = q / _norm(q)
        return torch.where(q[..., :1] < 0, -q, q)
    best = lead.argmax(-1)
    q = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    q = q / _norm(q)
    return np.where(q[..., :1] < 0, -q, q)


def rot6d_from_quat(q: Array) -> Array:
    """[..., 4] (w, x, y, z) -> [..., 6]."""
    return rot6d_from_matrix(matrix_from_quat(q))


def quat_from_rot6d(r6: Array) -> Array:
    """[..., 6] -> [..., 4] (w, x, y, z)."""
    return quat_from_matrix(matrix_from_rot6d(r6))


# --- cameras -----------------------------------------------------------------------------


def transform_points(T: Array, p: Array) -> Array:
    """Apply a 4x4 homogeneous transform to points [..., 3]."""
    T = _as_float(T)
    p = _as_float(p)
    return (p[..., None, :] * T[..., :3, :3]).sum(-1) + T[..., :3, 3]


def invert_transform(T: Array) -> Array:
    """Inverse of a rigid 4x4 transform [..., 4, 4]."""
    T = _as_float(T)
    R, t = T[..., :3, :3], T[..., :3, 3]
    if _is_torch(T):
        Rt = R.transpose(-1, -2)
        out = torch.zeros_like(T)
    else:
        Rt = np.swapaxes(R, -1, -2)
        out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt * t[..., None, :]).sum(-1)
    out[..., 3, 3] = 1.0
    return out


def project_points(p_world: Array, cam_from_world: Array, K: Array) -> tuple[Array, Array]:
    """World points [..., 3] -> (pixels [..., 2], depth along the optical axis [...] in m).

    OpenCV pinhole model: u = fx * x / z + cx, v = fy * y / z + cy, with (x, y, z) the point
    in the camera frame. Points behind the camera get z <= 0; callers decide what to do.
    """
    K = _as_float(K)
    pc = transform_points(cam_from_world, p_world)
    z = pc[..., 2]
    if _is_torch(z):
        denom = torch.where(z.abs() < _EPS, torch.full_like(z, _EPS), z)
    else:
        denom = np.where(np.abs(z) < _EPS, _EPS, z)
    u = K[..., 0, 0] * pc[..., 0] / denom + K[..., 0, 2]
    v = K[..., 1, 1] * pc[..., 1] / denom + K[..., 1, 2]
    return _stack([u, v], axis=-1), z


def normalize_pixels(uv: Array, width: int, height: int) -> Array:
    """Pixels [..., 2] -> [0, 1] coordinates of the image width / height."""
    return _stack([uv[..., 0] / width, uv[..., 1] / height], axis=-1)


def denormalize_pixels(xy: Array, width: int, height: int) -> Array:
    """[0, 1] coordinates [..., 2] -> pixels."""
    return _stack([xy[..., 0] * width, xy[..., 1] * height], axis=-1)


def right_gaze_from_left(
    left_xy: Array,
    depth_m: Array,
    fx: float,
    baseline: float,
    width: int,
    fallback_depth: float | None = None,
) -> Array:
    """Right-eye gaze from the left gaze and the depth at it, for a rectified stereo pair.

    The disparity is f*B/Z pixels: x_r = x_l - f*B/Z, y_r = y_l. Where depth is missing
    (0, negative or NaN) `fallback_depth` (m) is used, or the result is NaN when it is None.

    left_xy [..., 2] normalised; depth_m [...]; returns [..., 2] normalised.
    """
    left_xy = _as_float(left_xy)
    depth_m = _as_float(depth_m)
    if _is_torch(depth_m):
        bad = ~(depth_m > 0)  # catches NaN too
        fill = float("nan") if fallback_depth is None else float(fallback_depth)
        z = torch.where(bad, torch.full_like(depth_m, fill), depth_m)
    else:
        depth_m = np.asarray(depth_m, dtype=np.float64)
        bad = ~(depth_m > 0)
        z = np.where(bad, np.nan if fallback_depth is None else fallback_depth, depth_m)
    disparity = fx * baseline / z / width  # in normalised units of the width
    return _stack([left_xy[..., 0] - disparity, left_xy[..., 1]], axis=-1)


def triangulate_gaze(
    gaze: Array,
    camera: Array,
    world_from_left: Array,
    depth_range: tuple[float, float] = (0.1, 3.0),
) -> Array:
    """The world point [..., 3] both eyes fixate, from the 4-D stereo gaze [..., 4].

    The inverse of projecting one point into a rectified pair: depth Z = f B / disparity
    (clipped to `depth_range`, so a gaze with no or negative disparity lands at its far
    end rather than at infinity), then the left ray at that depth, taken to the world.
    `camera` [7] holds the left intrinsics and the baseline: fx, fy, cx, cy (pixels),
    width, height (pixels), baseline (m); `world_from_left` [4, 4] (OpenCV camera frame).
    """
    gaze, camera = _as_float(gaze), _as_float(camera)
    fx, fy, cx, cy, width, height, baseline = (camera[..., i] for i in range(7))
    u, v = gaze[..., 0] * width, gaze[..., 1] * height
    disparity = (gaze[..., 0] - gaze[..., 2]) * width
    lo, hi = depth_range
    if _is_torch(disparity):
        z = (fx * baseline / disparity.clamp_min(fx * baseline / hi)).clamp(lo, hi)
    else:
        z = np.clip(fx * baseline / np.maximum(disparity, fx * baseline / hi), lo, hi)
    p_cam = _stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=-1)
    return transform_points(world_from_left, p_cam)


def camera_vector(calibration) -> np.ndarray:
    """The [7] `camera` argument of `triangulate_gaze` from a `StereoCalibration`."""
    c = calibration.left
    return np.array([c.fx, c.fy, c.cx, c.cy, c.width, c.height, calibration.baseline], np.float64)


def inside_fovea(point_xy: Array, gaze_xy: Array, side_frac: float, aspect: float) -> Array:
    """Whether normalised points [..., 2] lie inside the fovea window around the gaze.

    The fovea is a square of side `side_frac * width` pixels centred on the gaze (the
    paper's 256 px of a 1280-px-wide image is side_frac 0.2); `aspect` = width / height,
    so the square is side_frac wide and side_frac * aspect tall in normalised units.
    NaN gaze or points give False.
    """
    half_x = side_frac / 2
    half_y = side_frac * aspect / 2
    dx = point_xy[..., 0] - gaze_xy[..., 0]
    dy = point_xy[..., 1] - gaze_xy[..., 1]
    if _is_torch(dx):
        return (dx.abs() <= half_x) & (dy.abs() <= half_y)
    with np.errstate(invalid="ignore"):
        return (np.abs(dx) <= half_x) & (np.abs(dy) <= half_y)


def gaze_cell(gaze_xy: Array, rows: int = 18, cols: int = 32) -> Array:
    """Normalised gaze [..., 2] -> grid cell index row * cols + col; -1 where the gaze is NaN."""
    x, y = gaze_xy[..., 0], gaze_xy[..., 1]
    if _is_torch(gaze_xy):
        valid = ~(torch.isnan(x) | torch.isnan(y))
        col = (torch.nan_to_num(x) * cols).floor().clamp(0, cols - 1).long()
        row = (torch.nan_to_num(y) * rows).floor().clamp(0, rows - 1).long()
        return torch.where(valid, row * cols + col, torch.full_like(col, -1))
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    valid = ~(np.isnan(x) | np.isnan(y))
    col = np.clip(np.floor(np.nan_to_num(x) * cols), 0, cols - 1).astype(np.int64)
    row = np.clip(np.floor(np.nan_to_num(y) * rows), 0, rows - 1).astype(np.int64)
    return np.where(valid, row * cols + col, -1)


def cell_center(index: Array, rows: int = 18, cols: int = 32) -> Array:
    """Grid cell index [...] -> normalised centre [..., 2] of that cell."""
    if _is_torch(index):
        row, col = torch.div(index, cols, rounding_mode="floor"), index % cols
        return torch.stack([(col.float() + 0.5) / cols, (row.float() + 0.5) / rows], dim=-1)
    index = np.asarray(index)
    row, col = index // cols, index % cols
    return np.stack([(col + 0.5) / cols, (row + 0.5) / rows], axis=-1)


def matrix_from_rotvec(v: Array) -> Array:
    """Rotation matrices [..., 3, 3] of rotation vectors [..., 3] (axis times angle, rad),
    by Rodrigues' formula: R = I + sin(a) K + (1 - cos(a)) K^2 with K the axis' cross matrix."""
    v = np.asarray(v, np.float64)
    angle = np.linalg.norm(v, axis=-1)[..., None, None]
    axis = v / np.maximum(angle[..., 0], _EPS)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    K = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                  np.stack([-y, x, zero], -1)], -2)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def rotvec_from_matrix(R: Array) -> Array:
    """Rotation vectors [..., 3] (axis times angle in [0, pi], rad) of rotation matrices
    [..., 3, 3]: the inverse of `matrix_from_rotvec` (robots such as the UR take poses so)."""
    q = np.asarray(quat_from_matrix(np.asarray(R, np.float64)))
    q = np.where(q[..., :1] < 0, -q, q)  # w >= 0: the angle is in [0, pi]
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    return q[..., 1:] * np.where(s > _EPS, angle / np.maximum(s, _EPS), 2.0)


def rotation_between(a: Array, b: Array) -> np.ndarray:
    """The smallest rotation (3, 3) that turns unit vector `a` onto unit vector `b`; for
    opposite vectors, a half turn about an axis normal to `a` (one of many)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < _EPS:
        if c > 0:
            return np.eye(3)
        normal = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return matrix_from_rotvec(np.pi * normal / np.linalg.norm(normal))
    return matrix_from_rotvec(axis / s * np.arctan2(s, c))
