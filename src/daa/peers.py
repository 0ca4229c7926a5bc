"""The field's policies, ACT and Diffusion Policy, trained by LeRobot 0.6's own `lerobot-train`
on a daa dataset, for `daa experiment peers`.

Each trains in its own process with one torch thread, as each DAA run does, for as many
seconds as the DAA side trained (`budget_s`): short calibration runs of LeRobot's own,
side by side as the trainings will be, measure each one's seconds per step on this
machine (`RUN/calibration.json`), and the training
then runs that many steps (at most `steps`), with a checkpoint every tenth of them. A
training still running at 1.25 x the budget (the machine slowed) is stopped and its last
checkpoint is the policy. The seconds spent are kept in `RUN/budget.json`, so a run the
session stopped resumes from its last checkpoint. `RUN/run.json` is written when it is
done, as for a daa run.

Recipe: LeRobot's defaults, except what our data and machine need: no pretrained backbone
(nothing downloads), so Diffusion Policy's ResNet takes group norm as its paper does when
trained from scratch; ACT's chunk of 20 steps (DAA's global horizon at our 10 Hz;
LeRobot's default, 100, is ten seconds, longer than most of our episodes); Diffusion
Policy sampling with DDIM in 10 steps (LeRobot's default, DDPM's 100, is ten times the
cost of every action chunk on a CPU).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from daa.errors import ConfigError

PEERS = ("act", "diffusion")
"""LeRobot policy types `daa experiment peers` trains."""


def lerobot_bin(name: str) -> Path:
    """A LeRobot command of this environment, or ConfigError saying how to get one."""
    path = Path(sys.executable).parent / name
    if not path.exists():
        raise ConfigError(f"{name} is not installed in this environment: the peers need LeRobot 0.6; "
                          "build the side env (scripts/lerobot_env.sh) and run .venv-lerobot/bin/daa")
    return path


def policy_args(policy_type: str, height: int, width: int) -> list[str]:
    """The recipe's `--policy.*` arguments for one peer (see the module docstring)."""
    if policy_type == "act":
        return ["--policy.pretrained_backbone_weights=null", "--policy.chunk_size=20",
                "--policy.n_action_steps=20"]
    if policy_type == "diffusion":
        return ["--policy.pretrained_backbone_weights=null", "--policy.use_group_norm=true",
                "--policy.noise_scheduler_type=DDIM", "--policy.num_inference_steps=10"]
    raise ConfigError(f"unknown peer {policy_type!r}; valid: {', '.join(PEERS)}")


def train_command(policy_type: str, data: Path, out: Path, steps: int, batch_size: int,
                  save_freq: int, height: int, width: int, device: str, seed: int) -> list[str]:
    return [str(lerobot_bin("lerobot-train")), f"--policy.type={policy_type}",
            "--dataset.repo_id=daa/local", f"--dataset.root={data}", "--dataset.video_backend=pyav",
            *policy_args(policy_type, height, width), f"--policy.device={device}",
            "--policy.push_to_hub=false", f"--output_dir={out}", f"--steps={steps}",
            f"--batch_size={batch_size}", "--num_workers=0", f"--save_freq={save_freq}",
            f"--log_freq={save_freq}", f"--seed={seed}", "--wandb.enable=false"]


def one_thread_env() -> dict[str, str]:
    """The environment of a peer's training: one torch thread, as each DAA run has."""
    return {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_DISABLE": "1"}


def last_checkpoint_step(out: Path) -> int:
    """Training step of LeRobot's last checkpoint under `out` (0 = none yet)."""
    state = out / "checkpoints" / "last" / "training_state" / "training_step.json"
    if not state.is_file():
        return 0
    return int(json.loads(state.read_text())["step"])


def prune_checkpoints(out: Path) -> None:
    """Keep only the checkpoint `last` points to: LeRobot keeps every one (with its
    optimiser state, 2.9 GB each for Diffusion Policy), and only the last is ever used."""
    folder = out / "checkpoints"
    last = folder / "last"
    if not last.exists():
        return
    kept = last.resolve().name
    for entry in folder.iterdir():  # only older ones: a newer one may be being written
        if entry.name.isdigit() and kept.isdigit() and int(entry.name) < int(kept):
            shutil.rmtree(entry, ignore_errors=True)


def policy_dir(run: Path) -> Path:
    """The policy folder agent kind `lerobot` loads for a peer run."""
    return run / "lerobot" / "checkpoints" / "last" / "pretrained_model"


def start(run: Path, policy_type: str, data: Path, steps: int, batch_size: int, save_freq: int,
          height: int, width: int, device: str, seed: int = 0) -> subprocess.Popen | None:
    """Start (or resume) one peer's training; None when it is already done."""
    if (run / "run.json").is_file():
        return None
    out = run / "lerobot"
    run.mkdir(parents=True, exist_ok=True)
    env = one_thread_env()
    if last_checkpoint_step(out):
        config = out / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
        cmd = [str(lerobot_bin("lerobot-train")), f"--config_path={config}", "--resume=true"]
    else:
        if out.exists():  # started but stopped before its first checkpoint: nothing to keep
            shutil.rmtree(out)
        cmd = train_command(policy_type, data, out, steps, batch_size, save_freq, height, width,
                            device, seed)
    with open(run / "train.log", "a") as log:  # the child holds its own copy of the file
        return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)


def spent(run: Path) -> float:
    """Seconds of training a peer run has taken so far, over every session."""
    f = run / "budget.json"
    return float(json.loads(f.read_text())["seconds"]) if f.is_file() else 0.0


STEP_LOG = re.compile(r"step:(\S+) .*? loss:([0-9.e+-]+).*? updt_s:([0-9.e+-]+) data_s:([0-9.e+-]+)")
"""One of lerobot-train's log lines: step, loss, seconds of update and of data per step."""


def measure_step_s(jobs: dict[str, tuple[Path, str]], data: Path, batch_size: int, height: int,
                   width: int, device: str) -> dict[str, float]:
    """Seconds per training step of each peer (name -> (run folder, policy type)) on this
    machine: 4-step lerobot-train runs, side by side as the trainings will run, each its
    last step's update and data time (the first steps pay for warm-up). Kept in
    `RUN/calibration.json` and read from there again."""
    env = one_thread_env()
    procs = {}
    for name, (run, kind) in jobs.items():
        if (run / "calibration.json").is_file():
            continue
        out = run / "calibration"
        if out.exists():
            shutil.rmtree(out)
        cmd = train_command(kind, data, out, 4, batch_size, 1, height, width, device, 0)
        cmd = [c for c in cmd if not c.startswith("--save_freq")] + ["--save_checkpoint=false"]
        run.mkdir(parents=True, exist_ok=True)
        with open(run / "calibration.log", "w") as log:
            procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
    for name, proc in procs.items():
        run, kind = jobs[name]
        proc.wait(3600)
        text = (run / "calibration.log").read_text()
        found = STEP_LOG.findall(text)
        if proc.returncode != 0 or not found:
            lines = [x for x in text.splitlines() if x.strip()]
            raise ConfigError(f"the calibration run of {kind} failed (exit {proc.returncode}): "
                              f"{lines[-1] if lines else 'no output'} (its log: {run / 'calibration.log'})")
        step_s = float(found[-1][2]) + float(found[-1][3])
        (run / "calibration.json").write_text(json.dumps({"step_s": step_s, "batch_size": batch_size}) + "\n")
    return {n: float(json.loads((run / "calibration.json").read_text())["step_s"]) for n, (run, _k) in jobs.items()}


def train_peers(jobs: dict[str, tuple[Path, str]], data: Path, budget_s: float | None, steps: int,
                batch_size: int, save_freq: int, height: int, width: int, device: str,
                seed: int = 0) -> dict[str, dict]:
    """Train the peers (name -> (run folder, LeRobot policy type)) side by side, each for
    `budget_s` seconds' worth of steps (None: `steps`, a checkpoint every `save_freq`) from
    training seed `seed`; returns each one's run.json."""
    plans = dict.fromkeys(jobs, (steps, save_freq))
    todo = {n: j for n, j in jobs.items() if not (j[0] / "run.json").is_file()}
    if budget_s is not None and todo:
        for name, step_s in measure_step_s(todo, data, batch_size, height, width, device).items():
            n = max(1, min(steps, int(budget_s / step_s)))
            plans[name] = (n, max(1, n // 10))
    procs = {n: (start(run, kind, data, plans[n][0], batch_size, plans[n][1], height, width, device, seed),
                 time.time() - spent(run)) for n, (run, kind) in jobs.items()}
    deadline = None if budget_s is None else 1.25 * budget_s
    while any(p is not None for p, _ in procs.values()):
        time.sleep(0.5)
        for name, (proc, began) in list(procs.items()):
            if proc is None:
                continue
            run = jobs[name][0]
            used = time.time() - began  # `began` is set back by what earlier sessions spent
            over = deadline is not None and used >= deadline and proc.poll() is None
            if over:
                proc.terminate()
                proc.wait(60)
            (run / "budget.json").write_text(json.dumps({"seconds": used, "budget_s": budget_s}) + "\n")
            prune_checkpoints(run / "lerobot")
            if proc.poll() is None:
                continue
            done_steps = last_checkpoint_step(run / "lerobot")
            if proc.returncode != 0 and not over:
                lines = [x for x in (run / "train.log").read_text().splitlines() if x.strip()]
                raise ConfigError(f"lerobot-train of {name} failed (exit {proc.returncode}): "
                                  f"{lines[-1] if lines else 'no output'} (the whole log: {run / 'train.log'})")
            if done_steps == 0:
                raise ConfigError(f"{name}: stopped at {used:.0f} s before its first checkpoint "
                                  f"(every {plans[name][1]} steps)")
            losses = [float(m[1]) for m in STEP_LOG.findall((run / "train.log").read_text())]
            (run / "run.json").write_text(json.dumps({
                "trainer": f"lerobot-train {jobs[name][1]}", "steps": done_steps,
                "planned_steps": plans[name][0], "seconds": used, "budget_s": budget_s,
                "stopped": "deadline" if over else "steps",
                "train_loss": {"total": losses[-1]} if losses else {},
                "samples_per_s": done_steps * batch_size / used if used else None}, indent=1) + "\n")
            procs[name] = (None, began)
    return {n: json.loads((run / "run.json").read_text()) for n, (run, _k) in jobs.items()}
