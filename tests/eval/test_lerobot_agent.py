"""Agent kind `lerobot`: how it is named on the command line and what it refuses. Loading
and running a LeRobot policy needs the side env: scripts/lerobot_check.py checks it there."""

from __future__ import annotations

import pytest

from daa.errors import ConfigError
from daa.eval.agents import parse_agent
from daa.eval.lerobot_agent import policy_folder


def test_a_lerobot_agent_is_named_with_its_kind():
    spec = parse_agent("lerobot:act=outputs/act")
    assert (spec.name, spec.kind, spec.run_dir) == ("act", "lerobot", "outputs/act")
    assert parse_agent("daa:small=runs/small").kind == "daa"


@pytest.mark.parametrize("text", ["lerobot:act=", "lerobot:=x", "rt2:x=y"])
def test_a_malformed_agent_is_one_error(text):
    with pytest.raises(ConfigError, match="--agent"):
        parse_agent(text)


def test_the_policy_folder_is_found_in_lerobots_output_layout(tmp_path):
    model = tmp_path / "checkpoints" / "last" / "pretrained_model"
    model.mkdir(parents=True)
    with pytest.raises(ConfigError, match="not a LeRobot policy folder"):
        policy_folder(tmp_path)
    (model / "config.json").write_text("{}")
    (model / "model.safetensors").write_bytes(b"")
    assert policy_folder(tmp_path) == model
    assert policy_folder(model) == model
