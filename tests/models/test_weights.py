import pytest
import torch
from safetensors.torch import load_file

from daa.errors import CheckpointError
from daa.models.backbones import build_backbone
from daa.models.weights import lite0_timm_weights, rename_to_timm


@pytest.fixture(scope="module")
def lite0(tmp_path_factory):
    return lite0_timm_weights(tmp_path_factory.mktemp("w") / "lite0.safetensors")


def test_the_shipped_lite0_weights_load_into_timms_lite0_and_are_imagenet_trained(lite0):
    weights = load_file(str(lite0))
    assert not any(k.startswith("classifier.") for k in weights)
    backbone = build_backbone("efficientnet_lite0", lite0, film_dim=8, strides=(16,))
    own = backbone.timm_state_dict()
    assert all(torch.equal(own[k], weights[k]) for k in own)
    # trained batch norm statistics, not a fresh network's zeros and ones
    assert weights["bn1.running_var"].std() > 0.1 and weights["bn1.running_mean"].abs().mean() > 0.01


def test_a_frozen_backbone_gets_no_gradient_and_keeps_its_batch_norm_statistics(lite0):
    backbone = build_backbone("efficientnet_lite0", lite0, film_dim=8, strides=(16,), frozen=True)
    before = {k: v.clone() for k, v in backbone.timm_state_dict().items()}
    backbone.train()  # what a trainer calls every step
    assert not backbone.training and not any(p.requires_grad for p in backbone.parameters())
    out = backbone(torch.rand(2, 3, 64, 64), torch.randn(2, 8))[0]
    assert out.shape == (2, 112, 4, 4) and not out.requires_grad
    assert all(torch.equal(before[k], v) for k, v in backbone.timm_state_dict().items())


def test_weights_of_another_layout_are_refused_naming_the_tensor():
    with pytest.raises(CheckpointError, match="a.weight has shape"):
        rename_to_timm({"a.weight": torch.zeros(3)}, {"conv_stem.weight": torch.zeros(4)})


def test_the_package_name_as_pretrained_path_loads_the_same_weights_as_the_written_file(lite0):
    from daa.config import preset
    from daa.models import build_policy
    from daa.models.weights import LITE0_PACKAGE

    base = ["language.encoder=hash", "language.dim=32", "policy.backbone.name=efficientnet_lite0",
            "policy.backbone.channels=1.0", "policy.backbone.depth=1.0", "policy.vision_stride=16"]
    by_name = build_policy(preset("tiny").override([*base, f"policy.backbone.pretrained_path={LITE0_PACKAGE}"]))
    by_file = build_policy(preset("tiny").override([*base, f"policy.backbone.pretrained_path={lite0}"]))
    a, b = by_name.backbone.timm_state_dict(), by_file.backbone.timm_state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
