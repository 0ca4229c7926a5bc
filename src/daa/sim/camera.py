"""The stereo head camera: where it sits, its calibration, and one render pass per eye.

The rig is a rectified pair (ZED-mini-like, 63 mm baseline, 16:9) above and behind the
robots, looking down at the workspace. MuJoCo cameras look along -z with y up; the
calibration is in the OpenCV convention (x right, y down, z forward), so
``R_world_cv = R_world_mujoco @ diag(1, -1, -1)``.

Pixel convention: pixel (row r, column c) covers u in [c, c + 1], v in [r, r + 1]; the
principal point is the image centre (W/2, H/2), so normalised coordinates are u / W, v / H.
"""

from __future__ import annotations

import atexit
import math
import os
import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from daa.data.schema import CameraIntrinsics, StereoCalibration
from daa.errors import RenderError

LEFT_CAMERA = "daa_head_left"
RIGHT_CAMERA = "daa_head_right"
_CV_FROM_MJ = np.diag([1.0, -1.0, -1.0])
VISIBLE_GROUPS = (0, 1, 1, 0, 0, 0)
"""Geom groups the cameras see: robosuite puts collision geoms in group 0, visual ones in 1."""


@dataclass(frozen=True)
class StereoRig:
    """Placement and optics of the stereo head camera."""

    center: tuple[float, float, float] = (-0.62, 0.0, 1.95)
    """World position (m) of the midpoint between the two optical centres."""
    lookat: tuple[float, float, float] = (0.0, 0.0, 0.80)
    """World point (m) the optical axes point at (the middle of the table)."""
    baseline: float = 0.063
    """Distance between the optical centres (m), as the ZED mini."""
    fovy: float = 34.0
    """Vertical field of view in degrees (MuJoCo's `fovy`; square pixels)."""


def look_at_rotation(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-from-camera rotation (OpenCV convention) of a camera at `position` facing `target`.

    Columns are the camera's x (right), y (down) and z (forward) axes in the world; the
    image's horizontal axis is kept level with the world's xy plane.
    """
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.array([0.0, 0.0, 1.0]))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=1)


def eye_poses(rig: StereoRig) -> tuple[np.ndarray, np.ndarray]:
    """(world_from_left, world_from_right) 4x4 transforms in the OpenCV camera convention."""
    center = np.asarray(rig.center, float)
    R = look_at_rotation(center, np.asarray(rig.lookat, float))
    poses = []
    for sign in (-1.0, 1.0):  # the left eye sits at -x of the camera frame
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = center + sign * rig.baseline / 2 * R[:, 0]
        poses.append(T)
    return poses[0], poses[1]


def intrinsics(rig: StereoRig, width: int, height: int) -> CameraIntrinsics:
    """Pinhole intrinsics MuJoCo uses for a camera of `rig.fovy` rendered at width x height."""
    f = 0.5 * height / math.tan(math.radians(rig.fovy) / 2)
    return CameraIntrinsics(fx=f, fy=f, cx=width / 2, cy=height / 2, width=width, height=height)


def calibration(rig: StereoRig, width: int, height: int) -> StereoCalibration:
    """The rig's calibration as the dataset metadata stores it."""
    K = intrinsics(rig, width, height)
    left, right = eye_poses(rig)
    as_tuple = lambda T: tuple(tuple(float(v) for v in row) for row in T)  # noqa: E731
    return StereoCalibration(
        left=K, right=K, baseline=rig.baseline, world_from_left=as_tuple(left), world_from_right=as_tuple(right)
    )


def camera_elements(rig: StereoRig) -> list[ET.Element]:
    """MJCF `<camera>` elements for both eyes (to append to the worldbody)."""
    elements = []
    for name, T in zip((LEFT_CAMERA, RIGHT_CAMERA), eye_poses(rig), strict=True):
        R_mj = T[:3, :3] @ _CV_FROM_MJ  # MuJoCo camera axes: x right, y up, z backward
        xyaxes = " ".join(f"{v:.9f}" for v in (*R_mj[:, 0], *R_mj[:, 1]))
        pos = " ".join(f"{v:.9f}" for v in T[:3, 3])
        elements.append(ET.Element("camera", name=name, mode="fixed", pos=pos, xyaxes=xyaxes, fovy=f"{rig.fovy}"))
    return elements


def one_render_thread_per_worker(workers: int) -> None:
    """In a worker of a pool with a worker per core: Mesa's software renderer (llvmpipe)
    rasterises in a thread per core in every process by default, which only contends when
    every core already runs a worker; each worker then rasterises in its own thread (two
    workers on a 2-core machine: 17% more steps per second, docs/benchmarks.md). Takes
    effect before the process's first OpenGL context; an LP_NUM_THREADS set by the user
    is kept."""
    if workers >= (os.cpu_count() or 1):
        os.environ.setdefault("LP_NUM_THREADS", "0")


def _close_if_alive(ref) -> None:
    renderer = ref()
    if renderer is not None:
        renderer.close()


class StereoRenderer:
    """Renders both eyes with one pass each; depth comes from the left eye's colour pass.

    Owns an OpenGL context (MUJOCO_GL selects egl/osmesa); `set_model` rebuilds the GPU
    resources when the simulator recompiles its model (one per episode).
    """

    def __init__(self, width: int, height: int, shadows: bool = False, reflections: bool = False,
                 antialias: bool = True, visible_groups: tuple[int, ...] = VISIBLE_GROUPS):
        self.width, self.height = width, height
        self.shadows, self.reflections, self.antialias = shadows, reflections, antialias
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        self._model: mujoco.MjModel | None = None
        self._context: mujoco.MjrContext | None = None
        self._scene: mujoco.MjvScene | None = None
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = visible_groups  # robosuite: group 0 collision, 1 visual
        self._perturb = mujoco.MjvPerturb()
        self._cameras = (mujoco.MjvCamera(), mujoco.MjvCamera())
        self._viewport = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.zeros((height, width, 3), np.uint8)
        self._depth = np.zeros((height, width), np.float32)
        atexit.register(_close_if_alive, weakref.ref(self))  # free GL before EGL is torn down

    def set_model(self, model: mujoco.MjModel) -> None:
        """Bind to a (newly compiled) model: upload meshes and textures, find the eyes."""
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        if not self.antialias:
            model.vis.quality.offsamples = 0  # MuJoCo's default is 4
        self._gl.make_current()
        if self._context is not None:
            self._context.free()
        self._model = model
        try:
            self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        except mujoco.FatalError as e:
            raise RenderError(f"MuJoCo cannot render ({e}; MUJOCO_GL="
                              f"{os.environ.get('MUJOCO_GL', 'unset')}): EGL needs a working "
                              "Mesa/GPU driver, e.g. libegl1 and libgl1-mesa-dri") from e
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        for cam, name in zip(self._cameras, (LEFT_CAMERA, RIGHT_CAMERA), strict=True):
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        extent = model.stat.extent
        self._near = model.vis.map.znear * extent
        self._far = model.vis.map.zfar * extent

    def _render(self, data: mujoco.MjData, eye: int, depth: bool) -> tuple[np.ndarray, np.ndarray | None]:
        scene = self._scene
        mujoco.mjv_updateScene(
            self._model, data, self._option, self._perturb, self._cameras[eye], mujoco.mjtCatBit.mjCAT_ALL, scene
        )
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.reflections
        scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        mujoco.mjr_render(self._viewport, scene, self._context)
        mujoco.mjr_readPixels(self._rgb, self._depth if depth else None, self._viewport, self._context)
        rgb = np.flipud(self._rgb).copy()  # OpenGL's origin is the bottom-left corner
        if not depth:
            return rgb, None
        z_buffer = np.flipud(self._depth)
        metres = self._near / (1.0 - z_buffer * (1.0 - self._near / self._far))
        return rgb, metres.astype(np.float32)

    def render(self, data: mujoco.MjData, depth: bool, on_left=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(left rgb, right rgb, left depth in metres or None), uint8 HxWx3 and float32 HxW.

        `on_left(left_rgb)`, when given, is called as soon as the left eye is rendered,
        before the right one: a live view shows it one eye's render sooner."""
        if self._model is None:
            raise RuntimeError("StereoRenderer.set_model must be called before render")
        self._gl.make_current()
        left, left_depth = self._render(data, 0, depth)
        if on_left is not None:
            on_left(left)
        right, _ = self._render(data, 1, False)
        return left, right, left_depth

    def close(self) -> None:
        if self._context is not None:
            self._context.free()
            self._context = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None
