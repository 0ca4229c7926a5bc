"""The simulator: a dual-UR5e tabletop in robosuite with scripted experts (see docs/simulator.md).

    env = daa.sim.make("grasp", lighting="medium", height=360, width=640)
    obs, info = env.reset(seed=0)
"""

from __future__ import annotations

import importlib.util
import logging

import gymnasium as gym

from daa.errors import ConfigError
from daa.sim.config import SimConfig
from daa.sim.tasks import BASE_GROUPS, GROUPS, get_task


def _load_triton_before_opengl() -> None:
    """Load triton's LLVM before Mesa's (llvmpipe) can be loaded by an OpenGL context.

    Both bundle LLVM; when triton loads second (torch imports it lazily, e.g. at the first
    AdamW step) the process segfaults. Loading it first is harmless. Only where the
    installed torch ships triton (CUDA builds).
    """
    if importlib.util.find_spec("triton") is not None:
        import triton  # noqa: F401


_load_triton_before_opengl()


class _RobosuiteNoise(logging.Filter):
    """Drops what robosuite logs on every import and env build: INFO lines, and the warnings
    about optional robots, GR1's IK and a private macro file, none of which this simulator
    uses (every generate worker printed them). Other warnings and errors pass."""

    OPTIONAL = ("Could not import robosuite_models", "Could not load the mink-based",
                "No private macro file found", "It is recommended to use a private macro",
                "To setup, run: python")

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING:
            return False
        return not str(record.msg).startswith(self.OPTIONAL)


logging.getLogger("robosuite_logs").addFilter(_RobosuiteNoise())  # before robosuite loads

TASKS: tuple[str, ...] = tuple(GROUPS)
"""Every task name `make` accepts (each task group is one task)."""

BASE_TASKS: tuple[str, ...] = BASE_GROUPS
"""The tasks the commands take when no `--tasks` is given (`daa.sim.tasks.BASE_GROUPS`)."""

task_groups: dict[str, tuple[str, ...]] = {name: (name,) for name in GROUPS}
"""Task group -> its tasks (one task per group for now)."""


def make(task: str, render_mode: str | None = "rgb_array", **options) -> gym.Env:
    """A gymnasium environment of `task` (see SimConfig for the options).

    `render_mode`: gymnasium's; the env renders only `rgb_array` (the left image), which is
    also what None gives."""
    if render_mode not in (None, "rgb_array"):
        raise ConfigError(f"render_mode {render_mode!r}: the simulator renders only 'rgb_array'")
    group = get_task(task)
    config = SimConfig.from_options(**options)
    return group.make_env(config)


def gym_id(task: str) -> str:
    """The gymnasium id of a task: `gym.make(gym_id("move-bowl"))` is `daa/MoveBowl-v0`."""
    return "daa/" + "".join(part.capitalize() for part in task.split("-")) + "-v0"


def _register() -> None:
    """One gymnasium id per task group, so `gym.make("daa/Grasp-v0", height=180)` works.
    Episodes end on the env's own `max_steps` (no TimeLimit wrapper on top)."""
    for task in TASKS:
        if gym_id(task) not in gym.registry:
            gym.register(gym_id(task), entry_point="daa.sim:make", kwargs={"task": task})


_register()

__all__ = ["BASE_TASKS", "TASKS", "SimConfig", "gym_id", "make", "task_groups"]
