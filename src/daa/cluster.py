"""Ray, for the work that spreads over a cluster: `daa generate --ray` and the evaluation
runner's Ray backend (`RunnerConfig.ray_address`).

Ray is an optional extra (`pip install 'daa[ray]'`) imported only here, inside functions,
so `import daa...` never needs it and every other command starts as fast without it.
Workers are Ray actors of one CPU each, as many as asked and the cluster has CPUs for (an
actor that cannot be placed would wait forever). Every node needs daa installed and reads
and writes the output folder at the same path (a shared file system): each worker writes its
own files there.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from daa.errors import ConfigError, DaaError

LOCAL = ""
"""The address that means `ray.init()`: the cluster that RAY_ADDRESS names, else a new one
on this machine."""
RESTARTS = 3
"""Times Ray starts a dead worker again and retries its jobs before the run stops (a job
that raised is not retried: it would raise again)."""
WORKER_ENV = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "LP_NUM_THREADS")
"""Variables every worker gets from this process: the simulator reads them when it is
imported, before any of our code in the worker runs (MUJOCO_GL defaults to egl; a software
renderer rasterises in the worker's own thread, as each has one CPU:
`daa.sim.camera.one_render_thread_per_worker`)."""


def import_ray():
    """The `ray` module, or one ConfigError saying how to install it."""
    try:
        import ray
    except ImportError as e:
        raise ConfigError("Ray is not installed: pip install 'daa[ray]' (or leave out --ray)") from e
    return ray


@contextmanager
def ray_session(address: str) -> Iterator[object]:
    """`ray`, connected to the cluster at `address` (`LOCAL`: `ray.init()`). A session
    this process already has is used as it is; one started here is shut down at the end."""
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    try:
        ray.init(address=address or None, log_to_driver=False)
    except (ConnectionError, ValueError, RuntimeError) as e:
        raise ConfigError(f"cannot start or reach the Ray cluster {address or '(local)'}: {e}") from e
    try:
        yield ray
    finally:
        ray.shutdown()


def actor_options() -> dict:
    """Options of every worker actor: one CPU, the simulator's environment variables, and
    `RESTARTS` restarts."""
    env = {k: os.environ[k] for k in WORKER_ENV if k in os.environ}
    env.setdefault("MUJOCO_GL", "egl")
    env.setdefault("LP_NUM_THREADS", "0")
    return {"num_cpus": 1, "runtime_env": {"env_vars": env}, "max_restarts": RESTARTS,
            "max_task_retries": RESTARTS}


def worker_count(ray, asked: int | None) -> int:
    """Actors to start: `asked` (None = one per CPU), at most the cluster's CPUs."""
    cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
    return cpus if asked is None else max(1, min(asked, cpus))


def first_done(ray, pending: dict) -> tuple[object, object]:
    """(key, result) of the first finished of `pending` ({ObjectRef: key}), removed from it.
    A job's DaaError is raised here as itself (the CLI prints it as one line)."""
    (ref,), _ = ray.wait(list(pending), num_returns=1)
    key = pending.pop(ref)
    try:
        return key, ray.get(ref)
    except ray.exceptions.RayTaskError as e:
        if isinstance(e.cause, DaaError):
            raise e.cause from None
        raise
