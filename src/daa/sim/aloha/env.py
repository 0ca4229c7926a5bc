"""The gymnasium environment of a gym-aloha task in daa's schema (`daa.sim.make("aloha-…")`).

The same surface as `daa.sim.env.DaaEnv` (`daa.sim.stereo_env.StereoArmsEnv`: observations, 20-D grip-pose actions at
10 Hz, the readings experts, recorders and evaluators ask), so generation, training,
evaluation and the LeRobot peers run on it unchanged. `reset(seed=s)` draws the objects'
poses as `gym_aloha`'s `AlohaEnv.reset(seed=s)` does.
"""

from __future__ import annotations

import numpy as np

from daa import geometry
from daa.data.schema import (
    ARM_OFFSET,
    ARMS,
    GRIPPER,
    EpisodeMeta,
)
from daa.errors import ConfigError
from daa.sim.aloha.scene import VISIBLE_GROUPS, AlohaScene
from daa.sim.camera import StereoRenderer
from daa.sim.config import SimConfig
from daa.sim.stereo_env import StereoArmsEnv
from daa.sim.variations import Variation


class AlohaDaaEnv(StereoArmsEnv):
    """A gym-aloha task (`daa.sim.aloha.tasks`) with daa's observations and actions."""

    def __init__(self, task, config: SimConfig):
        if config.variation != Variation():
            raise ConfigError(f"{task.name}: gym-aloha's scene has one lighting, table and object set; "
                              f"variation {config.variation} is not available")
        super().__init__(task, config, task.rig,
                         reach=((-1, -1, -0.2, -1, -1, -1, -1, -1, -1, 0), (1, 1.5, 1, 1, 1, 1, 1, 1, 1, 1)))
        self._scene = AlohaScene(task.xml_path(), task.aloha_task(), self.rig, task.objects)
        self._succeeded = False
        self.ik_error_m = 0.0
        """The largest grip-position error inverse kinematics left in this episode (m):
        a target outside the arms' reach shows here."""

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

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- control and observation -----------------------------------------------------------

    def _apply(self, action) -> None:
        a = self._checked(action)
        targets = {}
        for arm in ARMS:
            o = ARM_OFFSET[arm]
            targets[arm] = (a[o : o + 3], geometry.matrix_from_rot6d(a[o + 3 : o + 9]), a[o + GRIPPER])
        ik_error, reward = self._scene.step(targets)
        self.ik_error_m = max(self.ik_error_m, ik_error)
        self._succeeded = self._succeeded or reward == self.task_group.max_reward

    # --- what experts, recorders and evaluators ask ----------------------------------------

    def success(self) -> bool:
        """gym-aloha's success: its reward reached the maximum (4) at some step, as its
        `AlohaEnv` terminates the episode there."""
        return self._succeeded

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
