"""Mixture density network (Bishop 1994) maths: diagonal Gaussian mixtures.

The policy predicts the episode's goal state as a K-component mixture, so several
plausible goals (two identical nuts, say) stay apart instead of averaging into a goal
between them. Pure functions on tensors: logits [B,K], mean [B,K,D], log_std [B,K,D].
"""

from __future__ import annotations

import math

import torch

LOG_STD_MIN = -7.0
LOG_STD_MAX = 5.0


def mdn_log_prob(
    logits: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor, target: torch.Tensor
) -> torch.Tensor:
    """log p(target) [B] under the mixture; target [B, D].

    log p = logsumexp_k [ log softmax(logits)_k + sum_d log N(t_d; mu_kd, sigma_kd) ].
    """
    z = (target.unsqueeze(1) - mean) * torch.exp(-log_std)  # [B, K, D]
    comp = -0.5 * z.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
    return torch.logsumexp(torch.log_softmax(logits, dim=-1) + comp.sum(-1), dim=-1)


def mdn_nll(
    logits: torch.Tensor,
    mean: torch.Tensor,
    log_std: torch.Tensor,
    target: torch.Tensor,
    reduction: str = "mean",
) -> torch.Tensor:
    """Negative log-likelihood of `target` [B, D]; mean over the batch, or [B] with
    reduction="none"."""
    nll = -mdn_log_prob(logits, mean, log_std, target)
    if reduction == "none":
        return nll
    if reduction == "mean":
        return nll.mean()
    raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")


def mdn_mode(logits: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
    """The mean of the most probable component, [B, D] (a cheap, deterministic estimate)."""
    k = logits.argmax(-1)
    return mean[torch.arange(mean.shape[0], device=mean.device), k]


def mdn_sample(
    logits: torch.Tensor,
    mean: torch.Tensor,
    log_std: torch.Tensor,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """One sample [B, D]: draw a component by its weight, then from its Gaussian."""
    probs = torch.softmax(logits, dim=-1)
    k = torch.multinomial(probs, 1, generator=generator).squeeze(-1)
    rows = torch.arange(mean.shape[0], device=mean.device)
    noise = torch.randn(mean[rows, k].shape, generator=generator, device=mean.device)
    return mean[rows, k] + torch.exp(log_std[rows, k]) * noise
