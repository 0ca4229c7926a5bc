import json

from daa.demo import usable_reference
from daa.eval.policies import ENSEMBLE_FILE, ensemble_members
from daa.reference import MEMBER_FILES, POLICY_WEIGHTS, SHIPPED_FILES, ship


def _fake_run(root):
    for rel in (*SHIPPED_FILES, "checkpoint/optimizer.safetensors", "metrics.jsonl"):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(rel)
    return root


def test_ship_copies_what_evaluation_reads_and_nothing_to_resume_from(tmp_path):
    run = _fake_run(tmp_path / "run")
    dest = tmp_path / "models" / "reference"
    dest.parent.mkdir()
    (dest.parent / "reference.tmp").mkdir()  # an interrupted earlier copy
    (dest.parent / "reference.tmp" / "stale").write_text("x")
    ship(run, dest, {"commit": "abc", "image_size": [180, 320]})
    shipped = sorted(str(p.relative_to(dest)) for p in dest.rglob("*") if p.is_file())
    assert shipped == sorted([*SHIPPED_FILES, "provenance.json"])
    assert json.loads((dest / "provenance.json").read_text())["commit"] == "abc"
    assert not (dest.parent / "reference.tmp").exists()
    ship(run, dest, {"commit": "def"})  # shipping again replaces the reference whole
    assert json.loads((dest / "provenance.json").read_text())["commit"] == "def"


def _trained_run(root, **tensors):
    """A fake run whose policy weights are real tensors with their digest recorded."""
    from safetensors.torch import save_file

    from daa.checksum import sha256_file

    run = _fake_run(root)
    save_file(tensors, str(run / POLICY_WEIGHTS))
    (run / "checkpoint/trainer.json").write_text(json.dumps(
        {"parts": ["policy"], "sha256": {"policy.safetensors": sha256_file(run / POLICY_WEIGHTS)}}))
    return run


def test_ensemble_members_ship_their_policies_and_are_listed_for_evaluation(tmp_path):
    import torch

    members = {f"seed{k}": _trained_run(tmp_path / f"run-seed{k}", w=torch.ones(2)) for k in (1, 2)}
    dest = ship(_trained_run(tmp_path / "run", w=torch.ones(2)), tmp_path / "ref", {"commit": "abc"},
                members=members)
    shipped = sorted(str(p.relative_to(dest)) for p in dest.rglob("*") if p.is_file())
    assert shipped == sorted([*SHIPPED_FILES, "provenance.json", ENSEMBLE_FILE,
                              *(f"members/{m}/{rel}" for m in members for rel in MEMBER_FILES)])
    assert "checkpoint/gaze.safetensors" not in MEMBER_FILES  # members look with the reference's gaze
    assert ensemble_members(dest) == [dest / "members/seed1", dest / "members/seed2"]
    assert ensemble_members(ship(tmp_path / "run", tmp_path / "single", {})) == []


def test_shipped_members_store_only_their_trained_tensors_and_load_whole(tmp_path):
    """The frozen backbone is the same in every member: each ships once, in the first's
    file, and a member's file reads back bitwise as trained, checked by its new digest."""
    import pytest
    import torch

    from daa.errors import CheckpointError
    from daa.train.checkpoint import read_tensors

    frozen, trained = torch.randn(5000), torch.randn(3)
    first = _trained_run(tmp_path / "run", frozen=frozen, head=torch.zeros(3))
    member = _trained_run(tmp_path / "run-seed1", frozen=frozen.clone(), head=trained)
    dest = ship(first, tmp_path / "ref", {}, members={"seed1": member})
    shipped = dest / "members/seed1" / POLICY_WEIGHTS
    assert shipped.stat().st_size < (member / POLICY_WEIGHTS).stat().st_size / 10
    digest = json.loads((dest / "members/seed1/checkpoint/trainer.json").read_text())["sha256"]["policy.safetensors"]
    back = read_tensors(shipped, digest)
    assert torch.equal(back["frozen"], frozen) and torch.equal(back["head"], trained)
    with open(dest / POLICY_WEIGHTS, "r+b") as f:  # the first's file damaged: named, not loaded
        f.seek(-4, 2)
        f.write(b"\x00\x00\x00\x01")
    with pytest.raises(CheckpointError, match="shares tensors|damaged"):
        read_tensors(shipped, digest)
    (dest / POLICY_WEIGHTS).unlink()
    with pytest.raises(CheckpointError, match="which is missing"):
        read_tensors(shipped, digest)


def test_demo_evaluates_a_reference_only_at_the_image_size_it_was_trained_on(tmp_path, capsys):
    assert usable_reference(None, 180, 320) is None
    assert usable_reference(tmp_path / "nowhere", 180, 320) is None
    assert "no reference policy" in capsys.readouterr().out
    dest = tmp_path / "ref"
    ship(_fake_run(tmp_path / "run"), dest, {"image_size": [180, 320]})
    assert usable_reference(dest, 180, 320) == dest
    assert usable_reference(dest, 360, 640) is None
    assert "trained on 320x180 images" in capsys.readouterr().out


def test_demo_evaluates_a_reference_only_on_the_arm_it_was_trained_on(tmp_path, capsys):
    dest = tmp_path / "ref"
    ship(_fake_run(tmp_path / "run"), dest, {"image_size": [180, 320], "data": {"controller_kp": 2500.0}})
    assert usable_reference(dest, 180, 320, 2500.0) == dest
    assert usable_reference(dest, 180, 320, 700.0) is None
    assert "arms of stiffness 2500.0" in capsys.readouterr().out
    ship(_fake_run(tmp_path / "run"), dest, {"image_size": [180, 320]})  # from before kp was recorded
    assert usable_reference(dest, 180, 320, 700.0) == dest


def test_a_policy_and_a_gaze_run_trained_apart_ship_as_one_reference(tmp_path):
    """The gaze weights come from the gaze run, with its SHA-256 and its gaze config, so
    the shipped folder loads as one run; runs of different language configs are refused."""
    import pytest

    from daa.errors import ConfigError

    policy, gaze = _fake_run(tmp_path / "run"), _fake_run(tmp_path / "run-gaze")
    for run, tag in ((policy, "p"), (gaze, "g")):
        (run / "config.json").write_text(json.dumps({"gaze": {"width": 8}, "language": {}, "tag": tag}))
        (run / "checkpoint/trainer.json").write_text(json.dumps(
            {"parts": ["policy" if tag == "p" else "gaze"],
             "sha256": {f"{'policy' if tag == 'p' else 'gaze'}.safetensors": tag * 64}}))
        (run / "checkpoint/gaze.safetensors").write_text(f"gaze of {tag}")
    dest = ship(policy, tmp_path / "reference", {"commit": "abc"}, gaze_run=gaze)
    assert (dest / "checkpoint/gaze.safetensors").read_text() == "gaze of g"
    state = json.loads((dest / "checkpoint/trainer.json").read_text())
    assert state["sha256"] == {"policy.safetensors": "p" * 64, "gaze.safetensors": "g" * 64}
    assert state["parts"] == ["gaze", "policy"]
    assert json.loads((dest / "config.json").read_text())["tag"] == "p"
    (gaze / "config.json").write_text(json.dumps({"gaze": {"width": 16}, "language": {}}))
    shipped = json.loads((ship(policy, tmp_path / "reference2", {}, gaze_run=gaze) / "config.json").read_text())
    assert (shipped["tag"], shipped["gaze"]) == ("p", {"width": 16})  # the shipped gaze network's config
    (gaze / "config.json").write_text(json.dumps({"gaze": {}, "language": {"max_tokens": 8}}))
    with pytest.raises(ConfigError, match="language config differs"):
        ship(policy, tmp_path / "reference3", {}, gaze_run=gaze)


def test_a_gaze_run_whose_config_has_the_old_backbone_fields_ships_with_a_new_policy_run(tmp_path):
    """The shipped reference's gaze run wrote its backbone as flat fields; a policy run
    trained since writes `backbone: {...}`. Same network, so they ship together."""
    policy, gaze = _fake_run(tmp_path / "run"), _fake_run(tmp_path / "run-gaze")
    (policy / "config.json").write_text(json.dumps({"gaze": {"backbone": {
        "name": "tf_efficientnetv2_b0", "channels": 0.25, "depth": 0.34, "pretrained_path": "",
        "frozen": False}, "width": 32}}))
    (gaze / "config.json").write_text(json.dumps({"gaze": {
        "backbone": "tf_efficientnetv2_b0", "backbone_channels": 0.25, "backbone_depth": 0.34,
        "pretrained_path": "", "width": 32}}))
    for run in (policy, gaze):
        (run / "checkpoint/trainer.json").write_text(json.dumps({"parts": []}))
    assert (ship(policy, tmp_path / "reference", {}, gaze_run=gaze) / "config.json").is_file()


def test_a_gaze_run_that_reads_arm_states_ships_only_with_the_same_state_statistics(tmp_path):
    """The shipped folder holds one normaliser (the policy run's); a gaze predictor with
    `gaze.state_input` normalised its input with its own run's, so they must agree."""
    import numpy as np
    import pytest

    from daa.data.normalize import Normalizer
    from daa.errors import ConfigError

    policy, gaze = _fake_run(tmp_path / "run"), _fake_run(tmp_path / "run-gaze")
    stats = {k: np.ones(20, np.float32) for k in ("state_mean", "state_std", "delta_mean", "delta_std")}
    for run in (policy, gaze):
        (run / "config.json").write_text(json.dumps({"gaze": {"state_input": True}}))
        (run / "checkpoint/trainer.json").write_text(json.dumps({"parts": []}))
        Normalizer(**stats).save(run)
    assert (ship(policy, tmp_path / "reference", {}, gaze_run=gaze) / "config.json").is_file()
    Normalizer(**(stats | {"state_mean": np.zeros(20, np.float32)})).save(gaze)
    with pytest.raises(ConfigError, match="statistics other than"):
        ship(policy, tmp_path / "reference2", {}, gaze_run=gaze)


def test_the_shipped_reference_loads_whole_and_fits_the_repository(tmp_path):
    """What `daa demo` evaluates on a fresh clone: every member's weights verified against
    their recorded digests, within the 25 MB the issue allows, with its provenance."""
    from daa.config import REFERENCE_DIR
    from daa.eval.pretrained import PretrainedPolicy

    size = sum(f.stat().st_size for f in REFERENCE_DIR.rglob("*") if f.is_file())
    assert size <= 25e6, size
    provenance = json.loads((REFERENCE_DIR / "provenance.json").read_text())
    members = ensemble_members(REFERENCE_DIR)
    assert len(members) + 1 == provenance["recipe"]["members"]
    assert sorted(provenance["members"]) == sorted(m.name for m in members)
    policy = PretrainedPolicy.from_pretrained(REFERENCE_DIR).policy
    assert len(getattr(policy, "members", [policy])) == len(members) + 1
