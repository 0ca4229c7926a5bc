"""The gymnasium environment: observations in the dataset schema, 20-D absolute-pose actions.

`reset(seed=s)` samples the whole episode (objects, poses, instruction) from `s` and
recompiles the scene, so the same seed gives the same episode, images included. Each
step renders each eye once (depth comes from the left eye's colour pass).
"""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import mujoco
import numpy as np
import robosuite.utils.transform_utils as T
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
from daa.errors import SimError
from daa.sim.camera import VISIBLE_GROUPS, StereoRenderer, StereoRig, calibration
from daa.sim.clutter import WithClutter, sample_clutter
from daa.sim.config import SimConfig
from daa.sim.scene import HOME, R_DOWN, ROBOT_FOR_ARM, TabletopScene
from daa.sim.tasks.base import EpisodeSpec, SceneView, TaskGroup


class DaaEnv(gym.Env):
    """A daa task on the dual-UR5e tabletop (see `daa.sim.make`)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task: TaskGroup, config: SimConfig, rig: StereoRig | None = None):
        self.task_group, self.config = task, config
        self.rig = rig or StereoRig()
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
        low = np.tile(np.array([-2, -2, 0, -1, -1, -1, -1, -1, -1, 0], np.float32), 2)
        high = np.tile(np.array([2, 2, 3, 1, 1, 1, 1, 1, 1, 1], np.float32), 2)
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self._scene: TabletopScene | None = None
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

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. `options` may override this episode's `lighting`, `background`,
        `object_set` and `clutter` (so one environment serves every variation)."""
        super().reset(seed=seed)
        self._seed = seed
        cfg = self.config
        variation = cfg.variation.with_options(options)
        self.episode_spec = self.task_group.sample(self.np_random, variation)
        if variation.clutter != "none":  # drawn after the task's own sample: the same layout
            taken = self.task_group.occupied(self.episode_spec)
            self.episode_spec.extra["clutter"] = sample_clutter(self.np_random, variation.clutter, taken)
        if self._scene is None:
            self._scene = TabletopScene(WithClutter(self.task_group), self.episode_spec, self.rig, cfg.mesh_faces, cfg.controller_kp,
                                        cfg.physics_timestep, torque_every=cfg.torque_every)
        else:
            self._scene.spec = self.episode_spec
        self._scene.reset()
        if self._renderer is None:
            self._renderer = StereoRenderer(cfg.width, cfg.height, cfg.shadows, cfg.reflections, cfg.antialias)
        self._renderer.set_model(self._scene.mj_model)
        self._steps = 0
        start = self._start_state()
        for _ in range(cfg.settle_steps):
            self._apply(start)
        self._last_obs = self._observe()
        return self._last_obs, {"instruction": self.instruction}

    def render_antialiased(self, on: bool) -> None:
        """Render with (or without) multisampling from the next reset on: one environment
        serves agents that learned from images of either kind (`SimConfig.antialias`)."""
        if on != self.config.antialias:
            self.config = replace(self.config, antialias=on)
            if self._renderer is not None:
                self._renderer.antialias = on

    def step(self, action):
        if self._scene is None:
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
        if self._scene is not None:
            self._scene.close()
            self._scene = None

    # --- control and observation -----------------------------------------------------------

    def _apply(self, action) -> None:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (STATE_DIM,) or not np.all(np.isfinite(a)):
            raise SimError(f"action must be {STATE_DIM} finite numbers, got shape {a.shape}")
        a = geometry.orthonormalize_state(a)
        per_robot = [None, None]
        for arm in ARMS:
            o = ARM_OFFSET[arm]
            R = geometry.matrix_from_rot6d(a[o + 3 : o + 9])
            rotvec = T.quat2axisangle(T.mat2quat(R))
            per_robot[ROBOT_FOR_ARM[arm]] = np.concatenate([a[o : o + 3], rotvec, [0.0]])
        self._scene.set_gripper_targets(a[ARM_OFFSET["left"] + GRIPPER], a[ARM_OFFSET["right"] + GRIPPER])
        self._scene.step(np.concatenate(per_robot))

    def _start_state(self) -> np.ndarray:
        """Where the arms wait when an episode starts: raised, outside, a little randomised."""
        s = self.state()
        for arm in ARMS:
            o = ARM_OFFSET[arm]
            home = np.array(HOME[arm]) + self.np_random.uniform(-0.02, 0.02, 3)
            s[o : o + 3] = home
            s[o + 3 : o + 9] = geometry.rot6d_from_matrix(R_DOWN)
            s[o + GRIPPER] = 1.0
        return s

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
    def scene(self) -> TabletopScene:
        if self._scene is None:
            raise SimError("the environment has not been reset yet")
        return self._scene

    @property
    def instruction(self) -> str:
        return "" if self.episode_spec is None else self.episode_spec.instruction

    @property
    def steps(self) -> int:
        return self._steps

    def success(self) -> bool:
        return bool(self.task_group.success(self.scene))

    def holding(self) -> bool:
        """Whether either gripper holds an object of the scene between both fingers."""
        return self.scene.holding()

    def episode_meta(self) -> EpisodeMeta:
        spec = self.episode_spec
        return EpisodeMeta(
            task_group=self.task_group.name,
            **spec.variation.to_dict(),
            success=self.success(),
            source="sim",
            seed=self._seed,
            extra={
                "task": spec.task,
                "arm": spec.arm,
                "objects": {k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in spec.objects.items()},
                "details": dict(spec.extra),  # task-specific draws, e.g. bottle's goal (knock / upright)
                "simulator": "robosuite-dual-ur5e",
                "controller_kp": self.config.controller_kp,  # the arm's dynamics: evaluation must match
                "antialias": self.config.antialias,  # how its images look: evaluation renders the same
            },
        )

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

        Read from the last left depth render; without depth rendering, a ray is cast from
        the left eye instead. NaN outside the image or where nothing is hit.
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

    def _ray_depth(self, x: float, y: float) -> float:
        K, W, H = self._K, self.config.width, self.config.height
        d_cam = np.array([(x * W - K[0, 2]) / K[0, 0], (y * H - K[1, 2]) / K[1, 1], 1.0])
        T_wc = np.array(self.calibration.world_from_left)
        origin, direction = T_wc[:3, 3], T_wc[:3, :3] @ d_cam
        geomid = np.zeros(1, np.int32)
        m, d = self.scene.mj_model, self.scene.mj_data
        groups = np.array(VISIBLE_GROUPS, np.uint8)
        t = mujoco.mj_ray(m, d, origin, direction, groups, 1, -1, geomid)
        return float(t) if t >= 0 else float("nan")  # direction has unit z, so t is the depth
