import pytest
import torch
from safetensors.torch import save_file

from daa.errors import CheckpointError, ConfigError
from daa.models.backbones import FiLM, build_backbone

TINY = dict(channel_multiplier=0.25, depth_multiplier=0.34)


def test_feature_maps_come_at_the_requested_strides():
    bb = build_backbone("tf_efficientnetv2_b0", strides=(8, 16, 32), **TINY).eval()
    feats = bb(torch.rand(2, 3, 144, 256))
    assert [f.shape[-2:] for f in feats] == [(18, 32), (9, 16), (5, 8)]
    assert [f.shape[1] for f in feats] == list(bb.channels)


def test_film_is_the_identity_at_initialisation():
    bb = build_backbone("tf_efficientnetv2_b0", film_dim=8, **TINY).eval()
    x, cond = torch.rand(2, 3, 64, 64), torch.randn(2, 8)
    with torch.no_grad():
        conditioned = bb(x, cond)[0]
        films, bb.films = bb.films, None
        plain = bb(x)[0]
        bb.films = films
        assert torch.allclose(conditioned, plain)
        torch.nn.init.normal_(bb.films[-1][-1].proj.weight)
        assert not torch.allclose(bb(x, cond)[0], plain)


def test_film_scales_and_shifts_per_channel():
    film = FiLM(3, 2)
    with torch.no_grad():
        film.proj.bias.copy_(torch.tensor([1.0, -0.5, 2.0, 0.0]))  # gamma (1, -0.5), beta (2, 0)
    x = torch.ones(1, 2, 1, 1)
    out = film(x, torch.zeros(1, 3))
    assert torch.allclose(out.flatten(), torch.tensor([2.0 * 1 + 2.0, 0.5 * 1 + 0.0]))


def test_a_film_backbone_needs_its_conditioning():
    bb = build_backbone("tf_efficientnetv2_b0", film_dim=4, **TINY)
    with pytest.raises(ValueError, match="cond"):
        bb(torch.rand(1, 3, 32, 32))


def test_local_timm_weights_load_and_reproduce_the_network(tmp_path):
    a = build_backbone("tf_efficientnetv2_b0", **TINY).eval()
    path = tmp_path / "weights.safetensors"
    save_file({k: v.contiguous() for k, v in a.timm_state_dict().items()}, str(path))
    b = build_backbone("tf_efficientnetv2_b0", pretrained_path=path, film_dim=4, **TINY).eval()
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        assert torch.allclose(a(x)[0], b(x, torch.randn(1, 4))[0])


def test_bad_weight_files_are_reported(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        build_backbone("tf_efficientnetv2_b0", pretrained_path=tmp_path / "none.safetensors", **TINY)
    path = tmp_path / "partial.safetensors"
    save_file({"conv_stem.weight": torch.zeros(1)}, str(path))
    with pytest.raises(CheckpointError, match="partial.safetensors"):
        build_backbone("tf_efficientnetv2_b0", pretrained_path=path, **TINY)


def test_unknown_backbone_names_are_config_errors():
    with pytest.raises(ConfigError, match="resnet9000"):
        build_backbone("resnet9000")
