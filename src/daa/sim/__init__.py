"""The simulator: a dual-UR5e tabletop in robosuite with scripted experts (see docs/simulator.md).

    env = daa.sim.make("grasp", lighting="medium", height=360, width=640)
    obs, info = env.reset(seed=0)
"""

from __future__ import annotations

import importlib.util

import gymnasium as gym

from daa.sim.config import SimConfig
from daa.sim.tasks import GROUPS, get_task


def _load_triton_before_opengl() -> None:
    """Load triton's LLVM before Mesa's (llvmpipe) can be loaded by an OpenGL context.

    Both bundle LLVM; when triton loads second (torch imports it lazily, e.g. at the first
    AdamW step) the process segfaults. Loading it first is harmless. Only where the
    installed torch ships triton (CUDA builds).
    """
    if importlib.util.find_spec("triton") is not None:
        import triton  # noqa: F401


_load_triton_before_opengl()

TASKS: tuple[str, ...] = tuple(GROUPS)
"""Every task name `make` accepts (each task group is one task)."""

task_groups: dict[str, tuple[str, ...]] = {name: (name,) for name in GROUPS}
"""Task group -> its tasks (one task per group for now)."""


def make(task: str, **options) -> gym.Env:
    """A gymnasium environment of `task` (see SimConfig for the options)."""
    group = get_task(task)
    config = SimConfig.from_options(**options)
    from daa.sim.env import DaaEnv  # robosuite and OpenGL only load when an env is made

    return DaaEnv(group, config)


__all__ = ["TASKS", "SimConfig", "make", "task_groups"]
