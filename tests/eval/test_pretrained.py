"""The LeRobot-style face of a trained run: from_pretrained, reset, select_action, save_pretrained."""

import numpy as np
import pytest
import torch

from daa.config import preset
from daa.data.reader import DaaDataset
from daa.data.schema import IMAGE_LEFT, IMAGE_RIGHT, STATE, Schema
from daa.data.synthetic import write_sample_dataset
from daa.errors import CheckpointError, ConfigError
from daa.eval.policies import ENSEMBLE_FILE, EnsemblePolicy
from daa.eval.pretrained import MODEL_FILE, PretrainedPolicy
from daa.train import train

SMALL = ["language.encoder=hash", "language.dim=32", "gaze.image_height=48", "gaze.image_width=64",
         "gaze.grid_rows=6", "gaze.grid_cols=8", "fovea.size=32", "train.batch_size=4",
         "policy.local_chunk=3", "policy.velocity=true", "gaze.state_input=true"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("pretrained")
    data = write_sample_dataset(root / "ds", episodes=4, length=12,
                                schema=Schema(image_height=64, image_width=96))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        train(preset("tiny").override(SMALL), data, root / "run", "all", max_steps=2,
              progress=False, tensorboard=False)
        train(preset("tiny").override([*SMALL, "train.seed=1"]), data, root / "member", "policy",
              max_steps=2, progress=False, tensorboard=False)
    finally:
        torch.set_num_threads(threads)
    return root / "run", DaaDataset(data).calibration


def _episode(agent, calibration, steps=6):
    rng = np.random.default_rng(0)
    agent.reset("grasp the red nut", calibration)
    state = np.r_[0.4, 0.2, 0.3, 1, 0, 0, 0, 1, 0, 1.0, 0.4, -0.2, 0.3, 1, 0, 0, 0, 1, 0, 1.0]
    out = []
    for _ in range(steps):
        obs = {IMAGE_LEFT: rng.integers(0, 255, (64, 96, 3), dtype=np.uint8),
               IMAGE_RIGHT: rng.integers(0, 255, (64, 96, 3), dtype=np.uint8), STATE: state}
        target = agent.select_action(obs)
        out.append(target)
        state = 0.5 * state + 0.5 * target  # an arm that covers half of each commanded step
    return np.stack(out)


def test_a_run_acts_step_by_step_and_its_export_acts_the_same(trained, tmp_path):
    run, calibration = trained
    agent = PretrainedPolicy.from_pretrained(run)
    with pytest.raises(RuntimeError, match="reset"):
        agent.select_action({})
    actions = _episode(agent, calibration)
    assert actions.shape == (6, 20) and np.isfinite(actions).all()
    assert ((actions[:, [9, 19]] >= 0) & (actions[:, [9, 19]] <= 1)).all()  # grippers in range

    export = agent.save_pretrained(tmp_path / "export", card="trained for 2 steps")
    assert {p.name for p in export.iterdir()} >= {"config.json", MODEL_FILE, "checksums.json", "README.md"}
    assert "select_action" in (export / "README.md").read_text()
    again = PretrainedPolicy.from_pretrained(export)
    np.testing.assert_array_equal(_episode(again, calibration), actions)  # same weights, same acts


def test_a_damaged_export_or_a_missing_calibration_is_refused(trained, tmp_path):
    run, _calibration = trained
    export = PretrainedPolicy.from_pretrained(run).save_pretrained(tmp_path / "export")
    with pytest.raises(ConfigError, match="calibration"):
        PretrainedPolicy.from_pretrained(export).reset("grasp the red nut")
    raw = bytearray((export / MODEL_FILE).read_bytes())
    raw[-3] ^= 0xFF
    (export / MODEL_FILE).write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match=MODEL_FILE):
        PretrainedPolicy.from_pretrained(export)
    with pytest.raises(CheckpointError, match="not a folder"):
        PretrainedPolicy.from_pretrained(tmp_path / "nothing")


def test_an_export_refuses_a_gaze_predictor_whose_state_statistics_are_not_the_policys(trained, tmp_path):
    """An export holds one normaliser; a state-reading gaze predictor trained on other data
    would read its input wrongly, so it is refused rather than exported."""
    from dataclasses import replace

    agent = PretrainedPolicy.from_pretrained(trained[0])
    nrm = agent.policy.normalizer
    agent.policy.gaze_normalizer = replace(nrm, state_mean=nrm.state_mean + 1.0)
    with pytest.raises(ConfigError, match="own run's statistics"):
        agent.save_pretrained(tmp_path / "export")
    assert not (tmp_path / "export").exists()


def test_a_run_folder_naming_ensemble_members_acts_as_their_mean_and_exports_whole(trained, tmp_path):
    import json
    import shutil

    run, calibration = trained
    alone = _episode(PretrainedPolicy.from_pretrained(run), calibration)
    folder = tmp_path / "reference"
    shutil.copytree(run, folder)
    shutil.copytree(run.parent / "member", folder / "members" / "seed1")
    (folder / ENSEMBLE_FILE).write_text(json.dumps({"members": ["members/seed1"]}))
    agent = PretrainedPolicy.from_pretrained(folder)
    assert isinstance(agent.policy, EnsemblePolicy) and len(agent.policy.members) == 2
    actions = _episode(agent, calibration)
    assert np.isfinite(actions).all() and not np.allclose(actions, alone)  # the member counts

    export = agent.save_pretrained(tmp_path / "export")
    assert "mean of 2" in (export / "README.md").read_text()
    again = PretrainedPolicy.from_pretrained(export)
    assert isinstance(again.policy, EnsemblePolicy)
    np.testing.assert_array_equal(_episode(again, calibration), actions)

    (folder / ENSEMBLE_FILE).write_text(json.dumps({"members": "members/seed1"}))
    with pytest.raises(CheckpointError, match="'members' must be a list"):
        PretrainedPolicy.from_pretrained(folder)


def test_a_policy_run_trained_apart_loads_with_its_linked_or_given_gaze_run(trained, tmp_path):
    """`daa demo` and the experiments train the policy apart from the gaze predictor."""
    from daa.errors import CheckpointError
    from daa.train.checkpoint import link_gaze_run

    run, calibration = trained
    member = run.parent / "member"  # a policy-only run
    with pytest.raises(CheckpointError, match="no trained gaze model"):
        PretrainedPolicy.from_pretrained(member)
    given = _episode(PretrainedPolicy.from_pretrained(member, gaze_run=run), calibration)
    link_gaze_run(member, run)
    try:
        linked = _episode(PretrainedPolicy.from_pretrained(member), calibration)
    finally:
        (member / "gaze_run.json").unlink()
    np.testing.assert_array_equal(linked, given)
