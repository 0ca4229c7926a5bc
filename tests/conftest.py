"""Suite-wide: training views go to a temporary folder, not the user's cache."""

import pytest


@pytest.fixture(autouse=True, scope="session")
def _views_cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("DAA_VIEWS_CACHE", str(tmp_path_factory.mktemp("views-cache")))
    yield
    mp.undo()
