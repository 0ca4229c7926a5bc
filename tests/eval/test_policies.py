"""A policy trained alone looks with another run's gaze predictor (`daa eval --agent NAME=RUN@GAZE_RUN`);
several runs' policies act as one ensemble."""

import numpy as np
import pytest
import torch

from daa.config import ABLATIONS, preset
from daa.data.schema import IMAGE_LEFT, IMAGE_RIGHT, STATE, Schema
from daa.data.synthetic import write_sample_dataset
from daa.errors import CheckpointError
from daa.eval.agents import AgentSpec, DaaAgent, ExpertGazeAgent
from daa.eval.controller import Plan
from daa.eval.policies import DaaPolicy, EnsemblePolicy, average_plans
from daa.train import train
from daa.train.checkpoint import load_models

SMALL = ["language.encoder=hash", "language.dim=32", "gaze.image_height=48", "gaze.image_width=64",
         "gaze.grid_rows=6", "gaze.grid_cols=8", "fovea.size=32", "train.batch_size=4"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A gaze-only run, two policy-only runs (seeds 0 and 1), a gaze-only run with another
    language encoder and a No-gaze policy."""
    root = tmp_path_factory.mktemp("split")
    data = write_sample_dataset(root / "ds", episodes=4, length=12,
                                schema=Schema(image_height=64, image_width=96))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    out = {}
    try:
        for name, part, extra in (("gaze", "gaze", []), ("policy", "policy", []),
                                  ("policy-s1", "policy", ["train.seed=1"]),
                                  ("other", "gaze", ["language.dim=16"]),
                                  ("no-gaze", "policy", list(ABLATIONS["no-gaze"]))):
            cfg = preset("tiny").override(SMALL + extra)
            out[name] = root / name
            train(cfg, data, out[name], part, max_steps=1, progress=False, tensorboard=False)
    finally:
        torch.set_num_threads(threads)
    return out


def _obs(rng):
    return {IMAGE_LEFT: rng.integers(0, 255, (64, 96, 3), dtype=np.uint8),
            IMAGE_RIGHT: rng.integers(0, 255, (64, 96, 3), dtype=np.uint8),
            STATE: np.r_[0.4, 0.2, 0.3, 1, 0, 0, 0, 1, 0, 1.0, 0.4, -0.2, 0.3, 1, 0, 0, 0, 1, 0, 1.0]}


def test_a_policy_trained_alone_looks_with_the_gaze_run_and_acts(runs):
    alone = DaaPolicy.from_run(runs["policy"])
    assert alone.gaze_model is None
    with pytest.raises(CheckpointError, match="@GAZE_RUN"):
        DaaAgent(AgentSpec("daa", "daa", str(runs["policy"])), "cpu")

    p = DaaAgent(AgentSpec("daa", "daa", str(runs["policy"]), gaze_run=str(runs["gaze"])), "cpu").policy
    _cfg, gaze_model, _policy, _nrm, _lang = load_models(runs["gaze"])
    for k, v in gaze_model.state_dict().items():
        assert torch.equal(v, p.gaze_model.state_dict()[k]), k
    for k, v in alone.policy_model.state_dict().items():
        assert torch.equal(v, p.policy_model.state_dict()[k]), k
    obs, lang = _obs(np.random.default_rng(0)), p.encode("grasp the red nut")
    left = p.gaze(obs, lang)  # the controller makes the stereo gaze from the left one
    plan = p.plan(obs, np.r_[left, left[0] - 0.05, left[1]], lang)
    assert left.shape == (2,) and np.isfinite(left).all()
    assert plan.local_delta.shape == (20,) and np.isfinite(plan.local_delta).all()


def test_a_gaze_run_with_another_language_encoder_is_refused(runs):
    with pytest.raises(CheckpointError, match="language encoder differs"):
        DaaPolicy.from_run(runs["policy"], gaze_run=runs["other"])


def test_a_no_gaze_policy_trains_on_whole_frames_and_acts_the_same_wherever_the_gaze_is(runs):
    p = DaaAgent(AgentSpec("ng", "daa", str(runs["no-gaze"]), gaze_run=str(runs["gaze"])), "cpu").policy
    assert p.cfg.policy.vision == "global" and not p.sees_fovea  # its videos draw no inset
    obs, lang = _obs(np.random.default_rng(1)), p.encode("grasp the red nut")
    here = p.plan(obs, np.array([0.2, 0.3, 0.15, 0.3]), lang)
    there = p.plan(obs, np.array([0.8, 0.7, 0.75, 0.7]), lang)
    assert np.array_equal(here.local_delta, there.local_delta)
    assert np.array_equal(here.trajectory, there.trajectory)
    obs[IMAGE_LEFT] = 255 - obs[IMAGE_LEFT]  # but it does see the image
    assert not np.array_equal(p.plan(obs, np.array([0.2, 0.3, 0.15, 0.3]), lang).local_delta,
                              here.local_delta)


def test_plain_rt1_runs_no_gaze_predictor_and_needs_none():
    """RT-1's network never sees the gaze and acts every step: looking would cost a gaze
    forward pass per step for nothing (and a run without a gaze model would be refused)."""
    def policy(name):  # the policy network is not needed to look (or not)
        return DaaPolicy(preset("tiny").override(list(ABLATIONS[name])), None, torch.nn.Identity(), None, None)

    rt1 = policy("rt1")
    assert not rt1.looks
    rt1.require_gaze()  # no gaze model, and none needed
    assert np.isnan(rt1.gaze(_obs(np.random.default_rng(0)), None)).all()  # the controller's lost gaze
    for name in ("rt1-gaze", "no-gaze", "no-dual"):  # each of these still needs one
        other = policy(name)
        assert other.looks
        with pytest.raises(CheckpointError, match="no trained gaze model"):
            other.require_gaze()


def test_an_ensemble_acts_on_the_mean_of_its_members_plans_and_looks_with_the_first(runs):
    gaze = str(runs["gaze"])
    one, two = (DaaAgent(AgentSpec("m", "daa", str(runs[r]), gaze_run=gaze), "cpu").policy
                for r in ("policy", "policy-s1"))
    ens = DaaAgent(AgentSpec("e", "daa", str(runs["policy"]), gaze_run=gaze,
                             ensemble=(str(runs["policy-s1"]),)), "cpu").policy
    assert isinstance(ens, EnsemblePolicy) and len(ens.members) == 2
    assert ens.members[1].language is ens.members[0].language  # one encoder, not one per member
    spec = AgentSpec("e-expert-gaze", "expert-gaze", str(runs["policy"]), ensemble=(str(runs["policy-s1"]),))
    assert isinstance(ExpertGazeAgent(spec, "cpu").learned, EnsemblePolicy)  # --expert-gaze keeps it
    assert ens.fovea == one.fovea and ens.looks
    obs = _obs(np.random.default_rng(2))
    lang = ens.encode("grasp the red nut")
    assert np.array_equal(ens.gaze(obs, lang), one.gaze(obs, one.encode("grasp the red nut")))
    g = np.array([0.4, 0.5, 0.35, 0.5])
    a, b = (p.plan(obs, g, p.encode("grasp the red nut")) for p in (one, two))
    assert not np.allclose(a.local_delta, b.local_delta)  # two draws, two policies
    mean = ens.plan(obs, g, lang)
    np.testing.assert_allclose(mean.local_delta, (a.local_delta + b.local_delta) / 2, atol=1e-6)
    np.testing.assert_allclose(mean.trajectory, (a.trajectory + b.trajectory) / 2, atol=1e-6)


def test_average_plans_rounds_the_global_length_and_keeps_missing_heads_missing():
    z = np.zeros(20)
    plans = [Plan(z + 1, np.ones((4, 20)), 2), Plan(z + 3, 3 * np.ones((4, 20)), 3)]
    mean = average_plans(plans)
    assert np.array_equal(mean.local_delta, z + 2) and np.array_equal(mean.trajectory, 2 * np.ones((4, 20)))
    assert mean.length == 2 and mean.local_chunk is None  # round(2.5) = 2 (to even)
    local_only = average_plans([Plan(z + 1), Plan(z + 2)])
    assert local_only.trajectory is None and local_only.length == 0


def test_ensemble_members_trained_on_another_fovea_are_refused(runs):
    one = DaaPolicy.from_run(runs["policy"], gaze_run=runs["gaze"])
    other = DaaPolicy.from_run(runs["no-gaze"], gaze_run=runs["gaze"])
    with pytest.raises(CheckpointError, match="must share"):
        EnsemblePolicy([one, other])


def test_members_with_one_frozen_backbone_run_it_once_a_step_and_plan_as_apart(runs):
    """The shipped reference's members share the frozen ImageNet backbone bit for bit: the
    ensemble runs it once per step, and every plan is exactly what the members give apart."""
    from daa.eval.policies import SharedBackbone

    gaze = str(runs["gaze"])
    one, two = (DaaPolicy.from_run(runs[r], gaze_run=gaze) for r in ("policy", "policy-s1"))
    assert EnsemblePolicy([one, two]).shared_backbones == 1  # trained backbones differ: not shared
    one, two = (DaaPolicy.from_run(runs[r], gaze_run=gaze) for r in ("policy", "policy-s1"))
    two.policy_model.backbone.load_state_dict(one.policy_model.backbone.state_dict())
    obs, g = _obs(np.random.default_rng(3)), np.array([0.4, 0.5, 0.35, 0.5])
    apart = average_plans([p.plan(obs, g, p.encode("grasp the red nut")) for p in (one, two)])
    ens = EnsemblePolicy([one, two])
    assert ens.shared_backbones == 2
    assert isinstance(one.policy_model.backbone.forward, SharedBackbone)
    assert two.policy_model.backbone is one.policy_model.backbone
    assert list(two.policy_model.state_dict()) == list(one.policy_model.state_dict())  # names kept
    calls = []
    one.policy_model.backbone.conv_stem.register_forward_hook(lambda *_: calls.append(1))
    together = ens.plan(obs, g, ens.encode("grasp the red nut"))
    assert len(calls) == 1
    assert np.array_equal(together.local_delta, apart.local_delta)
    assert np.array_equal(together.trajectory, apart.trajectory)
    ens.plan(_obs(np.random.default_rng(4)), g, ens.encode("grasp the red nut"))
    assert len(calls) == 2  # another view, another pass
