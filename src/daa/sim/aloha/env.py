"""The gymnasium environment of a gym-aloha task in daa's schema (`daa.sim.make("aloha-…")`).

The same surface as `daa.sim.env.DaaEnv` (observations, 20-D absolute grip-pose actions at
10 Hz, the readings experts, recorders and evaluators ask), so generation, training,
evaluation and the LeRobot peers run on it unchanged. `reset(seed=s)` draws the objects'
poses as `gym_aloha`'s `AlohaEnv.reset(seed=s)` does.
"""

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
    EpisodeMeta,
)
from daa.errors import ConfigError, SimError
from daa.sim.aloha.scene import VISIBLE_GROUPS, AlohaScene
from daa.sim.camera import StereoRenderer, calibration
from daa.sim.config import SimConfig
from daa.sim.tasks.base import EpisodeSpec, SceneView
from daa.sim.variations import Variation


class AlohaDaaEnv(gym.Env):
    """A gym-aloha task (`daa.sim.aloha.tasks`) with daa's observations and actions."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task, config: SimConfig):
        self.task_group, self.config = task, config
        if config.variation != Variation():
            raise ConfigError(f"{task.name}: gym-aloha's scene has one lighting, table and object set; "
                              f"variation {config.variation} is not available")
        self.rig = task.rig
        self.render_mode = "rgb_array"
        H, W = config.height, config.width
        self.calibration = calibration(self.rig, W, H)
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
        low = np.tile(np.array([-1, -1, -0.2, -1, -1, -1, -1, -1, -1, 0], np.float32), 2)
        high = np.tile(np.array([1, 1.5, 1, 1, 1, 1, 1, 1, 1, 1], np.float32), 2)
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self._scene = AlohaScene(task.xml_path(), task.aloha_task(), self.rig, task.objects)
        self._renderer: StereoRenderer | None = None
        self.episode_spec: EpisodeSpec | None = None
        self._seed: int | None = None
        self._steps = 0
        self._succeeded = False
        self._depth_m: np.ndarray | None = None
        self._last_obs: dict | None = None
        self.ik_error_m = 0.0
        """The largest grip-position error inverse kinematics left in this episode (m):
        a target outside the arms' reach shows here."""
        self.on_left_image = None
        """Optional callable given each step's left image as soon as it is rendered."""

    # --- gymnasium API ---------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; `options` may name only the default variation (gym-aloha's scene)."""
        super().reset(seed=seed)
        if options and self.config.variation.with_options(options) != Variation():
            raise ConfigError(f"{self.task_group.name}: gym-aloha's scene has no variation {options}")
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        self._seed = seed
        self.episode_spec = self.task_group.sample_seed(seed)
        self._scene.reset(self.task_group.box_pose(self.episode_spec))
        if self._renderer is None:
            self._renderer = StereoRenderer(self.config.width, self.config.height, self.config.shadows,
                                            self.config.reflections, self.config.antialias, VISIBLE_GROUPS)
            self._renderer.set_model(self._scene.mj_model)
        self._steps, self._succeeded, self.ik_error_m = 0, False, 0.0
        start = self.state()
        for _ in range(self.config.settle_steps):  # the objects drop onto the table
            self._apply(start)
        self._last_obs = self._observe()
        return self._last_obs, {"instruction": self.instruction}

    def render_antialiased(self, on: bool) -> None:
        """Render with (or without) multisampling from the next frame on."""
        if self._renderer is not None and on != self._renderer.antialias:
            self._renderer.antialias = on
            self._scene.mj_model.vis.quality.offsamples = 4 if on else 0  # gym-aloha's 4
            self._renderer.set_model(self._scene.mj_model)
        self.config = SimConfig(**{**self.config.to_dict(), "antialias": on})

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

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- control and observation -----------------------------------------------------------

    def _apply(self, action) -> None:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (STATE_DIM,) or not np.all(np.isfinite(a)):
            raise SimError(f"action must be {STATE_DIM} finite numbers, got shape {a.shape}")
        a = geometry.orthonormalize_state(a)
        targets = {}
        for arm in ARMS:
            o = ARM_OFFSET[arm]
            targets[arm] = (a[o : o + 3], geometry.matrix_from_rot6d(a[o + 3 : o + 9]), a[o + GRIPPER])
        ik_error, reward = self._scene.step(targets)
        self.ik_error_m = max(self.ik_error_m, ik_error)
        self._succeeded = self._succeeded or reward == self.task_group.max_reward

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
    def scene(self) -> AlohaScene:
        if self.episode_spec is None:
            raise SimError("the environment has not been reset yet")
        return self._scene

    @property
    def instruction(self) -> str:
        return "" if self.episode_spec is None else self.episode_spec.instruction

    @property
    def steps(self) -> int:
        return self._steps

    def success(self) -> bool:
        """gym-aloha's success: its reward reached the maximum (4) at some step, as its
        `AlohaEnv` terminates the episode there."""
        return self._succeeded

    def holding(self) -> bool:
        return self.scene.holding()

    def episode_meta(self) -> EpisodeMeta:
        spec = self.episode_spec
        from importlib.metadata import version

        return EpisodeMeta(
            task_group=self.task_group.name, **spec.variation.to_dict(), success=self.success(), source="sim",
            seed=self._seed,
            extra={
                "task": spec.task, "arm": spec.arm,
                "objects": {k: [float(v) for v in np.concatenate(p)] for k, p in spec.poses.items()},
                "details": dict(spec.extra),
                "simulator": f"gym-aloha-{version('gym-aloha')}",
                "antialias": self.config.antialias,
            },
        )

    def scene_view(self) -> SceneView:
        return SceneView(self.episode_spec, self._scene, self.state, self.project, self.calibration, self.config)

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
        return np.stack([self.scene.eef_pose(arm)[0] for arm in ARMS])

    def depth_at(self, left_xy) -> np.ndarray:
        """Depth (m) at normalised left-image points [..., 2] from the last depth render."""
        xy = np.asarray(left_xy, dtype=np.float64)
        W, H = self.config.width, self.config.height
        flat = xy.reshape(-1, 2)
        out = np.full(len(flat), np.nan)
        for i, (x, y) in enumerate(flat):
            if 0 <= x < 1 and 0 <= y < 1 and self._depth_m is not None:
                z = float(self._depth_m[int(y * H), int(x * W)])
                out[i] = z if z < self._renderer._far * 0.999 else np.nan
        return out.reshape(xy.shape[:-1])
