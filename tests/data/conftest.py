"""Shared fixtures of the dataset tests: a tiny schema and a helper that writes episodes."""

from __future__ import annotations

import numpy as np
import pytest

from daa.data.schema import EpisodeMeta, Schema
from daa.data.synthetic import make_episode
from daa.data.writer import DatasetWriter


@pytest.fixture
def tiny_schema() -> Schema:
    return Schema(image_height=32, image_width=48)


@pytest.fixture
def write_eps():
    """write_eps(root, schema, lengths, seed=0, tasks=None) -> list of the frames dicts written."""

    def write(root, schema, lengths, seed=0, tasks=None):
        rng = np.random.default_rng(seed)
        written = []
        with DatasetWriter(root, schema) as w:
            for i, n in enumerate(lengths):
                frames = make_episode(schema, n, rng)
                task = tasks[i] if tasks else f"task {i % 2}"
                meta = EpisodeMeta(task_group=("grasp", "place")[i % 2], seed=i)
                w.write_episode(frames, task, meta)
                written.append(frames)
        return written

    return write
