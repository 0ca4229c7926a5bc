import shutil

import pytest
import torch
from safetensors.torch import load_file
from torch import nn

from daa.data.normalize import Normalizer
from daa.errors import CheckpointError
from daa.train import train
from daa.train.checkpoint import (
    _flatten_optimizer,
    _unflatten_optimizer,
    checkpoint_dir,
    load_checkpoint,
    load_models,
    save_checkpoint,
)


@pytest.fixture(scope="module")
def run(tmp_path_factory, dataset):
    from daa.config import preset

    cfg = preset("tiny").override([
        "language.encoder=hash", "language.dim=32", "gaze.image_height=48", "gaze.image_width=64",
        "gaze.grid_rows=6", "gaze.grid_cols=8", "fovea.size=32", "train.batch_size=4",
    ])
    out = tmp_path_factory.mktemp("ckpt") / "run"
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        train(cfg, dataset, out, "all", max_steps=1, progress=False, tensorboard=False)
    finally:
        torch.set_num_threads(threads)
    return out


class Two(nn.Module):
    def __init__(self):
        super().__init__()
        self.policy = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4))
        self.gaze = None


def stepped():
    torch.manual_seed(0)
    m = Two()
    opt = torch.optim.AdamW(m.parameters(), lr=1e-2)
    for _ in range(2):
        m.policy(torch.randn(5, 3)).pow(2).sum().backward()
        opt.step()
        opt.zero_grad()
    return m, opt


def test_optimizer_state_survives_the_safetensors_json_round_trip():
    m, opt = stepped()
    tensors, meta = _flatten_optimizer({"state": {"w": {"step": torch.tensor(2.0), "exp_avg": torch.ones(2)}},
                                        "param_groups": [{"lr": 0.1, "betas": (0.9, 0.99), "params": ["w"]}]})
    back = _unflatten_optimizer(tensors, meta)
    assert back["param_groups"][0]["betas"] == (0.9, 0.99)
    assert torch.equal(back["state"]["w"]["exp_avg"], torch.ones(2))


def test_save_then_load_restores_weights_and_optimizer_exactly(tmp_path):
    m, opt = stepped()
    save_checkpoint(tmp_path, m, opt, {"step": 2})
    m2 = Two()
    opt2 = torch.optim.AdamW(m2.parameters(), lr=1e-2)
    assert load_checkpoint(tmp_path / "checkpoint", m2, opt2)["step"] == 2
    for (k, a), b in zip(m.state_dict().items(), m2.state_dict().values(), strict=True):
        assert torch.equal(a, b), k
    x = torch.randn(5, 3)
    for model, o in ((m, opt), (m2, opt2)):
        model.policy(x).sum().backward()
        o.step()
    assert all(torch.equal(a, b) for a, b in zip(m.parameters(), m2.parameters(), strict=True))


def test_a_crash_during_the_swap_leaves_the_previous_checkpoint_usable(tmp_path):
    m, opt = stepped()
    save_checkpoint(tmp_path, m, opt, {"step": 1})
    (tmp_path / "checkpoint").rename(tmp_path / "checkpoint.old")
    assert checkpoint_dir(tmp_path) == tmp_path / "checkpoint.old"
    assert checkpoint_dir(tmp_path / "nothing") is None


def test_load_models_gives_the_trained_networks_in_eval_mode(run):
    cfg, gaze, policy, normalizer, language = load_models(run)
    assert cfg.fovea.size == 32 and not gaze.training and not policy.training
    saved = load_file(str(run / "checkpoint" / "policy.safetensors"))
    for k, v in policy.state_dict().items():
        assert torch.equal(v, saved[k]), k
    assert isinstance(normalizer, Normalizer)
    assert torch.allclose(policy.state_std, torch.from_numpy(normalizer.state_std))
    assert language.encode(["grasp the red nut"]).pooled.shape == (1, 32)


def test_a_corrupt_or_missing_checkpoint_is_a_checkpoint_error(run, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(run, broken)
    (broken / "checkpoint" / "gaze.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="gaze.safetensors"):
        load_models(broken)
    (broken / "config.json").unlink()
    with pytest.raises(CheckpointError, match="config.json"):
        load_models(broken)


def test_a_frozen_pretrained_backbone_stays_as_loaded_and_its_run_loads_without_the_file(
        tmp_path, dataset, make_config):
    from daa.models.weights import lite0_timm_weights

    lite0 = lite0_timm_weights(tmp_path / "lite0.safetensors")
    cfg = make_config("policy.backbone.name=efficientnet_lite0", "policy.backbone.channels=1.0",
                      "policy.backbone.depth=1.0", f"policy.backbone.pretrained_path={lite0}",
                      "policy.backbone.frozen=true", "policy.vision_stride=16")
    train(cfg, dataset, tmp_path / "run", "policy", max_steps=2, progress=False, tensorboard=False)
    pretrained = load_file(str(lite0))
    lite0.unlink()  # where the run is used, the file it was trained from may not be
    _cfg, _gaze, policy, _nrm, _lang = load_models(tmp_path / "run", parts=("policy",))
    kept = policy.backbone.timm_state_dict()
    assert all(torch.equal(v, pretrained[k]) for k, v in kept.items())
