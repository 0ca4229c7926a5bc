"""What every daa environment shares: the stereo head camera's observations in the dataset
schema, 20-D absolute grip-pose actions at 10 Hz, and the readings experts, recorders and
evaluators ask. A scene (the robosuite tabletop, gym-aloha's) subclasses it with its own
reset, action, success test and episode metadata."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from daa import geometry
from daa.data.schema import (
    ARM_OFFSET,
    ARMS,
    DEPTH_LEFT,
    GRIPPER,
    IMAGE_LEFT,
    IMAGE_RIGHT,
    STATE,
    STATE_DIM,
)
from daa.errors import SimError
from daa.sim.camera import StereoRenderer, StereoRig, calibration
from daa.sim.config import SimConfig
from daa.sim.tasks.base import EpisodeSpec, SceneView


class StereoArmsEnv(gym.Env):
    """Base of the environments (`daa.sim.make`); `_scene` must offer the grip-site poses,
    gripper openings and MuJoCo data (`eef_pose`, `gripper_opening`, `mj_data`, `holding`)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task, config: SimConfig, rig: StereoRig, reach: tuple[tuple, tuple]):
        """`reach`: (low, high) of one arm's 10 action values, the action space's bounds."""
        self.task_group, self.config, self.rig = task, config, rig
        self.render_mode = "rgb_array"
        H, W = config.height, config.width
        self.calibration = calibration(rig, W, H)
        self._K = self.calibration.left.matrix()
        self._cam_from_world = [
            geometry.invert_transform(np.array(self.calibration.world_from_left)),
            geometry.invert_transform(np.array(self.calibration.world_from_right)),
        ]
        obs = {
            IMAGE_LEFT: spaces.Box(0, 255, (H, W, 3), np.uint8),
            IMAGE_RIGHT: spaces.Box(0, 255, (H, W, 3), np.uint8),
            STATE: spaces.Box(-np.inf, np.inf, (STATE_DIM,), np.float32),
        }
        if config.depth:
            obs[DEPTH_LEFT] = spaces.Box(0, 65535, (H, W), np.uint16)
        self.observation_space = spaces.Dict(obs)
        low, high = (np.tile(np.array(bound, np.float32), 2) for bound in reach)
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self._scene = None
        self._renderer: StereoRenderer | None = None
        self.episode_spec: EpisodeSpec | None = None
        self._seed: int | None = None
        self._steps = 0
        self._depth_m: np.ndarray | None = None
        self._last_obs: dict | None = None
        self.on_left_image = None
        """Optional callable given each step's left image as soon as it is rendered, before
        the right eye and the state are read (a live teleoperation view: `daa.teleop`)."""

    # --- gymnasium API ---------------------------------------------------------------------

    def step(self, action):
        if self.episode_spec is None:
            raise SimError("step() called before reset()")
        self._apply(action)
        self._steps += 1
        self._last_obs = self._observe()
        success = self.success()
        truncated = self._steps >= self.config.max_steps
        return self._last_obs, float(success), success, truncated, {"is_success": success}

    def render(self):
        return None if self._last_obs is None else self._last_obs[IMAGE_LEFT]

    # --- for subclasses ----------------------------------------------------------------------

    def _apply(self, action) -> None:
        raise NotImplementedError

    @staticmethod
    def _checked(action) -> np.ndarray:
        """The 20-D action as float64 with orthonormal rotations; SimError if malformed."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (STATE_DIM,) or not np.all(np.isfinite(a)):
            raise SimError(f"action must be {STATE_DIM} finite numbers, got shape {a.shape}")
        return geometry.orthonormalize_state(a)

    def success(self) -> bool:
        raise NotImplementedError

    def _ray_depth(self, x: float, y: float) -> float:
        """Depth (m) at a normalised left-image point where no depth was rendered."""
        return float("nan")

    # --- observation -------------------------------------------------------------------------

    def _observe(self) -> dict:
        left, right, depth = self._renderer.render(self._scene.mj_data, self.config.depth, self.on_left_image)
        obs = {IMAGE_LEFT: left, IMAGE_RIGHT: right}
        self._depth_m = depth
        if self.config.depth:
            far = self._renderer._far * 0.999
            mm = np.where(depth >= far, 0.0, np.round(depth * 1000.0))
            obs[DEPTH_LEFT] = np.clip(mm, 0, 65535).astype(np.uint16)
        obs[STATE] = self.state()
        return obs

    def state(self) -> np.ndarray:
        """The 20-D state (schema layout) of both arms now."""
        s = np.zeros(STATE_DIM, np.float32)
        for arm in ARMS:
            o = ARM_OFFSET[arm]
            pos, R = self._scene.eef_pose(arm)
            s[o : o + 3] = pos
            s[o + 3 : o + 9] = geometry.rot6d_from_matrix(R)
            s[o + GRIPPER] = self._scene.gripper_opening(arm)
        return s

    # --- what experts, recorders and evaluators ask ----------------------------------------

    @property
    def scene(self):
        if self._scene is None or self.episode_spec is None:
            raise SimError("the environment has not been reset yet")
        return self._scene

    @property
    def instruction(self) -> str:
        return "" if self.episode_spec is None else self.episode_spec.instruction

    @property
    def steps(self) -> int:
        return self._steps

    def holding(self) -> bool:
        """Whether either gripper holds an object of the scene between both fingers."""
        return self.scene.holding()

    def scene_view(self) -> SceneView:
        """What the episode's scripted expert may use of this env (`TaskGroup.make_expert`)."""
        return SceneView(self.episode_spec, self._scene, self.state, self.project, self.calibration,
                         self.config)

    def project(self, points_world) -> tuple[np.ndarray, np.ndarray]:
        """World points [..., 3] -> (left_xy, right_xy) [..., 2] normalised image coordinates."""
        p = np.asarray(points_world, dtype=np.float64)
        W, H = self.config.width, self.config.height
        out = []
        for cam_from_world in self._cam_from_world:
            uv, _ = geometry.project_points(p, cam_from_world, self._K)
            out.append(geometry.normalize_pixels(uv, W, H))
        return out[0], out[1]

    def end_effector_positions(self) -> np.ndarray:
        """(2, 3) world positions of the left then the right grip site."""
        return np.stack([self.scene.eef_pose(arm)[0] for arm in ARMS])

    def depth_at(self, left_xy) -> np.ndarray:
        """Depth (m, along the optical axis) at normalised left-image points [..., 2].

        Read from the last left depth render; without depth rendering, `_ray_depth` (a ray
        cast from the left eye where the scene offers one). NaN outside the image or where
        nothing is hit.
        """
        xy = np.asarray(left_xy, dtype=np.float64)
        W, H = self.config.width, self.config.height
        flat = xy.reshape(-1, 2)
        out = np.full(len(flat), np.nan)
        for i, (x, y) in enumerate(flat):
            if not (0 <= x < 1 and 0 <= y < 1):
                continue
            if self._depth_m is not None:
                z = float(self._depth_m[int(y * H), int(x * W)])
                out[i] = z if z < self._renderer._far * 0.999 else np.nan
            else:
                out[i] = self._ray_depth(x, y)
        return out.reshape(xy.shape[:-1])
