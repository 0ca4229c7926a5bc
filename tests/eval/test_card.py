"""A shipped folder's model card: the Hub's YAML header, the provenance, the evaluations."""

import shutil
from pathlib import Path

import pytest

from daa.errors import ConfigError
from daa.eval.card import write_card
from daa.eval.metrics import EpisodeResult
from daa.eval.results import save_results

REFERENCE = Path(__file__).resolve().parents[2] / "models" / "reference"


def test_the_card_pools_each_labels_evaluations_per_task_group(tmp_path):
    folder = tmp_path / "ref"
    shutil.copytree(REFERENCE, folder)
    for name, outcomes in {"a": [True, False], "b": [True, True, False]}.items():
        eps = [EpisodeResult("ref", "grasp", "grasp", s, ok, 10) for s, ok in enumerate(outcomes)]
        eps += [EpisodeResult("expert", "grasp", "grasp", s, True, 10) for s in range(len(outcomes))]
        save_results(tmp_path / name, eps, {})
    card = write_card(folder, {"held-out": [tmp_path / "a", tmp_path / "b"]}).read_text()
    assert card.startswith("---\nlibrary_name: daa\n")
    assert "| command | `daa reference" in card  # from its provenance.json
    assert "| held-out | 60% (3/5, " in card and card.rstrip().endswith("| 3/5 |")


def test_a_folder_of_two_agents_is_refused(tmp_path):
    save_results(tmp_path / "e", [EpisodeResult(a, "grasp", "grasp", 0, True, 10) for a in ("x", "y")], {})
    with pytest.raises(ConfigError, match="one agent"):
        write_card(REFERENCE, {"both": [tmp_path / "e"]})
