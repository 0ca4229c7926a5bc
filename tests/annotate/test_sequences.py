"""The labelled split and the padding of episode batches."""

from __future__ import annotations

import pytest
import torch

from daa.annotate.sequences import collate_episodes, labelled_split
from daa.errors import ConfigError, DatasetError


def test_three_percent_of_a_hundred_episodes_are_labelled_and_the_rest_are_not():
    lab, unl = labelled_split(100, 0.03, seed=0)
    assert len(lab) == 3 and len(unl) == 97
    assert sorted(lab + unl) == list(range(100))


def test_at_least_one_episode_is_labelled():
    lab, unl = labelled_split(5, 0.03, seed=0)
    assert len(lab) == 1 and len(unl) == 4


def test_the_split_is_fixed_by_the_seed():
    assert labelled_split(50, 0.1, seed=3) == labelled_split(50, 0.1, seed=3)
    assert labelled_split(50, 0.1, seed=3) != labelled_split(50, 0.1, seed=4)


def test_bad_fractions_and_empty_datasets_are_refused():
    with pytest.raises(ConfigError):
        labelled_split(10, 0.0)
    with pytest.raises(DatasetError):
        labelled_split(0)


def test_collate_pads_to_the_longest_and_marks_valid_frames():
    def item(t):
        return {"labels": torch.ones(t), "valid": torch.ones(t, dtype=torch.bool),
                "fovea": torch.full((t, 3, 2, 2), 7, dtype=torch.uint8), "episode": torch.tensor(t)}

    b = collate_episodes([item(3), item(5)])
    assert b["fovea"].shape == (2, 5, 3, 2, 2)
    assert b["valid"].tolist() == [[True] * 3 + [False] * 2, [True] * 5]
    assert b["labels"][0, 3:].sum() == 0
    assert b["episode"].tolist() == [3, 5]
