import json

import pytest

from daa.config import PRESETS, DaaConfig, GazeConfig, LanguageConfig, PolicyConfig, preset
from daa.errors import ConfigError, UnknownNameError


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_round_trips_through_json(name, tmp_path):
    cfg = preset(name)
    assert DaaConfig.from_dict(cfg.to_dict()) == cfg
    path = tmp_path / "config.json"
    cfg.to_json(path)
    assert DaaConfig.from_json(path) == cfg
    assert DaaConfig.from_json(cfg.to_json()) == cfg


def test_tuple_fields_come_back_as_tuples():
    cfg = DaaConfig.from_dict({"data": {"tasks": ["grasp the nut"], "task_groups": []}})
    assert cfg.data.tasks == ("grasp the nut",)
    assert DaaConfig.from_dict(cfg.to_dict()) == cfg


def test_unknown_key_is_an_error_naming_the_key():
    d = preset("tiny").to_dict()
    d["policy"]["widht"] = 3
    with pytest.raises(ConfigError, match="policy.widht"):
        DaaConfig.from_dict(d)
    with pytest.raises(ConfigError, match="optimiser"):
        DaaConfig.from_dict({"optimiser": {}})


def test_wrong_type_is_an_error_naming_the_field():
    with pytest.raises(ConfigError, match="policy.width"):
        DaaConfig.from_dict({"policy": {"width": "wide"}})
    with pytest.raises(ConfigError, match="policy.dual_action"):
        DaaConfig.from_dict({"policy": {"dual_action": 1}})


def test_missing_keys_take_defaults():
    assert DaaConfig.from_dict({}) == DaaConfig()


@pytest.mark.parametrize(
    "make",
    [
        lambda: PolicyConfig(width=100, heads=12),
        lambda: PolicyConfig(horizon=0),
        lambda: GazeConfig(grid_rows=17),
        lambda: GazeConfig(image_height=144, image_width=256, grid_rows=18, grid_cols=16),
        lambda: LanguageConfig(encoder="minilm", dim=768),
    ],
)
def test_inconsistent_values_are_rejected(make):
    with pytest.raises(ConfigError):
        make()


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(UnknownNameError, match="tiny"):
        preset("huge")
    with pytest.raises(UnknownNameError, match="foveated"):
        PolicyConfig(vision="peripheral")


def test_override_parses_values_and_validates():
    cfg = preset("tiny").override(["policy.dual_action=false", "language.encoder=hash", "policy.width=32"])
    assert cfg.policy.dual_action is False and cfg.policy.width == 32
    assert cfg.language.encoder == "hash"
    with pytest.raises(UnknownNameError, match="policy field"):
        preset("tiny").override(["policy.size=3"])
    with pytest.raises(ConfigError, match="section.field=value"):
        preset("tiny").override(["width=3"])


def test_unreadable_or_invalid_json_names_the_file(tmp_path):
    with pytest.raises(ConfigError, match="missing.json"):
        DaaConfig.from_json(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match="bad.json"):
        DaaConfig.from_json(bad)


def test_paper_preset_matches_the_paper():
    cfg = preset("paper")
    p = cfg.policy
    assert (p.enc_layers, p.dec_layers, p.width, p.ffn, p.horizon) == (12, 12, 768, 3072, 20)
    assert (cfg.gaze.image_height, cfg.gaze.image_width) == (144, 256)
    assert (cfg.gaze.grid_rows, cfg.gaze.grid_cols) == (18, 32)
    assert (cfg.fovea.side_frac, cfg.fovea.size) == (0.2, 256)
    assert (cfg.train.lr, cfg.train.lr_min, cfg.train.epochs) == (1e-5, 1e-6, 30)
    assert json.loads(cfg.to_json())["language"]["encoder"] == "declutr"
