import numpy as np

from daa import geometry
from daa.sim.camera import StereoRig, calibration, eye_poses, intrinsics, look_at_rotation
from daa.sim.objects import COLOURS


def test_look_at_rotation_points_z_at_the_target_and_keeps_x_level():
    R = look_at_rotation(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 1.0]))
    np.testing.assert_allclose(R[:, 2], np.array([1.0, 0.0, -1.0]) / np.sqrt(2), atol=1e-12)
    assert abs(R[2, 0]) < 1e-12  # image x axis parallel to the table
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) > 0


def test_eyes_are_a_baseline_apart_along_the_camera_x_axis():
    rig = StereoRig()
    left, right = eye_poses(rig)
    np.testing.assert_allclose(right[:3, 3] - left[:3, 3], rig.baseline * left[:3, 0], atol=1e-12)
    np.testing.assert_allclose(left[:3, :3], right[:3, :3])


def test_intrinsics_follow_mujoco_fovy():
    K = intrinsics(StereoRig(fovy=90.0), 640, 360)
    assert abs(K.fy - 180.0) < 1e-9 and K.fx == K.fy  # tan(45 deg) = 1: f = H / 2
    assert (K.cx, K.cy) == (320.0, 180.0)


def test_lookat_point_projects_to_the_image_centre_between_the_eyes():
    rig = StereoRig()
    calib = calibration(rig, 640, 360)
    K = calib.left.matrix()
    for T, sign in ((calib.world_from_left, 1), (calib.world_from_right, -1)):
        uv, z = geometry.project_points(np.array(rig.lookat), geometry.invert_transform(np.array(T)), K)
        assert abs(uv[1] - 180.0) < 1e-6
        assert np.sign(uv[0] - 320.0) == sign  # the left eye sees it right of centre


def test_projected_point_lands_on_the_rendered_pixel(grasp_env):
    """The object's top centre, projected with our calibration, is where MuJoCo draws it."""
    env = grasp_env.unwrapped
    obs, _ = grasp_env.reset(seed=3, options={"background": "gray"})
    obj = env.episode_spec.objects["object"]
    top = env.scene.body_pose("object")[0] + np.array([0.0, 0.0, obj.half_height])
    left_xy, right_xy = env.project(top)
    W, H = env.config.width, env.config.height
    chroma = lambda c: np.asarray(c, float) / (np.sum(c) + 1e-6)  # noqa: E731
    want = chroma(COLOURS[obj.colour])
    for key, xy in (("observation.images.left", left_xy), ("observation.images.right", right_xy)):
        img = obs[key].astype(float)
        row, col = int(xy[1] * H), int(xy[0] * W)
        hit = np.linalg.norm(chroma(img[row, col]) - want)
        beside = np.linalg.norm(chroma(img[row, min(col + 6, W - 1)]) - want)  # the gray cloth
        assert hit < 0.6 * beside, (key, img[row, col], obj.colour)


def test_depth_render_matches_the_projection_depth(grasp_env):
    env = grasp_env.unwrapped
    grasp_env.reset(seed=3)
    point = np.array([0.0, 0.05, 0.8])  # on the table top, clear of the arms
    left_xy, _ = env.project(point)
    _, z = geometry.project_points(point, geometry.invert_transform(np.array(env.calibration.world_from_left)),
                                   env.calibration.left.matrix())
    assert abs(float(env.depth_at(left_xy)) - float(z)) < 0.01
    assert abs(env._ray_depth(*left_xy) - float(z)) < 0.005


def test_without_antialiasing_the_same_scene_renders_with_hard_edges():
    import daa.sim

    frames = []
    for antialias in (True, False):
        env = daa.sim.make("grasp", height=72, width=128, depth=True, antialias=antialias)
        obs, _ = env.reset(seed=3)
        frames.append((obs["observation.images.left"].astype(int), obs["depth.left"].astype(int)))
        env.close()
    (smooth, depth_a), (hard, depth_b) = frames
    assert smooth.shape == hard.shape
    assert 0 < np.mean(np.abs(smooth - hard).max(axis=2) > 8) < 0.2  # edges differ, surfaces agree
    assert np.median(np.abs(depth_a - depth_b)) <= 10  # millimetres: the same surfaces
