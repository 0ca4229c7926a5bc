"""One optimiser step, the same for every trainer (the policy's and the annotator's).

A step is: set the scheduled learning rate, run the trainer's own forward and backward
passes (its micro-batches, its losses), refuse a non-finite loss before it touches the
weights, then unscale (mixed precision), clip each network's gradient norm, step and
clear the gradients. The trainer keeps what is its own (data, losses, logging,
checkpoints); `Optimization` holds what a step needs between steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import nn

from daa.config import ScheduleConfig
from daa.errors import TrainingError
from daa.train.schedule import lr_at


class NonFiniteLoss(TrainingError):
    """A step's loss was NaN or infinite; the weights were left as they were."""

    def __init__(self, step: int, losses: dict[str, float]):
        self.step, self.losses = step, losses
        bad = ", ".join(f"{k}={v}" for k, v in losses.items() if not math.isfinite(v))
        super().__init__(f"non-finite loss at step {step}: {bad}")


@dataclass
class Optimization:
    """The optimiser side of a run: AdamW, its schedule and its gradient clipping."""

    optimizer: torch.optim.Optimizer
    """The optimiser over every trained parameter."""
    clip: Sequence[nn.Module]
    """Networks whose gradient norms are clipped each on its own (`schedule.grad_clip`)."""
    schedule: ScheduleConfig
    """Learning rates and clip (`TrainConfig` or `AnnotatorTrainConfig`)."""
    total_steps: int
    """Steps of the whole run, the length of the schedule."""
    scaler: torch.amp.GradScaler | None = None
    """The float16 loss scaler, or None (float32, bfloat16)."""

    def lr(self, step: int) -> float:
        """The learning rate of 0-based step `step`: warm-up, then cosine decay."""
        s = self.schedule
        return lr_at(step, self.total_steps, s.lr, s.lr_min, s.warmup_frac)

    def backward(self, loss: torch.Tensor) -> None:
        """Backpropagate one (micro-batch) loss, scaled when a scaler is in use."""
        (self.scaler.scale(loss) if self.scaler else loss).backward()

    def step(self, step: int, backward: Callable[[], dict[str, float]]) -> tuple[dict[str, float], float]:
        """Run optimiser step `step`: `backward()` does the forward and backward passes and
        returns the step's losses ("total" among them). Returns (losses, learning rate);
        raises NonFiniteLoss, weights untouched, when the total is not finite."""
        lr = self.lr(step)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        losses = backward()
        if not math.isfinite(losses["total"]):
            raise NonFiniteLoss(step, losses)
        if self.scaler:
            self.scaler.unscale_(self.optimizer)
        if self.schedule.grad_clip > 0:
            for net in self.clip:
                torch.nn.utils.clip_grad_norm_(net.parameters(), self.schedule.grad_clip)
        if self.scaler:
            self.scaler.step(self.optimizer)
            self.scaler.update()
        else:
            self.optimizer.step()
        self.optimizer.zero_grad(set_to_none=True)
        return losses, lr
