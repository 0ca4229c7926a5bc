"""Parameter counts per part, built on the meta device so even the paper model costs no memory."""

from __future__ import annotations

import torch
from torch import nn

from daa.config import DaaConfig
from daa.models import build_policy
from daa.models.gaze import GazePredictor
from daa.models.language import language_parameter_count
from daa.models.policy import PolicyPredictor


def _count(*modules: nn.Module | nn.Parameter | None) -> int:
    total = 0
    for m in modules:
        if m is None:
            continue
        if isinstance(m, nn.Parameter):
            total += m.numel()
        else:
            total += sum(p.numel() for p in m.parameters())
    return total


def parameter_counts(cfg: DaaConfig) -> dict[str, int]:
    """{"part": parameters} for the language encoder, the gaze predictor and the policy's
    parts, plus "total". Nothing is allocated (meta device)."""
    from daa.config import bare_backbones  # counting reads no weights file

    cfg = bare_backbones(cfg)
    with torch.device("meta"):
        gaze = GazePredictor(cfg.gaze, cfg.language.dim)
        policy = build_policy(cfg)
    counts = {
        "language encoder (frozen)": language_parameter_count(cfg.language),
        "gaze.backbone": _count(gaze.backbone),
        "gaze.attention": _count(gaze) - _count(gaze.backbone),
    }
    counts |= _rt1_parts(policy) if cfg.policy.arch == "rt1" else _daa_parts(policy)
    assert sum(v for k, v in counts.items() if k.startswith("policy.")) == _count(policy)
    counts["total"] = sum(counts.values())
    return counts


def _rt1_parts(policy) -> dict[str, int]:
    net = policy.net
    film = _count(net.conditioner)
    return {
        "policy.backbone": _count(net.vit),
        "policy.film": film,
        "policy.tokens": _count(net.token_learner),
        "policy.encoder": _count(net.transformer),
        "policy.heads": _count(net.to_logits),
    }


def _daa_parts(policy: PolicyPredictor) -> dict[str, int]:
    film = _count(policy.backbone.films)
    return {
        "policy.backbone": _count(policy.backbone) - film,
        "policy.film": film,
        "policy.tokens": _count(
            policy.vision_proj, policy.state_proj, getattr(policy, "gaze_proj", None),
            getattr(policy, "gaze_lost", None),
            policy.lang_proj, policy.goal_token, policy.type_embed,
        ),
        "policy.encoder": _count(policy.encoder, policy.encoder_norm),
        "policy.decoder": _count(policy.decoder, policy.decoder_norm, policy.queries),
        "policy.heads": _count(
            policy.goal_head, policy.local_head, getattr(policy, "global_head", None),
            getattr(policy, "valid_head", None), getattr(policy, "vision_goal_head", None),
        ),
    }


def paper_comparable(counts: dict[str, int]) -> int:
    """Policy predictor + language encoder: what the paper's "350M parameters" counts
    (12+12 layers at width 768, EfficientNetV2-S, DeCLUTR-base); the gaze predictor is a
    separate network."""
    return counts["language encoder (frozen)"] + sum(
        v for k, v in counts.items() if k.startswith("policy.")
    )
