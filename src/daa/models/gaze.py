"""The gaze predictor: where would the demonstrator look, given the scene and the instruction?

Left global view [B,3,144,256] -> EfficientNetV2 -> stride-8 map 18x32 (deeper stride-16
and stride-32 maps are projected and added to it, so each cell sees beyond its own
8x8 pixels) -> one token per cell with a 2-D sine-cosine position -> layers of
self-attention over cells and cross-attention from cells (queries) to language tokens
(keys, values; with `state_input`, one more token from both arms' states) -> one logit
per cell. Training is classification: cross-entropy against
the cell holding the recorded left gaze, with frames where the eye was lost left out.
The paper found this more robust than regressing coordinates with an MDN when several
objects are in view. The right gaze follows from the left by stereo geometry
(`daa.geometry.right_gaze_from_left`), so both eyes always look at the same thing.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from daa.config import GazeConfig
from daa.data.schema import STATE_DIM
from daa.geometry import cell_center, gaze_cell
from daa.models.backbones import backbone_from_config
from daa.models.language import LanguageEmbedding
from daa.models.layers import decoder_layer, sincos_2d


class GazePredictor(nn.Module):
    """Logits over the grid cells of the left global view, conditioned on language."""

    def __init__(self, cfg: GazeConfig, lang_dim: int):
        super().__init__()
        self.cfg = cfg
        s = cfg.stride
        strides = tuple(x for x in (s, 2 * s, 4 * s) if x <= 32)
        self.backbone = backbone_from_config(cfg.backbone, strides=strides)
        self.lateral = nn.ModuleList(nn.Conv2d(c, cfg.width, 1) for c in self.backbone.channels)
        self.lang_proj = nn.Linear(lang_dim, cfg.width)
        self.state_proj = nn.Linear(STATE_DIM, cfg.width) if cfg.state_input else None
        self.layers = nn.ModuleList(
            decoder_layer(cfg.width, cfg.heads, 4 * cfg.width, cfg.dropout) for _ in range(cfg.layers)
        )
        self.norm = nn.LayerNorm(cfg.width)
        self.head = nn.Linear(cfg.width, 1)

    @property
    def cells(self) -> int:
        return self.cfg.grid_rows * self.cfg.grid_cols

    def forward(self, image: torch.Tensor, lang: LanguageEmbedding,
                state: torch.Tensor | None = None) -> torch.Tensor:
        """image [B,3,H,W] float in [0,1] (H, W = cfg.image_height, image_width), state
        [B,20] normalised (needed with `cfg.state_input`, ignored without) -> logits
        [B, rows*cols], row-major."""
        rows, cols = self.cfg.grid_rows, self.cfg.grid_cols
        feats = self.backbone(image)
        x = 0
        for lateral, f in zip(self.lateral, feats, strict=True):
            f = lateral(f)
            if f.shape[-2:] != (rows, cols):
                f = F.interpolate(f, size=(rows, cols), mode="bilinear", align_corners=False)
            x = x + f
        tokens = x.flatten(2).transpose(1, 2)  # [B, rows*cols, width]
        tokens = tokens + sincos_2d(rows, cols, self.cfg.width, tokens.device, tokens.dtype)
        memory = self.lang_proj(lang.tokens.to(tokens.dtype))
        pad = ~lang.mask
        if self.state_proj is not None:
            if state is None:
                raise ValueError("this gaze predictor reads the arm states (gaze.state_input); "
                                 "pass state [B,20]")
            memory = torch.cat([memory, self.state_proj(state.to(tokens.dtype))[:, None]], 1)
            pad = torch.cat([pad, pad.new_zeros(pad.shape[0], 1)], 1)
        for layer in self.layers:
            tokens = layer(tokens, memory, memory_key_padding_mask=pad)
        return self.head(self.norm(tokens)).squeeze(-1)

    def loss(self, logits: torch.Tensor, gaze_xy: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """Cross-entropy against the cell of the recorded left gaze [B,2]; frames with
        `valid` False or a NaN gaze are left out (zero loss, still differentiable, when
        none is left)."""
        target = gaze_cell(gaze_xy, self.cfg.grid_rows, self.cfg.grid_cols)
        keep = valid.bool() & (target >= 0)
        if not keep.any():
            return logits.sum() * 0.0
        return F.cross_entropy(logits[keep], target[keep])

    @torch.no_grad()
    def predict(
        self,
        image: torch.Tensor,
        lang: LanguageEmbedding,
        sample: bool | None = None,
        generator: torch.Generator | None = None,
        state: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(prob [B,rows,cols], gaze_xy [B,2] at the chosen cell's centre).

        `sample` None follows `cfg.sample`; True draws the cell from the distribution,
        False takes the arg-max."""
        if sample is None:
            sample = self.cfg.sample == "sample"
        logits = self(image, lang, state)
        prob = torch.softmax(logits.float(), dim=-1)
        if sample:
            index = torch.multinomial(prob.cpu(), 1, generator=generator).squeeze(-1).to(prob.device)
        else:
            index = prob.argmax(-1)
        grid = prob.view(-1, self.cfg.grid_rows, self.cfg.grid_cols)
        if self.cfg.refine:
            return grid, refine_cell(grid, index)
        return grid, cell_center(index, self.cfg.grid_rows, self.cfg.grid_cols)


def refine_cell(prob: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """[B,2] normalised gaze: the mean of the centres of the 3x3 cells around cell
    `index` [B] of `prob` [B,rows,cols], weighted by their probabilities (sub-cell
    precision from the spread of the distribution; the cell's centre where it has none)."""
    b, rows, cols = prob.shape
    d = torch.arange(-1, 2, device=prob.device)
    r = (index // cols)[:, None] + d  # [B, 3]
    c = (index % cols)[:, None] + d
    inside = ((r >= 0) & (r < rows))[:, :, None] & ((c >= 0) & (c < cols))[:, None, :]
    w = prob[torch.arange(b, device=prob.device)[:, None, None], r.clamp(0, rows - 1)[:, :, None],
             c.clamp(0, cols - 1)[:, None, :]] * inside  # [B, 3, 3]
    w = w / w.sum((1, 2), keepdim=True).clamp_min(1e-12)
    x = ((c.to(w.dtype) + 0.5) / cols * w.sum(1)).sum(-1)
    y = ((r.to(w.dtype) + 0.5) / rows * w.sum(2)).sum(-1)
    return torch.stack([x, y], -1)
