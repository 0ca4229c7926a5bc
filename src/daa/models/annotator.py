"""The dual-action annotator: per-frame EfficientNetV2 + a 3-layer Transformer over time.

The paper labelled about 6,000 of 224k episodes by hand and trained this network to label
the rest; the same network picks the mode online at test time (Appendix A). Each frame's
image (the fovea crop around the gaze, the low-resolution global view, or both) goes
through a small EfficientNetV2, is pooled to one vector and becomes one token; a
Transformer encoder over the episode's tokens gives one logit of "local action" per frame.

Two attention patterns share the same weights:
- `offline`: every frame sees the whole episode (labelling recorded data);
- `causal`: frame t sees frames t-window+1 .. t only (online use). Because every layer
  looks back at most `window` frames, `AnnotatorStream` reproduces the causal outputs
  exactly, one frame at a time, by caching each layer's keys and values of the last
  `window` frames.

Positions are the absolute frame index since the episode's start (sine-cosine), so a
clip cut from the middle of an episode and the streaming step both know where they are.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from daa.config import ATTENTION_MODES, AnnotatorConfig
from daa.errors import ConfigError, UnknownNameError
from daa.models.backbones import backbone_from_config


def sincos_time(frames: torch.Tensor, dim: int) -> torch.Tensor:
    """Sine-cosine encoding of frame indices: [...] int -> [..., dim] float."""
    half = dim // 2
    freq = torch.exp(-math.log(10000.0) * torch.arange(half, device=frames.device) / half)
    angle = frames.to(torch.float32)[..., None] * freq
    return torch.cat([angle.sin(), angle.cos()], dim=-1)


def attention_mask(frames: torch.Tensor, valid: torch.Tensor, mode: str, window: int) -> torch.Tensor:
    """Which key frame each query frame may attend to: [B, T] -> [B, 1, T, T] bool.

    frames: absolute frame index of each token, valid: False on padding. Offline: every
    valid key. Causal: valid keys with query - window < key <= query (by frame index).
    """
    if mode not in ATTENTION_MODES:
        raise UnknownNameError("attention mode", mode, ATTENTION_MODES)
    allowed = valid[:, None, :].expand(-1, frames.shape[1], -1)
    if mode == "causal":
        lag = frames[:, :, None] - frames[:, None, :]  # query - key
        allowed = allowed & (lag >= 0) & (lag < window)
    # A padded query may see nothing; let it see itself so softmax stays finite.
    eye = torch.eye(frames.shape[1], dtype=torch.bool, device=frames.device)[None]
    return (allowed | (eye & ~valid[:, :, None]))[:, None]


class TimeBlock(nn.Module):
    """Pre-norm Transformer layer over time, with a one-frame step for streaming."""

    def __init__(self, width: int, heads: int, ffn: int, dropout: float):
        super().__init__()
        self.heads = heads
        self.ln1 = nn.LayerNorm(width)
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)
        self.ln2 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(nn.Linear(width, ffn), nn.GELU(), nn.Linear(ffn, width))
        self.drop = nn.Dropout(dropout)
        self.p_attn = dropout

    def _split(self, x: torch.Tensor) -> torch.Tensor:
        b, t, c = x.shape  # -> [B, heads, T, C / heads]
        return x.view(b, t, self.heads, c // self.heads).transpose(1, 2)

    def _attend(self, x: torch.Tensor, q, k, v, mask) -> torch.Tensor:
        p = self.p_attn if self.training else 0.0
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=p)
        b, _, t, _ = y.shape
        x = x + self.drop(self.proj(y.transpose(1, 2).reshape(b, t, -1)))
        return x + self.drop(self.mlp(self.ln2(x)))

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        # x [B, T, C], mask [B, 1, T, T] bool
        q, k, v = (self._split(a) for a in self.qkv(self.ln1(x)).chunk(3, dim=-1))
        return self._attend(x, q, k, v, mask)

    def step(self, x: torch.Tensor, cache: dict, window: int) -> torch.Tensor:
        """One new frame x [B, 1, C] against the cached keys/values of the last frames."""
        q, k, v = (self._split(a) for a in self.qkv(self.ln1(x)).chunk(3, dim=-1))
        if "k" in cache:
            k = torch.cat([cache["k"], k], dim=2)[:, :, -window:]
            v = torch.cat([cache["v"], v], dim=2)[:, :, -window:]
        cache["k"], cache["v"] = k, v
        return self._attend(x, q, k, v, None)


class Annotator(nn.Module):
    """Images of an episode -> per-frame logit of local action.

    `forward(fovea [B,T,3,S,S] | None, global_view [B,T,3,h,w] | None, gaze [B,T,2] | None,
    frames [B,T] int, valid [B,T] bool, mode) -> logits [B,T]`. Images are uint8 0..255 or
    float in [0, 1], at any size (resized to the configured one).
    """

    def __init__(self, cfg: AnnotatorConfig):
        super().__init__()
        self.cfg = cfg

        def backbone():
            return backbone_from_config(cfg.backbone)

        self.fovea_net = backbone() if cfg.uses_fovea else None
        self.global_net = backbone() if cfg.uses_global else None
        self.fovea_proj = nn.Linear(self.fovea_net.channels[-1], cfg.width) if cfg.uses_fovea else None
        self.global_proj = (nn.Linear(self.global_net.channels[-1], cfg.width)
                            if cfg.uses_global else None)
        self.gaze_proj = nn.Linear(2, cfg.width) if cfg.use_gaze else None
        self.drop = nn.Dropout(cfg.dropout)
        self.blocks = nn.ModuleList(
            TimeBlock(cfg.width, cfg.heads, cfg.ffn, cfg.dropout) for _ in range(cfg.layers)
        )
        self.ln_f = nn.LayerNorm(cfg.width)
        self.head = nn.Linear(cfg.width, 1)

    @staticmethod
    def _images(x: torch.Tensor, height: int, width: int) -> torch.Tensor:
        """[N, 3, H, W] uint8 or float -> float in [0, 1] at height x width."""
        x = x.float() / 255.0 if x.dtype == torch.uint8 else x.float()
        if x.shape[-2:] != (height, width):
            x = F.interpolate(x, size=(height, width), mode="bilinear", antialias=True,
                              align_corners=False)
        return x

    def frame_tokens(self, fovea=None, global_view=None, gaze=None, valid=None) -> torch.Tensor:
        """Per-frame tokens before time encoding: images [B, T, 3, H, W] -> [B, T, width].

        With `valid` [B, T], padding frames skip the backbone (their token is zero), so they
        do not enter the batch-norm statistics in training.
        """
        cfg, parts = self.cfg, []
        for net, proj, imgs, size, name in (
            (self.fovea_net, self.fovea_proj, fovea, (cfg.fovea.size, cfg.fovea.size), "fovea"),
            (self.global_net, self.global_proj, global_view,
             (cfg.global_height, cfg.global_width), "global_view"),
        ):
            if net is None:
                continue
            if imgs is None:
                raise ConfigError(f"annotator with inputs={cfg.inputs!r} needs {name} images")
            b, t = imgs.shape[:2]
            flat = imgs.reshape(b * t, *imgs.shape[2:])
            keep = None if valid is None else valid.reshape(b * t)
            x = self._images(flat if keep is None else flat[keep], *size)
            feat = proj(net(x)[-1].mean(dim=(2, 3)))  # global average pool -> [N, width]
            if keep is not None:
                feat = feat.new_zeros(b * t, feat.shape[-1]).index_copy(
                    0, keep.nonzero().squeeze(1), feat)
            parts.append(feat.view(b, t, -1))
        tokens = torch.stack(parts).sum(0)
        if self.gaze_proj is not None:
            if gaze is None:
                raise ConfigError("annotator with use_gaze=True needs the gaze [B, T, 2]")
            tokens = tokens + self.gaze_proj(gaze.to(tokens.dtype) - 0.5)
        return tokens

    def temporal(self, tokens: torch.Tensor, frames: torch.Tensor, valid: torch.Tensor,
                 mode: str) -> torch.Tensor:
        """Frame tokens [B, T, width] -> logits [B, T] with `offline` or `causal` attention."""
        x = self.drop(tokens + sincos_time(frames, self.cfg.width))
        mask = attention_mask(frames, valid, mode, self.cfg.window)
        for block in self.blocks:
            x = block(x, mask)
        return self.head(self.ln_f(x)).squeeze(-1)

    def forward(self, fovea=None, global_view=None, gaze=None, frames=None, valid=None,
                mode: str = "offline") -> torch.Tensor:
        tokens = self.frame_tokens(fovea, global_view, gaze, valid)
        b, t = tokens.shape[:2]
        if frames is None:
            frames = torch.arange(t, device=tokens.device).expand(b, t)
        if valid is None:
            valid = torch.ones(b, t, dtype=torch.bool, device=tokens.device)
        return self.temporal(tokens, frames, valid, mode)


class AnnotatorStream:
    """Causal mode one frame at a time: the online mode source of the controller.

    Keeps each layer's keys and values of the last `window` frames, so `step` costs one
    frame's backbone pass plus `layers` attention rows, and its outputs equal
    `Annotator(..., mode="causal")` on the whole episode (in eval mode).
    `reset()` starts a new episode; `step(...)` returns p(local) of the new frame.
    """

    def __init__(self, model: Annotator):
        self.model = model
        self.reset()

    def reset(self) -> None:
        self.t = 0
        self.caches: list[dict] = [{} for _ in self.model.blocks]

    @torch.no_grad()
    def step_logit(self, fovea=None, global_view=None, gaze=None) -> torch.Tensor:
        """One frame per stream: images [B, 3, H, W], gaze [B, 2] -> logits [B]."""
        m = self.model
        m.eval()
        tokens = m.frame_tokens(_add_time(fovea), _add_time(global_view), _add_time(gaze))
        frames = torch.full(tokens.shape[:2], self.t, device=tokens.device)
        x = tokens + sincos_time(frames, m.cfg.width)
        for block, cache in zip(m.blocks, self.caches, strict=True):
            x = block.step(x, cache, m.cfg.window)
        self.t += 1
        return m.head(m.ln_f(x))[:, 0, 0]

    def step(self, fovea=None, global_view=None, gaze=None) -> torch.Tensor:
        """p(local action) [B] of the new frame."""
        return torch.sigmoid(self.step_logit(fovea, global_view, gaze))


def _add_time(x: torch.Tensor | None) -> torch.Tensor | None:
    """[B, ...] -> [B, 1, ...] (one frame as a sequence of length 1)."""
    return None if x is None else x[:, None]


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
