import pytest
import torch

from daa.config import ABLATIONS, Rt1Config
from daa.errors import ConfigError
from daa.models import build_policy
from daa.models.rt1 import OfflineText, Rt1Policy, from_bins, to_bins
from daa.models.summary import parameter_counts

SMALL = ["policy.rt1.dim=8", "policy.rt1.dim_head=8", "policy.rt1.depth=[1]", "policy.rt1.window=4",
         "policy.rt1.layers=1", "policy.rt1.heads=2", "policy.rt1.head_dim=8", "policy.rt1.dropout=0"]
"""A CPU-instant RT-1: one MaxViT stage, 16-px images."""


def _rt1(cfg, name="rt1"):
    return cfg.override([*ABLATIONS[name], *SMALL, "fovea.size=16"])


def _inputs(cfg, lang, b=4):
    s = cfg.fovea.size
    gaze = torch.rand(b, 4)
    gaze[0] = float("nan")  # a lost eye
    return torch.rand(b, 3, s, s), torch.rand(b, 3, s, s), torch.randn(b, 20), gaze, lang


def test_bins_cover_the_range_and_round_trip_within_half_a_bin():
    cfg = Rt1Config()
    x = torch.linspace(-cfg.action_range, cfg.action_range, 1001)
    back = from_bins(to_bins(x, cfg), cfg)
    half_bin = cfg.action_range / (cfg.action_bins - 1)
    assert (back - x).abs().max() <= half_bin + 1e-6
    far = torch.tensor([-100.0, 100.0])
    assert to_bins(far, cfg).tolist() == [0, cfg.action_bins - 1]  # clipped to the edge bins


def test_rt1_is_conditioned_on_daas_own_language_embeddings_and_never_on_raw_text(cfg, lang):
    policy = build_policy(_rt1(cfg))
    assert isinstance(policy, Rt1Policy)
    models = policy.net.conditioner.text_models
    assert len(models) == 1 and isinstance(models[0], OfflineText)  # no T5, no download
    assert models[0].dim_latent == cfg.language.dim
    out = policy(*_inputs(cfg, lang))
    assert out.logits.shape == (4, 20, 256) and out.local.shape == (4, 20)
    assert out.global_traj is None and out.local_chunk is None  # runs as No-dual does
    other = policy(*_inputs(cfg, lang)[:4], lang.__class__(lang.tokens, lang.mask, -lang.pooled))
    assert not torch.equal(out.logits, other.logits)  # the instruction reaches the network


def test_plain_rt1_ignores_state_and_gaze_and_rt1_with_gaze_sees_both(cfg, lang):
    for name, sees in (("rt1", False), ("rt1-gaze", True)):
        policy = build_policy(_rt1(cfg, name)).eval()
        left, right, state, gaze, _ = _inputs(cfg, lang)
        base = policy(left, right, state, gaze, lang).logits
        moved_state = policy(left, right, state + 1.0, gaze, lang).logits
        moved_gaze = policy(left, right, state, gaze.flip(0), lang).logits
        assert torch.equal(base, policy(left, right + 1, state, gaze, lang).logits)  # one camera
        assert (not torch.allclose(base, moved_state)) == sees, name
        assert (not torch.allclose(base, moved_gaze)) == sees, name


def test_rt1_learns_the_binned_deltas_of_a_batch(cfg, lang):
    policy = build_policy(_rt1(cfg, "rt1-gaze")).train()
    left, right, state, gaze, _ = _inputs(cfg, lang)
    target = torch.randn(4, 20).clamp(-3, 3)
    opt = torch.optim.Adam(policy.parameters(), lr=3e-3)
    for _ in range(150):
        loss = policy.loss(policy(left, right, state, gaze, lang), {"local": target})
        opt.zero_grad()
        loss["total"].backward()
        opt.step()
    out = policy.eval()(left, right, state, gaze, lang)
    bin_width = 2 * 4.0 / 255
    assert (out.local - target).abs().median() <= 2 * bin_width
    assert policy.loss(out, {"local": target})["local_l1"] < 0.1


def test_rt1_config_refuses_what_it_cannot_do(cfg):
    with pytest.raises(ConfigError, match="policy.dual_action=false"):
        cfg.override(["policy.arch=rt1"])
    with pytest.raises(ConfigError, match=r"fovea.size = 20.*multiple of 8"):
        build_policy(_rt1(cfg).override(["fovea.size=20"]))
    with pytest.raises(ConfigError, match="policy arch"):
        cfg.override(["policy.arch=rt2"])


def test_rt1_parameter_counts_add_up(cfg):
    counts = parameter_counts(_rt1(cfg))
    assert counts["policy.film"] > 0 and counts["policy.heads"] > 0
    policy = build_policy(_rt1(cfg))
    assert sum(v for k, v in counts.items() if k.startswith("policy.")) == sum(
        p.numel() for p in policy.parameters())


def test_sampled_decoding_draws_bins_when_acting_and_argmax_when_training(cfg, lang):
    sampled = build_policy(_rt1(cfg).override(["policy.rt1.decode=sample"]))
    inputs = _inputs(cfg, lang)
    sampled.train()
    first = sampled(*inputs)
    assert torch.equal(first.local, from_bins(first.logits.argmax(-1), sampled.cfg.rt1))
    sampled.eval()
    draws = [sampled(*inputs).local for _ in range(3)]
    assert not torch.equal(draws[0], draws[1]) or not torch.equal(draws[1], draws[2])
    with pytest.raises(ConfigError, match="decode"):
        cfg.override(["policy.rt1.decode=beam"])
