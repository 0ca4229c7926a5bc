"""daa.cluster: Ray imported only when asked for, a caller's session kept, workers placeable."""

from __future__ import annotations

import sys

import pytest

from daa import cluster
from daa.errors import ConfigError


class FakeRay:
    """What daa.cluster uses of `ray`, recording the calls."""

    def __init__(self, initialized: bool, cpus: float = 2.0):
        self.initialized, self.cpus, self.calls = initialized, cpus, []

    def is_initialized(self):
        return self.initialized

    def init(self, address=None, **kwargs):
        self.calls.append(("init", address))

    def shutdown(self):
        self.calls.append(("shutdown",))

    def cluster_resources(self):
        return {"CPU": self.cpus}


def test_without_ray_installed_asking_for_it_is_one_error_saying_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ConfigError, match=r"pip install 'daa\[ray\]'"):
        cluster.import_ray()


def test_a_session_started_here_is_shut_down_and_a_callers_is_kept(monkeypatch):
    for initialized, expected in ((False, [("init", None), ("shutdown",)]), (True, [])):
        fake = FakeRay(initialized)
        monkeypatch.setitem(sys.modules, "ray", fake)
        with cluster.ray_session(cluster.LOCAL) as ray:
            assert ray is fake
        assert fake.calls == expected
    fake = FakeRay(False)
    monkeypatch.setitem(sys.modules, "ray", fake)
    with cluster.ray_session("10.0.0.1:6379"):
        pass
    assert fake.calls[0] == ("init", "10.0.0.1:6379")


def test_no_more_workers_start_than_the_cluster_has_cpus_for():
    """An actor of one CPU that the cluster cannot place waits forever, and its jobs too."""
    ray = FakeRay(True, cpus=2.0)
    assert cluster.worker_count(ray, 5) == 2 and cluster.worker_count(ray, 1) == 1
    assert cluster.worker_count(ray, None) == 2


def test_workers_get_the_simulators_rendering_backend(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")
    opts = cluster.actor_options()
    assert opts["num_cpus"] == 1 and opts["max_restarts"] == cluster.RESTARTS
    # one CPU each: a software renderer rasterises in the worker's own thread
    assert opts["runtime_env"]["env_vars"] == {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "LP_NUM_THREADS": "0"}
    monkeypatch.setenv("LP_NUM_THREADS", "4")  # the user's setting is kept
    assert cluster.actor_options()["runtime_env"]["env_vars"]["LP_NUM_THREADS"] == "4"
