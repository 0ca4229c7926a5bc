"""EfficientNetV2 backbones from timm, optionally FiLM-conditioned on language.

RT-1 and the paper condition the vision network on the instruction with a FiLM layer
after every MBConv block. Each FiLM layer maps the pooled language embedding to a
per-channel scale and shift, `x * (1 + gamma) + beta`, with zero-initialised weights so a
fresh (or pretrained) backbone starts out exactly as it was: FiLM begins as the identity.

The timm network is built with `pretrained=False` (nothing downloads) and truncated after
the deepest stage that is asked for; its classifier head is dropped. Weights come from a
local safetensors file in timm's own key names when one is given.
"""

from __future__ import annotations

from pathlib import Path

import timm
import torch
from torch import nn

from daa.config import BackboneConfig
from daa.errors import CheckpointError, ConfigError

# ImageNet statistics: backbones take images in [0, 1] and standardise them themselves.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class FiLM(nn.Module):
    """Feature-wise affine modulation `x * (1 + gamma(c)) + beta(c)`, identity at init."""

    def __init__(self, cond_dim: int, channels: int):
        super().__init__()
        self.proj = nn.Linear(cond_dim, 2 * channels)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        # x [B, C, H, W], cond [B, cond_dim]
        gamma, beta = self.proj(cond)[:, :, None, None].chunk(2, dim=1)
        return x * (1.0 + gamma) + beta


class Backbone(nn.Module):
    """A truncated timm EfficientNet returning feature maps at the requested strides.

    `forward(images [B,3,H,W] in [0,1], cond [B,film_dim] or None) -> list of [B,C_i,H/s_i,W/s_i]`
    in the order of `strides`; `channels` gives each C_i.
    """

    def __init__(
        self,
        net: nn.Module,
        strides: tuple[int, ...],
        film_dim: int | None,
    ):
        super().__init__()
        info = {}  # stride -> (stage index, channels), the deepest stage at that stride
        for entry in net.feature_info:
            stage = int(entry["module"].split(".")[1])
            info[int(entry["reduction"])] = (stage, int(entry["num_chs"]))
        missing = [s for s in strides if s not in info]
        if missing:
            raise ConfigError(f"backbone has no feature map at stride {missing[0]}; has {sorted(info)}")
        self.strides = tuple(strides)
        self.out_stages = tuple(info[s][0] for s in strides)
        self.channels = tuple(info[s][1] for s in strides)
        last = max(self.out_stages)
        self.conv_stem, self.bn1 = net.conv_stem, net.bn1
        self.blocks = nn.Sequential(*list(net.blocks)[: last + 1])
        self.film_dim = film_dim
        self.films = None
        if film_dim is not None:
            self.films = nn.ModuleList(
                nn.ModuleList(FiLM(film_dim, _out_channels(block)) for block in stage)
                for stage in self.blocks
            )
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        self.frozen = False  # `freeze` sets it

    def freeze(self) -> None:
        """No gradient to any weight (FiLM included) and batch norm in eval mode for good."""
        self.frozen = True
        self.requires_grad_(False)
        super().train(False)

    def train(self, mode: bool = True) -> Backbone:
        return super().train(mode and not self.frozen)

    def forward(self, images: torch.Tensor, cond: torch.Tensor | None = None) -> list[torch.Tensor]:
        if self.films is not None and cond is None:
            raise ValueError("this backbone is FiLM-conditioned: pass cond [B, film_dim]")
        x = (images - self.mean) / self.std
        if x.device.type == "cpu":  # oneDNN's fast layout: 1.2x a gaze training step, 1.7x frozen maps
            x = x.contiguous(memory_format=torch.channels_last)
        x = self.bn1(self.conv_stem(x))
        feats = {}
        for i, stage in enumerate(self.blocks):
            for j, block in enumerate(stage):
                x = block(x)
                if self.films is not None:
                    x = self.films[i][j](x, cond)
            feats[i] = x
        return [feats[s] for s in self.out_stages]

    def timm_state_dict(self) -> dict[str, torch.Tensor]:
        """This backbone's weights under timm's key names (FiLM layers excluded)."""
        sd = {}
        for prefix, module in (("conv_stem", self.conv_stem), ("bn1", self.bn1), ("blocks", self.blocks)):
            sd.update({f"{prefix}.{k}": v for k, v in module.state_dict().items()})
        return sd

    def load_timm_weights(self, path: str | Path) -> None:
        """Load a safetensors file of timm weights, or the weights a package ships by its
        name (`daa.models.weights.LITE0_PACKAGE`); keys beyond the truncation are ignored."""
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        from daa.models.weights import LITE0_PACKAGE, lite0_tensors

        if str(path) == LITE0_PACKAGE:
            weights = lite0_tensors()
        else:
            path = Path(path)
            if not path.is_file():
                raise CheckpointError(f"{path}: backbone weights not found")
            try:
                weights = load_file(str(path))
            except (SafetensorError, OSError) as e:
                raise CheckpointError(f"{path}: not a readable safetensors file ({e})") from e
        own = self.timm_state_dict()
        missing = [k for k in own if k not in weights]
        if missing:
            raise CheckpointError(f"{path}: lacks {len(missing)} backbone weights, e.g. {missing[0]}")
        wrong = [k for k in own if tuple(weights[k].shape) != tuple(own[k].shape)]
        if wrong:
            k = wrong[0]
            raise CheckpointError(
                f"{path}: {k} has shape {tuple(weights[k].shape)}, the backbone needs {tuple(own[k].shape)}"
            )
        with torch.no_grad():
            for k, v in own.items():
                v.copy_(weights[k])


def _out_channels(block: nn.Module) -> int:
    """Output channels of a timm EfficientNet block (ConvBnAct, EdgeResidual, InvertedResidual...)."""
    convs = [m for m in block.modules() if isinstance(m, nn.Conv2d)]
    return convs[-1].out_channels


def build_backbone(
    name: str,
    pretrained_path: str | Path | None = None,
    film_dim: int | None = None,
    *,
    strides: tuple[int, ...] = (32,),
    channel_multiplier: float = 1.0,
    depth_multiplier: float = 1.0,
    frozen: bool = False,
) -> Backbone:
    """An EfficientNetV2 backbone by timm name, FiLM after every block when `film_dim` is set.

    `channel_multiplier` / `depth_multiplier` shrink the network (CPU-sized presets); they
    must stay 1 for the weights of the named model to fit. `frozen` keeps the loaded
    weights fixed (`Backbone.freeze`).
    """
    kwargs = {}
    if channel_multiplier != 1.0:
        kwargs["channel_multiplier"] = channel_multiplier
    if depth_multiplier != 1.0:
        kwargs["depth_multiplier"] = depth_multiplier
    if name not in timm.list_models(name):
        raise ConfigError(f"unknown timm backbone {name!r} (see timm.list_models('*efficientnet*'))")
    try:
        net = timm.create_model(name, pretrained=False, num_classes=0, global_pool="", **kwargs)
    except TypeError as e:
        raise ConfigError(f"backbone {name!r} does not take channel/depth multipliers: {e}") from e
    if not hasattr(net, "blocks") or not hasattr(net, "feature_info"):
        raise ConfigError(f"backbone {name!r} is not an EfficientNet-style timm model")
    backbone = Backbone(net, strides, film_dim)
    if pretrained_path:
        backbone.load_timm_weights(pretrained_path)
    if frozen:
        backbone.freeze()
    return backbone


def backbone_from_config(cfg: BackboneConfig, film_dim: int | None = None, *,
                         strides: tuple[int, ...] = (32,)) -> Backbone:
    """`build_backbone` from a config's `BackboneConfig`: the one way every model builds its
    backbone (gaze predictor, policy, annotator)."""
    return build_backbone(cfg.name, cfg.pretrained_path or None, film_dim, strides=strides,
                          channel_multiplier=cfg.channels, depth_multiplier=cfg.depth, frozen=cfg.frozen)
