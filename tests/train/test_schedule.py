import math

import pytest

from daa.train.schedule import lr_at, warmup_steps


def test_warmup_rises_linearly_from_lr_min_to_lr_over_the_first_third():
    total = 30
    assert warmup_steps(total, 1 / 3) == 10
    assert lr_at(0, total, 1e-5, 1e-6, 1 / 3) == pytest.approx(1e-6)
    assert lr_at(5, total, 1e-5, 1e-6, 1 / 3) == pytest.approx(5.5e-6)
    assert lr_at(10, total, 1e-5, 1e-6, 1 / 3) == pytest.approx(1e-5)


def test_cosine_decays_to_lr_min_at_the_last_step_and_never_rises():
    total = 30
    lrs = [lr_at(s, total, 1e-5, 1e-6, 1 / 3) for s in range(10, total)]
    assert all(a >= b for a, b in zip(lrs, lrs[1:], strict=False))
    assert lrs[-1] == pytest.approx(1e-6)
    mid = 10 + (total - 10 - 1) / 2
    assert lr_at(int(mid), total, 1e-5, 1e-6, 1 / 3) == pytest.approx(
        1e-6 + 9e-6 * 0.5 * (1 + math.cos(math.pi * int(mid - 10) / 19)))


def test_no_warmup_starts_at_the_peak():
    assert lr_at(0, 10, 1e-3, 0.0, 0.0) == pytest.approx(1e-3)
