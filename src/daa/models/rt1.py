"""RT-1 as the paper's baseline, behind the policy predictor's interface.

The network is `robotic-transformer-pytorch`'s (the code the paper cites): MaxViT with
FiLM text conditioning, TokenLearner, a Transformer, and 256 bins per action dimension.
Modified as the paper did: the current frame only (no six-frame history), and the 20-D
dual-arm action. Its text conditioner would download T5 when built; here it is given the
project's own offline language embeddings (`OfflineText`), so nothing downloads.

What it predicts is the one-step delta a(t) - s(t) (the commanded target minus the
measured state, in the normaliser's delta units: the No-dual policy's local action),
binned uniformly over [-action_range, action_range]; the controller runs it as it runs
No-dual, a new action every step. `RT-1 with gaze` takes the left fovea instead of the
whole left frame, with both arms' (normalised) states and the gaze as constant extra input
channels, "to avoid making too many changes to the original RT-1 structure".
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from daa.config import PolicyConfig, Rt1Config
from daa.data.schema import GAZE_DIM, STATE_DIM
from daa.errors import ConfigError
from daa.models.language import LanguageEmbedding

OFFLINE_TEXT = "daa-offline"
"""The conditioner's model type under which `OfflineText` is registered."""


class OfflineText:
    """A text "model" for `classifier_free_guidance_pytorch`'s conditioner that only states
    the embedding width: daa always passes its own embeddings (`text_embeds`)."""

    def __init__(self, dim, text_embed_pad_value: float = 0.0):
        self.dim_latent = int(dim)

    def embed_text(self, texts):
        raise RuntimeError("RT-1 here is conditioned on daa's language embeddings (text_embeds), "
                           "never on raw text")


def register_offline_text() -> None:
    """Make `OFFLINE_TEXT` a model type of the conditioner (its registry is a module dict;
    `MODEL_TYPES` is a view of it). Idempotent."""
    from classifier_free_guidance_pytorch import classifier_free_guidance_pytorch as cfg

    cfg.CONDITION_CONFIG.setdefault(OFFLINE_TEXT, OfflineText)


def to_bins(x: torch.Tensor, cfg: Rt1Config) -> torch.Tensor:
    """Normalised deltas [..., D] -> their nearest bin [..., D] (long), clipped to the range."""
    r, n = cfg.action_range, cfg.action_bins
    return torch.round((x.clamp(-r, r) + r) / (2 * r) * (n - 1)).long()


def from_bins(index: torch.Tensor, cfg: Rt1Config) -> torch.Tensor:
    """Bin indices [..., D] -> the normalised deltas they stand for."""
    r, n = cfg.action_range, cfg.action_bins
    return index.float() / (n - 1) * (2 * r) - r


@dataclass
class Rt1Output:
    """What RT-1 predicts for one frame, in the fields the controller reads of a
    `PolicyOutput` (no goal, no global action, no chunk)."""

    logits: torch.Tensor
    """[B, 20, bins] per-dimension bin logits."""
    local: torch.Tensor
    """[B, 20] the chosen bins' deltas a(t) - s(t), normalised (RT-1 acts on the argmax;
    `rt1.decode = "sample"` draws them when not training)."""
    global_traj: None = None
    global_valid_logits: None = None
    local_chunk: None = None


class Rt1Policy(nn.Module):
    """RT-1 (or RT-1 with gaze, `cfg.vision = "foveated"`) with `PolicyPredictor`'s
    forward signature, so training, checkpoints and the controller take it unchanged."""

    @classmethod
    def from_config(cls, cfg) -> Rt1Policy:
        """RT-1 of a whole `DaaConfig`: its images at the fovea's size (`daa.models.build_policy`)."""
        return cls(cfg.policy, cfg.language.dim, cfg.fovea.size)

    def __init__(self, cfg: PolicyConfig, lang_dim: int, image_size: int):
        super().__init__()
        with warnings.catch_warnings():  # its type hints use typing.Callable, which beartype flags
            warnings.filterwarnings("ignore", module="beartype")
            try:
                from robotic_transformer_pytorch import RT1, MaxViT
            except ImportError as e:
                raise ConfigError(f"the RT-1 baseline needs its library ({e}): pip install "
                                  "'daa[baselines]' (make setup installs it)") from e

        r = cfg.rt1
        if image_size % r.image_multiple:
            raise ConfigError(f"RT-1's input side (fovea.size = {image_size}) must be a multiple of "
                              f"{r.image_multiple} (policy.rt1.window * 2^stages), e.g. "
                              f"{max(1, round(image_size / r.image_multiple)) * r.image_multiple}")
        register_offline_text()
        self.cfg = cfg
        self.sees_gaze = cfg.vision != "global"
        self.extra_channels = STATE_DIM + GAZE_DIM if self.sees_gaze else 0
        vit = MaxViT(num_classes=1, dim=r.dim, dim_conv_stem=r.dim, dim_head=r.dim_head, depth=r.depth,
                     window_size=r.window, dropout=r.dropout, channels=3 + self.extra_channels)
        self.net = RT1(vit=vit, num_actions=STATE_DIM, action_bins=r.action_bins, depth=r.layers,
                       heads=r.heads, dim_head=r.head_dim, token_learner_num_output_tokens=r.tokens,
                       cond_drop_prob=0.0,
                       conditioner_kwargs=dict(model_types=OFFLINE_TEXT, model_names=lang_dim))
        del self.net.vit.mlp_head  # RT-1 reads MaxViT's feature map, never its classifier

    # the policy predictor's hooks: RT-1 acts in the normaliser's units and anchors nothing
    def set_state_stats(self, *args, **kwargs) -> None:
        pass

    def set_camera(self, calibration) -> None:
        pass

    has_camera = False

    def forward(self, fovea_left: torch.Tensor, fovea_right: torch.Tensor, state: torch.Tensor,
                gaze: torch.Tensor, lang: LanguageEmbedding,
                previous: torch.Tensor | None = None) -> Rt1Output:
        """fovea_left [B,3,S,S] in [0,1] (the whole left frame resized, or its fovea with
        `sees_gaze`); fovea_right and previous unused (one camera, one frame); state [B,20]
        normalised; gaze [B,4] in [0,1], NaN = lost."""
        x = fovea_left
        if self.sees_gaze:
            g = torch.nan_to_num(gaze.to(x.dtype), nan=0.5)
            planes = torch.cat([state.to(x.dtype), g], -1)[:, :, None, None]
            x = torch.cat([x, planes.expand(-1, -1, *x.shape[-2:])], 1)
        logits = self.net(x[:, :, None], text_embeds=lang.pooled.to(x.dtype), cond_drop_prob=0.0)[:, 0]
        if self.cfg.rt1.decode == "sample" and not self.training:
            chosen = torch.distributions.Categorical(logits=logits.float()).sample()
        else:
            chosen = logits.argmax(-1)
        return Rt1Output(logits, from_bins(chosen, self.cfg.rt1))

    def loss(self, out: Rt1Output, targets: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Cross-entropy of every dimension's bin of the target delta targets["local"] [B,20]
        ("action"), and the mean absolute error of the argmax deltas ("local_l1", in the
        delta's std: the same units as the DAA policy's local loss, for a look across)."""
        target = targets["local"].float()
        bins = to_bins(target, self.cfg.rt1)
        ce = F.cross_entropy(out.logits.flatten(0, 1), bins.flatten())
        return {"action": ce, "local_l1": (out.local - target).abs().mean().detach(), "total": ce}
