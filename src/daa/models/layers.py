"""Small building blocks shared by the gaze and policy networks."""

from __future__ import annotations

import math

import torch
from torch import nn


def sincos_2d(rows: int, cols: int, dim: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """Fixed 2-D sine-cosine positional encoding [rows*cols, dim], row-major.

    Half the channels encode the row, half the column (Vaswani et al. per axis). Fixed,
    not learned, so one network takes any grid size (fovea or resized whole frame)."""
    if dim % 4:
        raise ValueError(f"2-D sine-cosine encoding needs dim divisible by 4, got {dim}")
    quarter = dim // 4
    freq = torch.exp(-math.log(10000.0) * torch.arange(quarter, device=device, dtype=dtype) / quarter)
    r = torch.arange(rows, device=device, dtype=dtype)[:, None] * freq  # [rows, q]
    c = torch.arange(cols, device=device, dtype=dtype)[:, None] * freq  # [cols, q]
    r = torch.cat([r.sin(), r.cos()], -1)[:, None, :].expand(rows, cols, 2 * quarter)
    c = torch.cat([c.sin(), c.cos()], -1)[None, :, :].expand(rows, cols, 2 * quarter)
    return torch.cat([r, c], -1).reshape(rows * cols, dim)


def encoder_layer(width: int, heads: int, ffn: int, dropout: float) -> nn.TransformerEncoderLayer:
    """Pre-norm Transformer encoder layer (stabler than post-norm for deep stacks)."""
    return nn.TransformerEncoderLayer(
        width, heads, ffn, dropout, activation="gelu", batch_first=True, norm_first=True
    )


def decoder_layer(width: int, heads: int, ffn: int, dropout: float) -> nn.TransformerDecoderLayer:
    """Pre-norm Transformer decoder layer: self-attention, cross-attention to memory, FFN."""
    return nn.TransformerDecoderLayer(
        width, heads, ffn, dropout, activation="gelu", batch_first=True, norm_first=True
    )
