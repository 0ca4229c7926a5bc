"""The shared optimiser step: schedule, per-network clipping, non-finite refusal."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from daa.config import ScheduleConfig
from daa.train.schedule import lr_at
from daa.train.steps import NonFiniteLoss, Optimization


def _setup(grad_clip: float = 1.0):
    torch.manual_seed(0)
    a, b = nn.Linear(3, 1, bias=False), nn.Linear(3, 1, bias=False)
    sched = ScheduleConfig(lr=0.1, lr_min=0.01, warmup_frac=0.5, weight_decay=0.0, grad_clip=grad_clip)
    opt = torch.optim.SGD([*a.parameters(), *b.parameters()], lr=0.0)
    return a, b, Optimization(opt, [a, b], sched, total_steps=10)


def test_a_step_uses_the_scheduled_lr_and_clips_each_network_on_its_own():
    a, b, optim = _setup(grad_clip=1.0)
    wa, wb = a.weight.detach().clone(), b.weight.detach().clone()

    def backward():
        # a's gradient has norm 300 (clipped to 1), b's norm 0.03 (left alone)
        loss = (a.weight * torch.tensor([[100.0, 200.0, 200.0]])).sum() + (b.weight * 0.01).sum() * 1.7320508
        loss.backward()
        return {"total": float(loss.detach())}

    _, lr = optim.step(3, backward)
    assert lr == lr_at(3, 10, 0.1, 0.01, 0.5)
    step_a, step_b = wa - a.weight.detach(), wb - b.weight.detach()
    assert torch.linalg.norm(step_a) == pytest.approx(lr * 1.0, rel=1e-5)
    assert torch.linalg.norm(step_b) == pytest.approx(lr * 0.03, rel=1e-4)
    assert a.weight.grad is None and b.weight.grad is None  # cleared for the next step


def test_a_non_finite_total_is_refused_before_the_weights_move():
    a, b, optim = _setup()
    wa = a.weight.detach().clone()

    def backward():
        loss = a.weight.sum() * float("nan")
        loss.backward()
        return {"total": float(loss.detach()), "part": 1.0}

    with pytest.raises(NonFiniteLoss, match="non-finite loss at step 4: total=nan"):
        optim.step(4, backward)
    assert torch.equal(a.weight.detach(), wa)
