import json
from pathlib import Path

import pytest

from daa.config import (
    PRESETS,
    AnnotatorConfig,
    BackboneConfig,
    DaaConfig,
    GazeConfig,
    LanguageConfig,
    PolicyConfig,
    annotator_preset,
    dataclass_from_dict,
    preset,
)
from daa.errors import ConfigError, UnknownNameError
from daa.fovea import Fovea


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


ROOT = Path(__file__).resolve().parents[1]
OLD_CONFIGS = ("docs/results/reference-row30/config.json", "docs/results/vergence/config-v48_pol10.json")


@pytest.mark.parametrize("path", OLD_CONFIGS)
def test_configs_written_with_flat_backbone_fields_load_into_the_nested_backbone(path):
    old = json.loads((ROOT / path).read_text())
    cfg = DaaConfig.from_json(ROOT / path)
    for section in ("gaze", "policy"):
        b, flat = getattr(cfg, section).backbone, old[section]
        assert (b.name, b.channels, b.depth, b.pretrained_path) == (
            flat["backbone"], flat["backbone_channels"], flat["backbone_depth"], flat["pretrained_path"])
    for section in ("language", "fovea", "train", "data"):  # untouched sections read as before
        assert getattr(cfg, section) == DaaConfig.from_dict({section: old[section]}).__dict__[section]
    assert "backbone_channels" not in cfg.to_dict()["policy"]  # saved again in the new form
    assert DaaConfig.from_dict(cfg.to_dict()) == cfg


def test_backbone_is_one_nested_config_in_gaze_policy_and_annotator():
    tiny = preset("tiny")
    assert tiny.gaze.backbone == tiny.policy.backbone == BackboneConfig(
        "tf_efficientnetv2_b0", channels=0.25, depth=0.34)
    assert AnnotatorConfig().backbone == tiny.policy.backbone
    assert annotator_preset("paper").backbone == BackboneConfig() == preset("paper").policy.backbone
    with pytest.raises(ConfigError, match="backbone.channels"):
        BackboneConfig(channels=0.0)
    with pytest.raises(ConfigError, match="given twice"):
        DaaConfig.from_dict({"policy": {"backbone": {"depth": 0.5}, "backbone_depth": 0.5}})


def test_old_annotator_configs_with_flat_backbone_fields_still_load():
    old = {"backbone": "tf_efficientnetv2_b0", "backbone_channels": 0.5, "backbone_depth": 0.5,
           "pretrained_path": "", "fovea_size": 32, "side_frac": 0.25}
    cfg = dataclass_from_dict(AnnotatorConfig, old, "annotator")
    assert cfg.backbone == BackboneConfig("tf_efficientnetv2_b0", 0.5, 0.5)
    assert cfg.fovea == Fovea(side_frac=0.25, size=32)  # the flat fovea fields too


def test_override_reaches_nested_fields():
    cfg = preset("tiny").override(["policy.backbone.channels=0.5", "gaze.backbone.name=efficientnetv2_s"])
    assert cfg.policy.backbone.channels == 0.5 and cfg.gaze.backbone.name == "efficientnetv2_s"
    assert cfg.gaze.backbone.channels == 0.25
    with pytest.raises(UnknownNameError, match="policy.backbone field"):
        preset("tiny").override(["policy.backbone.width=3"])


def test_a_frozen_backbone_without_pretrained_weights_is_refused():
    with pytest.raises(ConfigError, match="backbone.frozen.*pretrained_path"):
        preset("tiny").override(["policy.backbone.frozen=true"])



def test_a_named_recipe_is_defined_once_and_its_config_names_it(tmp_path):
    from dataclasses import replace

    from daa.config import RECIPES, REFERENCE_RECIPE, config_named

    ref = config_named("reference")
    assert ref.recipe == "reference"
    assert replace(ref, recipe="tiny") == preset("tiny").override(list(REFERENCE_RECIPE))
    assert ref.override(["train.epochs=3"]).recipe == "reference"  # overrides keep the name
    demo, demo_policy = config_named("demo"), config_named("demo", "policy")
    assert not demo.train.vision_cache and demo_policy.train.vision_cache  # the policy's part only
    assert config_named("tiny").recipe == "tiny"
    ref.to_json(tmp_path / "c.json")
    assert config_named(str(tmp_path / "c.json")) == ref
    with pytest.raises(ConfigError, match="recipes: " + ", ".join(RECIPES)):
        config_named("best")


def test_every_policy_arch_is_built_by_its_registry_line():
    from daa.config import ABLATIONS, POLICY_ARCHS
    from daa.models import POLICIES, build_policy

    assert set(POLICIES) == set(POLICY_ARCHS)
    cfg = preset("tiny").override(["language.encoder=hash", "language.dim=32"])
    assert type(build_policy(cfg)).__name__ == "PolicyPredictor"
    rt1 = cfg.override(list(ABLATIONS["rt1"]))
    assert type(build_policy(rt1)).__name__ == "Rt1Policy"
