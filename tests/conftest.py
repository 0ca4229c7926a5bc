"""Suite-wide: training views go to a temporary folder, not the user's cache; a local Ray for
the modules that ask."""

import pytest


@pytest.fixture(autouse=True, scope="session")
def _views_cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("DAA_VIEWS_CACHE", str(tmp_path_factory.mktemp("views-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray of two workers, one per test module that asks (`daa generate --ray`, the
    evaluation runner's Ray backend); skipped where Ray is not installed."""
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()
