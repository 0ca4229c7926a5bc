"""Geometry against hand computations, in numpy and torch."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from daa import geometry as g


def rot_z(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def random_rotations(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return g.matrix_from_quat(q)


def test_rot6d_is_first_two_columns_column_after_column():
    R = rot_z(math.pi / 2)  # x -> y, y -> -x
    np.testing.assert_allclose(g.rot6d_from_matrix(R), [0, 1, 0, -1, 0, 0], atol=1e-12)


def test_rot6d_round_trip_numpy_and_torch():
    R = random_rotations(64)
    np.testing.assert_allclose(g.matrix_from_rot6d(g.rot6d_from_matrix(R)), R, atol=1e-9)
    Rt = torch.from_numpy(R)
    back = g.matrix_from_rot6d(g.rot6d_from_matrix(Rt))
    assert isinstance(back, torch.Tensor)
    torch.testing.assert_close(back, Rt, atol=1e-9, rtol=0)


def test_gram_schmidt_makes_a_rotation_from_raw_outputs():
    raw = np.random.default_rng(1).normal(size=(100, 6)) * 3
    R = g.matrix_from_rot6d(raw)
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), eye, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    # the first column keeps the direction of the first raw vector
    a1 = raw[:, :3] / np.linalg.norm(raw[:, :3], axis=-1, keepdims=True)
    np.testing.assert_allclose(R[:, :, 0], a1, atol=1e-9)


def test_gram_schmidt_has_gradients():
    raw = torch.randn(4, 6, requires_grad=True)
    g.orthonormalize_rot6d(raw).sum().backward()
    assert raw.grad is not None and torch.isfinite(raw.grad).all()


def test_quaternion_of_known_rotation():
    q = g.quat_from_matrix(rot_z(math.pi / 2))
    np.testing.assert_allclose(q, [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)], atol=1e-12)
    np.testing.assert_allclose(g.matrix_from_quat(np.array([1.0, 0, 0, 0])), np.eye(3))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_quaternion_round_trip(values):
    q = np.asarray(values) / np.linalg.norm(values)
    q = np.where(q[0] < 0, -q, q)
    back = g.quat_from_matrix(g.matrix_from_quat(q))
    # q and -q are the same rotation; w >= 0 fixes the sign except at w == 0
    assert np.allclose(back, q, atol=1e-7) or np.allclose(back, -q, atol=1e-7)


def test_quat_from_matrix_torch_matches_numpy():
    R = random_rotations(32, seed=3)
    np.testing.assert_allclose(
        g.quat_from_matrix(torch.from_numpy(R)).numpy(), g.quat_from_matrix(R), atol=1e-9
    )


def test_orthonormalize_state_touches_only_rotations():
    s = np.random.default_rng(2).normal(size=(5, 20))
    out = g.orthonormalize_state(s)
    for arm in (0, 10):
        np.testing.assert_array_equal(out[:, arm : arm + 3], s[:, arm : arm + 3])
        np.testing.assert_array_equal(out[:, arm + 9], s[:, arm + 9])
        R = g.matrix_from_rot6d(out[:, arm + 3 : arm + 9])
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_projection_by_hand():
    K = np.array([[500.0, 0, 320], [0, 500.0, 180], [0, 0, 1]])
    cam_from_world = np.eye(4)
    cam_from_world[:3, 3] = [0.0, 0.0, 1.0]  # world origin 1 m in front of the camera
    uv, z = g.project_points(np.array([[0.1, -0.2, 1.0]]), cam_from_world, K)
    # camera-frame point (0.1, -0.2, 2.0): u = 500*0.05+320, v = 500*(-0.1)+180
    np.testing.assert_allclose(uv, [[345.0, 130.0]])
    np.testing.assert_allclose(z, [2.0])


def test_invert_transform():
    T = np.eye(4)
    T[:3, :3] = random_rotations(1, seed=5)[0]
    T[:3, 3] = [0.3, -1.0, 2.0]
    np.testing.assert_allclose(g.invert_transform(T) @ T, np.eye(4), atol=1e-12)


def test_right_gaze_triangulation_on_a_synthetic_stereo_pair():
    fx, B, W, H = 400.0, 0.063, 640, 360
    K = np.array([[fx, 0, W / 2], [0, fx, H / 2], [0, 0, 1]])
    left_from_world = np.eye(4)
    right_from_world = np.eye(4)
    right_from_world[0, 3] = -B  # the right camera sits B to the right of the left one
    p = np.array([[0.05, 0.02, 0.8], [-0.1, 0.1, 1.5]])
    uv_l, z = g.project_points(p, left_from_world, K)
    uv_r, _ = g.project_points(p, right_from_world, K)
    xy_r = g.right_gaze_from_left(g.normalize_pixels(uv_l, W, H), z, fx, B, W)
    np.testing.assert_allclose(xy_r, g.normalize_pixels(uv_r, W, H), atol=1e-12)


def test_right_gaze_fallback_where_depth_is_missing():
    xy = np.array([[0.5, 0.5], [0.5, 0.5]])
    depth = np.array([0.0, np.nan])
    assert np.isnan(g.right_gaze_from_left(xy, depth, 400.0, 0.063, 640)[:, 0]).all()
    out = g.right_gaze_from_left(xy, depth, 400.0, 0.063, 640, fallback_depth=1.0)
    np.testing.assert_allclose(out[:, 0], 0.5 - 400 * 0.063 / 640)
    np.testing.assert_allclose(out[:, 1], 0.5)


@pytest.mark.parametrize("module", [np, torch])
def test_triangulate_gaze_inverts_projecting_one_point_into_both_eyes(module):
    fx, fy, B, W, H = 400.0, 380.0, 0.063, 640, 360
    K = np.array([[fx, 0, 300.0], [0, fy, 170.0], [0, 0, 1]])
    # a tilted head camera: world_from_left is a rotation about x plus an offset
    c, s = np.cos(0.9), np.sin(0.9)
    world_from_left = np.array([[1, 0, 0, 0.1], [0, c, -s, -0.4], [0, s, c, 1.2], [0, 0, 0, 1.0]])
    left_in_right = np.eye(4)
    left_in_right[0, 3] = -B  # the right camera sits B to the right of the left one
    p = g.transform_points(world_from_left, np.array([[0.05, 0.02, 0.8], [-0.1, 0.1, 0.5]]))
    left_from_world = g.invert_transform(world_from_left)
    uv_l, _ = g.project_points(p, left_from_world, K)
    uv_r, _ = g.project_points(p, left_in_right @ left_from_world, K)
    gaze = np.concatenate([g.normalize_pixels(uv_l, W, H), g.normalize_pixels(uv_r, W, H)], -1)
    camera = np.array([fx, fy, 300.0, 170.0, W, H, B])
    out = g.triangulate_gaze(module.asarray(gaze), module.asarray(camera), module.asarray(world_from_left))
    np.testing.assert_allclose(np.asarray(out), p, atol=1e-9)
    # no disparity (a gaze "at infinity") stays at the far end of the depth range
    same = gaze.copy()
    same[:, 2] = same[:, 0]
    far = g.triangulate_gaze(same, camera, world_from_left, depth_range=(0.1, 2.0))
    depth = g.transform_points(left_from_world, far)[:, 2]
    np.testing.assert_allclose(depth, 2.0)


def test_inside_fovea_square_in_pixels():
    # 640x360 image, side 0.2 => 128 px square: +-64 px in x (0.1) and +-64 px in y (0.1778)
    gaze = np.array([0.5, 0.5])
    pts = np.array(
        [[0.59, 0.5], [0.61, 0.5], [0.5, 0.5 + 63 / 360], [0.5, 0.5 + 65 / 360], [np.nan, 0.5]]
    )
    np.testing.assert_array_equal(
        g.inside_fovea(pts, gaze, 0.2, 640 / 360), [True, False, True, False, False]
    )
    t = g.inside_fovea(torch.tensor(pts), torch.tensor(gaze), 0.2, 640 / 360)
    assert t.tolist() == [True, False, True, False, False]


@pytest.mark.parametrize("module", [np, torch])
def test_gaze_cell_and_centre(module):
    xy = (
        module.asarray([[0.0, 0.0], [0.999, 0.999], [0.5, 0.25], [float("nan"), 0.5]])
        if module is np
        else torch.tensor([[0.0, 0.0], [0.999, 0.999], [0.5, 0.25], [float("nan"), 0.5]])
    )
    cells = g.gaze_cell(xy, 18, 32)
    assert [int(c) for c in cells] == [0, 18 * 32 - 1, 4 * 32 + 16, -1]
    centre = g.cell_center(cells[:3], 18, 32)
    np.testing.assert_allclose(
        np.asarray(centre), [[0.5 / 32, 0.5 / 18], [31.5 / 32, 17.5 / 18], [16.5 / 32, 4.5 / 18]]
    )


def test_rotvec_of_a_quarter_turn_about_z_and_of_zero():
    from daa.geometry import matrix_from_rotvec

    R = matrix_from_rotvec(np.array([0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(R @ np.array([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(matrix_from_rotvec(np.zeros(3)), np.eye(3), atol=1e-12)
    batch = matrix_from_rotvec(np.array([[0.3, -0.2, 0.1], [1.0, 2.0, -0.5]]))
    np.testing.assert_allclose(batch @ np.swapaxes(batch, -1, -2), np.broadcast_to(np.eye(3), (2, 3, 3)),
                               atol=1e-12)


def test_rotvec_from_matrix_inverts_matrix_from_rotvec():
    from daa.geometry import matrix_from_rotvec, rotvec_from_matrix

    v = np.array([[0.3, -0.2, 0.1], [0.0, 0.0, 3.0], [0.0, 0.0, 0.0], [1e-9, 0.0, 0.0]])
    np.testing.assert_allclose(rotvec_from_matrix(matrix_from_rotvec(v)), v, atol=1e-9)
    np.testing.assert_allclose(rotvec_from_matrix(np.diag([1.0, -1.0, -1.0])), [np.pi, 0, 0], atol=1e-9)


@pytest.mark.parametrize("b", [(0.0, 0.6, 0.8), (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, -1.0)])
def test_rotation_between_turns_one_unit_vector_onto_another(b):
    a, b = np.array([1.0, 0.0, 0.0]), np.array(b)
    R = g.rotation_between(a, b)
    np.testing.assert_allclose(R @ a, b, atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
