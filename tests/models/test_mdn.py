import math

import torch

from daa.models.mdn import mdn_log_prob, mdn_mode, mdn_nll, mdn_sample


def _normal_pdf(x, mu, sigma):
    return math.exp(-0.5 * ((x - mu) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))


def test_nll_equals_a_hand_computation():
    # weights 1/4, 3/4; means 0, 2; stds 1, 0.5; target 1 (one dimension)
    logits = torch.tensor([[0.0, math.log(3.0)]])
    mean = torch.tensor([[[0.0], [2.0]]])
    log_std = torch.log(torch.tensor([[[1.0], [0.5]]]))
    target = torch.tensor([[1.0]])
    p = 0.25 * _normal_pdf(1, 0, 1) + 0.75 * _normal_pdf(1, 2, 0.5)
    assert math.isclose(mdn_nll(logits, mean, log_std, target).item(), -math.log(p), rel_tol=1e-6)


def test_dimensions_of_a_component_multiply():
    mean = torch.zeros(1, 1, 2)
    log_std = torch.zeros(1, 1, 2)
    target = torch.tensor([[1.0, -2.0]])
    expected = math.log(_normal_pdf(1, 0, 1) * _normal_pdf(-2, 0, 1))
    assert math.isclose(mdn_log_prob(torch.zeros(1, 1), mean, log_std, target).item(), expected, rel_tol=1e-6)


def test_reduction_none_gives_one_value_per_sample():
    logits, mean, log_std = torch.randn(5, 3), torch.randn(5, 3, 4), torch.randn(5, 3, 4) * 0.1
    target = torch.randn(5, 4)
    per = mdn_nll(logits, mean, log_std, target, reduction="none")
    assert per.shape == (5,)
    assert torch.allclose(per.mean(), mdn_nll(logits, mean, log_std, target))


def test_mode_is_the_mean_of_the_heaviest_component():
    logits = torch.tensor([[0.0, 5.0, 1.0]])
    mean = torch.arange(6.0).view(1, 3, 2)
    assert torch.equal(mdn_mode(logits, mean), torch.tensor([[2.0, 3.0]]))


def test_samples_follow_the_component_weights():
    g = torch.Generator().manual_seed(0)
    n = 4000
    logits = torch.log(torch.tensor([[0.2, 0.8]])).expand(n, 2)
    mean = torch.tensor([[[-10.0], [10.0]]]).expand(n, 2, 1)
    log_std = torch.full((n, 2, 1), -3.0)
    x = mdn_sample(logits, mean, log_std, generator=g)
    frac = (x > 0).float().mean().item()
    assert abs(frac - 0.8) < 0.03
    assert torch.allclose(x.abs(), torch.full_like(x, 10.0), atol=0.3)
