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
def _seed():
    torch.manual_seed(0)
