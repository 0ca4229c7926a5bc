from dataclasses import replace

import pytest
import torch
import torch.nn.functional as F

from daa.models import build_gaze


@pytest.fixture
def gaze(cfg):
    return build_gaze(cfg).eval()


def test_logits_cover_the_grid(gaze, lang):
    logits = gaze(torch.rand(4, 3, 144, 256), lang)
    assert logits.shape == (4, 18 * 32)


def test_loss_leaves_out_frames_without_gaze(gaze):
    logits = torch.randn(3, 576)
    xy = torch.tensor([[0.01, 0.01], [float("nan"), float("nan")], [0.99, 0.99]])
    valid = torch.tensor([True, True, False])
    assert torch.isclose(gaze.loss(logits, xy, valid), F.cross_entropy(logits[:1], torch.tensor([0])))
    none = gaze.loss(logits.requires_grad_(), xy, torch.zeros(3, dtype=torch.bool))
    assert none.item() == 0.0
    none.backward()


def test_argmax_prediction_is_the_centre_of_the_best_cell(gaze, lang, monkeypatch):
    logits = torch.zeros(4, 576)
    logits[:, 2 * 32 + 5] = 10.0  # row 2, col 5
    monkeypatch.setattr(gaze, "forward", lambda image, lang, state=None: logits)
    prob, xy = gaze.predict(torch.rand(4, 3, 144, 256), lang, sample=False)
    assert prob.shape == (4, 18, 32)
    assert torch.allclose(prob.sum((1, 2)), torch.ones(4))
    assert torch.allclose(xy, torch.tensor([5.5 / 32, 2.5 / 18]).expand(4, 2))


def test_sampling_is_reproducible_with_a_generator(gaze, lang):
    image = torch.rand(4, 3, 144, 256)
    _, a = gaze.predict(image, lang, sample=True, generator=torch.Generator().manual_seed(1))
    _, b = gaze.predict(image, lang, sample=True, generator=torch.Generator().manual_seed(1))
    assert torch.equal(a, b)


def test_a_gradient_reaches_every_gaze_parameter(cfg, lang):
    model = build_gaze(cfg).train()
    logits = model(torch.rand(4, 3, 144, 256), lang)
    model.loss(logits, torch.rand(4, 2), torch.ones(4, dtype=torch.bool)).backward()
    dead = [n for n, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert dead == []


def test_language_changes_the_prediction(cfg, lang):
    model = build_gaze(cfg).eval()
    image = torch.rand(1, 3, 144, 256).expand(4, -1, -1, -1)
    logits = model(image, lang)
    assert not torch.allclose(logits[0], logits[1])


def test_a_few_steps_teach_it_where_to_look(cfg, lang):
    model = build_gaze(cfg).train()
    lang = lang.select([0, 1])
    image, xy = torch.rand(2, 3, 144, 256), torch.tensor([[0.3, 0.7]]).expand(2, 2)
    valid = torch.ones(2, dtype=torch.bool)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = model.loss(model(image, lang), xy, valid).item()
    for _ in range(20):
        opt.zero_grad()
        model.loss(model(image, lang), xy, valid).backward()
        opt.step()
    # still in training mode: batch-norm statistics of this batch, not 20-step running ones
    _, pred = model.predict(image, lang, sample=False)
    assert model.loss(model(image, lang), xy, valid).item() < first / 2
    # inside the recorded gaze's cell (refinement moves it within the cell, towards 0.3, 0.7)
    assert torch.all((pred - torch.tensor([[9.5 / 32, 12.5 / 18]])).abs() <= torch.tensor([0.5 / 32, 0.5 / 18]))


def test_refined_gaze_sits_between_cells_that_share_the_probability():
    from daa.models.gaze import refine_cell

    prob = torch.zeros(2, 18, 32)
    prob[0, 4, 10] = prob[0, 4, 11] = 0.5  # two neighbours: the point between them
    prob[1, 0, 0], prob[1, 0, 1], prob[1, 17, 31] = 0.6, 0.2, 0.2  # a corner; a far cell is ignored
    xy = refine_cell(prob, torch.tensor([4 * 32 + 10, 0]))
    assert torch.allclose(xy[0], torch.tensor([11.0 / 32, 4.5 / 18]))
    assert torch.allclose(xy[1], torch.tensor([(0.6 * 0.5 + 0.2 * 1.5) / 0.8 / 32, 0.5 / 18]))


def test_the_state_input_changes_where_it_looks_and_is_required(cfg, lang):
    model = build_gaze(replace(cfg, gaze=replace(cfg.gaze, state_input=True))).eval()
    image = torch.rand(4, 3, 144, 256)
    a, b = model(image, lang, torch.zeros(4, 20)), model(image, lang, torch.ones(4, 20))
    assert not torch.allclose(a, b)
    with pytest.raises(ValueError, match="state_input"):
        model(image, lang)
    logits = model.train()(image, lang, torch.randn(4, 20))
    model.loss(logits, torch.rand(4, 2), torch.ones(4, dtype=torch.bool)).backward()
    assert model.state_proj.weight.grad.abs().sum() > 0
