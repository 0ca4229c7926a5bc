import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def grasp_env():
    """One small grasp environment shared by the sim tests (building one costs seconds)."""
    import daa.sim

    env = daa.sim.make("grasp", height=72, width=128, depth=True)
    yield env
    env.close()
