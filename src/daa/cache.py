"""Where daa keeps what it can rebuild: decimated meshes and training views.

`$DAA_CACHE` if set, else `$XDG_CACHE_HOME/daa`, else `~/.cache/daa`. Nothing here is ever
written into a dataset folder: a dataset daa did not write (or one to be uploaded) must
not grow a cache.
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    root = os.environ.get("DAA_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "daa"
    )
    return Path(root)


def views_cache() -> Path:
    """Training-view stores: `$DAA_VIEWS_CACHE` if set (the tests point it at a temporary
    folder), else `<cache_root>/views`."""
    return Path(os.environ.get("DAA_VIEWS_CACHE") or cache_root() / "views")
