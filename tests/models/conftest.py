"""Shared small models for the model tests: the tiny preset with the weight-free hash encoder."""

from __future__ import annotations

import pytest
import torch

from daa.config import DaaConfig, preset
from daa.models.language import HashEncoder, LanguageEmbedding


@pytest.fixture
def cfg() -> DaaConfig:
    return preset("tiny").override(["language.encoder=hash", "language.dim=32"])


@pytest.fixture
def lang() -> LanguageEmbedding:
    texts = ["grasp the red nut with the right gripper", "place it", "pick the pen", "open"]
    return HashEncoder(32, 16).encode(texts)


@pytest.fixture(autouse=True)
def _seed_and_one_thread():
    """Seeded, and one intra-op thread: on a shared 2-core machine two threads that spin
    waiting for each other run several times slower than one."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
    torch.set_num_threads(threads)
