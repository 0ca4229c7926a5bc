"""The learning-rate schedule: linear warm-up, then cosine decay (Loshchilov & Hutter).

The paper: 1e-6 -> 1e-5 over the first 10 of 30 epochs, then cosine decay over the other
20. A pure function of the step, so the schedule's whole state is the step counter.
"""

from __future__ import annotations

import math


def warmup_steps(total_steps: int, warmup_frac: float) -> int:
    """Steps of the linear warm-up: `warmup_frac` of the run, rounded."""
    return int(round(total_steps * warmup_frac))


def lr_at(step: int, total_steps: int, lr: float, lr_min: float, warmup_frac: float) -> float:
    """Learning rate for optimiser step `step` (0-based) of `total_steps`.

    Rises linearly from `lr_min` (step 0) to `lr` (end of the warm-up), then follows a half
    cosine from `lr` down to `lr_min` at the last step.
    """
    w = warmup_steps(total_steps, warmup_frac)
    if step < w:
        return lr_min + (lr - lr_min) * step / w
    rest = max(1, total_steps - w - 1)
    t = min(1.0, (step - w) / rest)
    return lr_min + (lr - lr_min) * 0.5 * (1.0 + math.cos(math.pi * t))
