"""`daa.peers` against a stand-in `lerobot-train` (a script that logs and checkpoints as
LeRobot does): the steps that fit the budget, the checkpoint at the deadline, the resume."""

import json
import sys
import textwrap

import pytest

import daa.peers as peers
from daa.errors import ConfigError

FAKE = textwrap.dedent('''
    #!{python}
    import json, sys, time
    from pathlib import Path
    args = dict(a[2:].split("=", 1) for a in sys.argv[1:] if a.startswith("--") and "=" in a)
    if "config_path" in args:  # --resume=true: the saved run's own settings
        args = json.loads(Path(args["config_path"]).read_text())
    out, steps = Path(args["output_dir"]), int(args["steps"])
    every, step_s = int(args.get("save_freq", steps)), {step_s}
    state = out / "checkpoints" / "last" / "training_state" / "training_step.json"
    start = json.loads(state.read_text())["step"] if state.is_file() else 0
    for step in range(start + 1, steps + 1):
        time.sleep(step_s)
        print(f"step:{{step}} smpl:{{step * 8}} loss:{{1 / step:.4f}} grdn:1.0 lr:1e-4 updt_s:{{step_s}} data_s:0.0", flush=True)
        if args.get("save_checkpoint", "true") == "true" and (step % every == 0 or step == steps):
            folder = out / "checkpoints" / f"{{step:06d}}"
            (folder / "pretrained_model").mkdir(parents=True, exist_ok=True)
            (folder / "pretrained_model" / "train_config.json").write_text(json.dumps(args))
            (folder / "training_state").mkdir(parents=True, exist_ok=True)
            (folder / "training_state" / "training_step.json").write_text(json.dumps({{"step": step}}))
            last = out / "checkpoints" / "last"
            if last.is_symlink():
                last.unlink()
            last.symlink_to(folder.name)
''')


@pytest.fixture
def lerobot(tmp_path, monkeypatch):
    """A `lerobot-train` beside this interpreter, taking `step_s` seconds a step."""
    def install(step_s: float):
        bin_dir = tmp_path / "bin"
        bin_dir.mkdir(exist_ok=True)
        fake = bin_dir / "lerobot-train"
        fake.write_text(FAKE.format(python=sys.executable, step_s=step_s).lstrip())
        fake.chmod(0o755)
        monkeypatch.setattr(peers.sys, "executable", str(bin_dir / "python"))
    return install


def test_a_peer_trains_the_steps_that_fit_the_budget_and_is_found_done(lerobot, tmp_path):
    lerobot(0.05)
    jobs = {"act": (tmp_path / "runs" / "act", "act")}
    done = peers.train_peers(jobs, tmp_path / "data", budget_s=1.0, steps=10**6, batch_size=8,
                             save_freq=100, height=36, width=64, device="cpu")
    assert done["act"]["planned_steps"] == 20 and done["act"]["steps"] == 20  # 1 s / 0.05 s
    assert done["act"]["stopped"] == "steps" and done["act"]["train_loss"]["total"] == pytest.approx(0.05)
    assert peers.policy_dir(jobs["act"][0]).is_dir()
    again = peers.train_peers(jobs, tmp_path / "data", budget_s=1.0, steps=10**6, batch_size=8,
                              save_freq=100, height=36, width=64, device="cpu")
    assert again == done  # a finished peer is not trained again


def test_a_peer_trains_from_the_seed_it_is_given(lerobot, tmp_path):
    lerobot(0.01)
    run = tmp_path / "runs" / "act"
    peers.train_peers({"act": (run, "act")}, tmp_path / "data", budget_s=None, steps=2, batch_size=8,
                      save_freq=1, height=36, width=64, device="cpu", seed=2)
    saved = json.loads((peers.policy_dir(run) / "train_config.json").read_text())
    assert saved["seed"] == "2"


def test_a_peer_slower_than_calibrated_stops_at_the_deadline_with_its_last_checkpoint(lerobot, tmp_path):
    lerobot(0.05)
    run = tmp_path / "runs" / "dp"
    (run).mkdir(parents=True)
    (run / "calibration.json").write_text(json.dumps({"step_s": 0.01}))  # it claimed 5x faster
    done = peers.train_peers({"dp": (run, "diffusion")}, tmp_path / "data", budget_s=1.0, steps=10**6,
                             batch_size=8, save_freq=100, height=36, width=64, device="cpu")["dp"]
    assert done["stopped"] == "deadline" and done["planned_steps"] == 100
    assert 10 <= done["steps"] < 100 and done["steps"] % 10 == 0  # a checkpoint every tenth
    kept = sorted(p.name for p in (run / "lerobot" / "checkpoints").iterdir())
    assert kept == [f"{done['steps']:06d}", "last"]  # the earlier ones pruned
    assert json.loads((run / "budget.json").read_text())["seconds"] >= 1.25


def test_a_peer_stopped_before_its_first_checkpoint_is_one_error(lerobot, tmp_path):
    lerobot(2.0)
    run = tmp_path / "runs" / "act"
    run.mkdir(parents=True)
    (run / "calibration.json").write_text(json.dumps({"step_s": 0.01}))
    with pytest.raises(ConfigError, match="before its first checkpoint"):
        peers.train_peers({"act": (run, "act")}, tmp_path / "data", budget_s=0.2, steps=10**6,
                          batch_size=8, save_freq=100, height=36, width=64, device="cpu")
