"""The gymnasium environment: observations in the dataset schema, 20-D absolute-pose actions.

`reset(seed=s)` samples the whole episode (objects, poses, instruction) from `s` and
recompiles the scene, so the same seed gives the same episode, images included. Each
step renders each eye once (depth comes from the left eye's colour pass).
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import robosuite.utils.transform_utils as T

from daa import geometry
from daa.data.schema import (
    ARM_OFFSET,
    ARMS,
    GRIPPER,
    EpisodeMeta,
)
from daa.sim.camera import VISIBLE_GROUPS, StereoRenderer, StereoRig
from daa.sim.clutter import WithClutter, sample_clutter
from daa.sim.config import SimConfig
from daa.sim.scene import HOME, R_DOWN, ROBOT_FOR_ARM, TabletopScene
from daa.sim.stereo_env import StereoArmsEnv
from daa.sim.tasks.base import TaskGroup
from daa.sim.variations import RANDOM_CLOTH, sample_tablecloth


class DaaEnv(StereoArmsEnv):
    """A daa task on the dual-UR5e tabletop (see `daa.sim.make`)."""

    def __init__(self, task: TaskGroup, config: SimConfig, rig: StereoRig | None = None):
        super().__init__(task, config, rig or StereoRig(),
                         reach=((-2, -2, 0, -1, -1, -1, -1, -1, -1, 0), (2, 2, 3, 1, 1, 1, 1, 1, 1, 1)))
        self._scene: TabletopScene | None = None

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
        if variation.background == RANDOM_CLOTH:  # from a jumped copy of the seed's stream, so
            # every other draw (layout, clutter, the arms' start) is the one a named cloth gets
            cloth_rng = np.random.Generator(self.np_random.bit_generator.jumped())
            self.episode_spec.extra["tablecloth"] = sample_tablecloth(cloth_rng)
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

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._scene is not None:
            self._scene.close()
            self._scene = None

    # --- control and observation -----------------------------------------------------------

    def _apply(self, action) -> None:
        a = self._checked(action)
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

    # --- what experts, recorders and evaluators ask ----------------------------------------

    def success(self) -> bool:
        return bool(self.task_group.success(self.scene))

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
