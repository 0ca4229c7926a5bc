import pytest

from daa.config import preset
from daa.data.schema import Schema
from daa.data.synthetic import write_sample_dataset

# A CPU-sized variant of the tiny preset: small gaze input (6 x 8 grid at stride 8), small
# fovea, hashed language (no weights to load), no augmentation noise beyond the jitter.
SMALL = [
    "language.encoder=hash", "language.dim=32", "language.max_tokens=8",
    "gaze.image_height=48", "gaze.image_width=64", "gaze.grid_rows=6", "gaze.grid_cols=8",
    "fovea.size=32", "train.batch_size=4", "train.num_workers=0", "train.lr=0.003",
    "train.lr_min=0.0003", "train.val_frac=0.25",
]


def small_config(*extra):
    return preset("tiny").override(SMALL + list(extra))


@pytest.fixture(scope="session")
def dataset(tmp_path_factory):
    """Four short synthetic episodes at 64 x 96 (two task groups)."""
    root = tmp_path_factory.mktemp("data") / "ds"
    return write_sample_dataset(root, episodes=4, length=12, schema=Schema(image_height=64, image_width=96))


@pytest.fixture(autouse=True)
def one_thread():
    """Train tests run on one CPU thread: deterministic, and far faster on a shared machine
    than oversubscribed threads."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def make_config():
    """small_config as a fixture (test modules cannot import conftest in importlib mode)."""
    return small_config


@pytest.fixture
def small_overrides():
    """The SMALL overrides, for tests that pass them to `daa train --set`."""
    return list(SMALL)
