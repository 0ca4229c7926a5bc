"""The annotator network: shapes, causal and streaming modes, padding, gradients, config."""

from __future__ import annotations

import pytest
import torch

from daa.config import AnnotatorConfig, annotator_preset
from daa.errors import ConfigError, UnknownNameError
from daa.models.annotator import Annotator, AnnotatorStream, attention_mask


def tiny(**kw) -> AnnotatorConfig:
    cfg = annotator_preset("tiny")
    for k, v in kw.items():
        setattr(cfg, k, v)
    return AnnotatorConfig(**vars(cfg))


def inputs(b: int, t: int, cfg: AnnotatorConfig, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "fovea": torch.randint(0, 256, (b, t, 3, cfg.fovea.size, cfg.fovea.size), generator=g,
                               dtype=torch.uint8),
        "global_view": torch.randint(0, 256, (b, t, 3, cfg.global_height, cfg.global_width),
                                     generator=g, dtype=torch.uint8),
        "gaze": torch.rand(b, t, 2, generator=g),
    }


@pytest.mark.parametrize("which", ["fovea", "global", "both"])
def test_forward_gives_one_logit_per_frame_for_every_input_choice(which):
    torch.manual_seed(0)
    cfg = tiny(inputs=which)
    model = Annotator(cfg).eval()
    with torch.no_grad():
        out = model(**inputs(2, 7, cfg))
    assert out.shape == (2, 7)
    assert torch.isfinite(out).all()


def test_images_at_another_size_are_resized_to_the_configured_one():
    torch.manual_seed(0)
    cfg = tiny()
    model = Annotator(cfg).eval()
    x = inputs(1, 4, cfg)
    big = torch.nn.functional.interpolate(x["fovea"][0].float(), scale_factor=2).round().to(torch.uint8)
    with torch.no_grad():
        out = model(fovea=big[None], gaze=x["gaze"])
    assert out.shape == (1, 4)


def test_causal_outputs_ignore_future_frames_and_offline_outputs_do_not():
    torch.manual_seed(0)
    cfg = tiny()
    model = Annotator(cfg).eval()
    x = inputs(1, 12, cfg)
    y = {k: v.clone() for k, v in x.items()}
    y["fovea"][:, 8:] = 255 - y["fovea"][:, 8:]
    y["gaze"][:, 8:] = 1 - y["gaze"][:, 8:]
    with torch.no_grad():
        c1, c2 = model(**x, mode="causal"), model(**y, mode="causal")
        o1, o2 = model(**x, mode="offline"), model(**y, mode="offline")
    torch.testing.assert_close(c1[:, :8], c2[:, :8])
    assert not torch.allclose(c1[:, 8:], c2[:, 8:])
    assert not torch.allclose(o1[:, :8], o2[:, :8], atol=1e-5)


def test_streaming_step_reproduces_causal_mode_beyond_the_window():
    torch.manual_seed(0)
    cfg = tiny(window=5, use_gaze=True)
    model = Annotator(cfg).eval()
    x = inputs(2, 17, cfg)
    with torch.no_grad():
        batch = model(**x, mode="causal")
    stream = AnnotatorStream(model)
    steps = torch.stack([stream.step_logit(x["fovea"][:, t], None, x["gaze"][:, t])
                         for t in range(17)], dim=1)
    torch.testing.assert_close(steps, batch, atol=1e-5, rtol=1e-4)
    stream.reset()
    first = stream.step_logit(x["fovea"][:, 0], None, x["gaze"][:, 0])
    torch.testing.assert_close(first, batch[:, 0], atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("mode", ["offline", "causal"])
def test_padding_does_not_change_the_outputs_of_real_frames(mode):
    torch.manual_seed(0)
    cfg = tiny()
    model = Annotator(cfg).eval()
    x = inputs(1, 9, cfg)
    padded = {k: torch.cat([v, torch.zeros_like(v[:, :4])], dim=1) for k, v in x.items()}
    valid = torch.tensor([[True] * 9 + [False] * 4])
    frames = torch.arange(13)[None]
    with torch.no_grad():
        alone = model(**x, mode=mode)
        both = model(**padded, frames=frames, valid=valid, mode=mode)
    torch.testing.assert_close(both[:, :9], alone, atol=1e-5, rtol=1e-4)


def test_causal_mask_limits_each_frame_to_its_window():
    frames = torch.arange(6)[None]
    valid = torch.ones(1, 6, dtype=torch.bool)
    m = attention_mask(frames, valid, "causal", window=3)[0, 0]
    assert m[5].tolist() == [False, False, False, True, True, True]
    assert m[0].tolist() == [True, False, False, False, False, False]
    assert attention_mask(frames, valid, "offline", 3).all()


def test_gradients_reach_backbone_time_layers_and_head():
    torch.manual_seed(0)
    cfg = tiny(inputs="both", use_gaze=True)
    model = Annotator(cfg).train()
    x = inputs(2, 6, cfg)
    labels = torch.randint(0, 2, (2, 6)).float()
    for mode in ("offline", "causal"):
        model.zero_grad()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(model(**x, mode=mode), labels)
        loss.backward()
        for name in ("fovea_net.conv_stem.weight", "global_net.conv_stem.weight",
                     "blocks.0.qkv.weight", "blocks.2.mlp.0.weight", "head.weight", "gaze_proj.weight"):
            grad = dict(model.named_parameters())[name].grad
            assert grad is not None and grad.abs().sum() > 0, (mode, name)


def test_config_rejects_unknown_inputs_and_bad_widths():
    with pytest.raises(UnknownNameError, match="annotator inputs"):
        AnnotatorConfig(inputs="depth")
    with pytest.raises(ConfigError, match="divisible"):
        AnnotatorConfig(width=30, heads=4)
    with pytest.raises(ConfigError, match="window"):
        AnnotatorConfig(window=0)
    with pytest.raises(UnknownNameError):
        annotator_preset("huge")


def test_missing_images_for_the_configured_inputs_is_a_config_error():
    cfg = tiny(inputs="global")
    model = Annotator(cfg).eval()
    x = inputs(1, 3, cfg)
    with pytest.raises(ConfigError, match="global_view"):
        model(fovea=x["fovea"], gaze=x["gaze"])


def test_padding_frames_do_not_enter_batch_norm_statistics_in_training():
    torch.manual_seed(0)
    cfg = tiny()
    x = inputs(1, 5, cfg)
    padded = {k: torch.cat([v, torch.full_like(v[:, :3], 200)], dim=1) for k, v in x.items()}
    valid = torch.tensor([[True] * 5 + [False] * 3])
    a, b = Annotator(cfg).train(), Annotator(cfg).train()
    b.load_state_dict(a.state_dict())
    a(**x)
    b(**padded, frames=torch.arange(8)[None], valid=valid)
    torch.testing.assert_close(a.fovea_net.bn1.running_mean, b.fovea_net.bn1.running_mean)
