"""The dataset card says what the dataset holds, counted from the dataset itself."""

from __future__ import annotations

from daa.data.card import CARD_NAME, write_dataset_card
from daa.data.reader import DaaDataset
from daa.data.validate import validate_dataset


def test_card_counts_the_whole_dataset_and_keeps_it_valid(tmp_path, tiny_schema, write_eps):
    root = tmp_path / "ds"
    write_eps(root, tiny_schema, [5, 7, 4], tasks=["pick the cube", "put it down", "pick the cube"])
    path = write_dataset_card(root, "daa generate --out ds --episodes 2")
    text = path.read_text()
    assert path == root / CARD_NAME
    assert text.startswith("---\nlicense: apache-2.0\n") and "- LeRobot" in text
    assert "- episodes: 3, frames: 16" in text
    assert "| grasp | 2 |" in text and "| place | 1 |" in text
    assert "- pick the cube" in text and "- put it down" in text
    assert "| `observation.state` | float32 | (20,) |" in text
    assert "daa generate --out ds --episodes 2" in text
    assert validate_dataset(root, deep=True) == []  # the card is not taken for a stray file
    with DaaDataset(root) as ds:
        assert ds.num_episodes == 3
