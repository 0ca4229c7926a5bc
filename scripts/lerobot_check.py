"""Two-way check against LeRobot 0.6: run with the side env (scripts/lerobot_env.sh).

    .venv-lerobot/bin/python scripts/lerobot_check.py [--workdir DIR]

1. daa writes synthetic datasets (mp4 cameras; mp4 cameras + depth, the form `daa
   generate` writes by default; PNG cameras + depth); LeRobotDataset(repo_id, root=path)
   loads them and every frame's state, action, gaze, dual-action label, task, images and
   depth (`depth.left`, uint16 mm, not a camera to LeRobot) are compared.
2. The plain `lerobot-train --policy.type=act --dataset.root=DATA` a LeRobot user types
   (no feature list) trains a few steps on the mp4 + depth dataset, and `lerobot-doctor
   check` (when installed) reports no failure on it.
3. LeRobot writes a dataset with the same features, and one with its own depth camera
   (the older daa form); DaaDataset reads both and compares; DatasetWriter appends an
   episode to it and LeRobot loads the result.
Prints one line per check and exits 1 on any mismatch.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from daa.data.reader import DaaDataset
from daa.data.schema import (
    ACTION,
    CAMERA_KEYS,
    DEPTH_LEFT,
    DUAL_ACTION,
    GAZE,
    LEGACY_DEPTH_LEFT,
    STATE,
    Schema,
)
from daa.data.synthetic import make_episode, write_sample_dataset

NUMERIC = (STATE, ACTION, GAZE)
IMAGE_TOL = 12.0  # mean absolute pixel error allowed after lossy video (0..255)


def lerobot_reads_ours(root: Path, image_kind: str, depth: bool = False) -> list[str]:
    schema = Schema(image_height=64, image_width=96, image_kind=image_kind, depth=depth)
    write_sample_dataset(root, episodes=3, length=12, schema=schema, seed=1)
    return lerobot_reads(root, f"{image_kind}{' + depth' if depth else ''}")


def lerobot_reads(root: Path, label: str) -> list[str]:
    """LeRobotDataset on a dataset of ours, every frame compared with DaaDataset's."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ours = DaaDataset(root)
    depth = ours.schema.depth
    theirs = LeRobotDataset("daa/check", root=root, video_backend="pyav")
    problems = []
    if depth and DEPTH_LEFT in theirs.meta.camera_keys:
        problems.append(f"lerobot takes {DEPTH_LEFT!r} for a camera, so every policy would take it")
    if len(theirs) != ours.num_frames or theirs.num_episodes != ours.num_episodes:
        problems.append(
            f"sizes: lerobot {len(theirs)} frames/{theirs.num_episodes} eps, daa {ours.num_frames}/{ours.num_episodes}"
        )
    worst = 0.0
    for i in range(ours.num_frames):
        a, b = ours.frame(i), theirs[i]
        for key in NUMERIC:
            if not np.array_equal(a[key], b[key].numpy(), equal_nan=True):
                problems.append(f"frame {i} {key} differs")
        if depth and not np.array_equal(a[DEPTH_LEFT], b[DEPTH_LEFT].numpy().reshape(a[DEPTH_LEFT].shape)):
            problems.append(f"frame {i} depth differs")  # LeRobot: uint16 (H, W) millimetres
        if int(a[DUAL_ACTION][0]) != int(b[DUAL_ACTION]):
            problems.append(f"frame {i} dual_action differs")
        if b["task"] != ours.episode_task(int(a["episode_index"])):
            problems.append(f"frame {i} task {b['task']!r} differs")
        for key in CAMERA_KEYS:
            img = (b[key].permute(1, 2, 0).numpy() * 255.0).round()
            err = float(np.abs(img - a[key].astype(np.float64)).mean())
            worst = max(worst, err)
            if err > 1.0:  # both decode the same stored frames
                problems.append(f"frame {i} {key}: mean |diff| {err:.2f} between decoders")
    print(
        f"[daa -> lerobot, {label}] {ours.num_episodes} episodes, {ours.num_frames} frames; "
        f"numeric bit-exact: {not any('differs' in p for p in problems)}; "
        f"image max mean|diff| lerobot vs daa decode: {worst:.3f}"
    )
    return problems


def lerobot_trains_on_ours(root: Path) -> list[str]:
    """The command a LeRobot user types, `lerobot-train --policy.type=act --dataset.root=DATA`,
    with no feature list: LeRobot picks the inputs from the dataset (the RGB cameras and the
    state; `depth.left`, `gaze` and `dual_action` are outside them) and trains 2 steps."""
    bin_dir = Path(sys.executable).parent
    cmd = [str(bin_dir / "lerobot-train"), "--dataset.repo_id=daa/check", f"--dataset.root={root}",
           "--dataset.video_backend=pyav", "--policy.type=act", "--policy.device=cpu",
           "--policy.push_to_hub=false", "--policy.pretrained_backbone_weights=null",
           "--policy.chunk_size=8", "--policy.n_action_steps=8", "--steps=2", "--batch_size=2",
           "--num_workers=0", f"--output_dir={root.parent / f'act-{root.name}'}", "--save_freq=2",
           "--wandb.enable=false", "--log_freq=1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    log = proc.stdout + proc.stderr
    trained = proc.returncode == 0 and "step:2 " in log
    print(f"[lerobot-train act on ours] 2 steps: {'ok' if trained else 'FAILED'}")
    return [] if trained else [f"lerobot-train act failed (rc {proc.returncode}): {log[-1500:]}"]


def policy_sees_what_it_trained_on(root: Path) -> list[str]:
    """Agent kind `lerobot` (`daa.eval.lerobot_agent`) on the ACT `lerobot_trains_on_ours`
    saved: the batch it builds from a daa frame is the one LeRobot's dataset gives in
    training (state bit for bit, cameras as both decode them), and both give one action."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from daa.eval.lerobot_agent import LeRobotPolicy

    agent = LeRobotPolicy(root.parent / f"act-{root.name}", "cpu")
    ours, theirs = DaaDataset(root), LeRobotDataset("daa/check", root=root, video_backend="pyav")
    problems, worst, gap = [], 0.0, 0.0
    for i in (0, ours.num_frames - 1):
        a = ours.frame(i)
        mine = agent.batch(a, ours.episode_task(int(a["episode_index"])))
        item = theirs[i]
        if not torch.equal(mine[STATE][0], item[STATE]):
            problems.append(f"frame {i}: the agent's state differs from LeRobot's")
        for key in CAMERA_KEYS:
            worst = max(worst, float((mine[key][0] - item[key]).abs().max()))
        batch = {k: (v[None] if isinstance(v, torch.Tensor) else [v]) for k, v in item.items()
                 if k in mine}
        acts = []
        for b in (mine, batch):
            agent.reset()
            with torch.inference_mode():
                acts.append(agent.post(agent.policy.select_action(agent.pre(b))))
        gap = max(gap, float((acts[0] - acts[1]).abs().max()))
    if worst > 1e-6 or gap > 1e-5:
        problems.append(f"the agent's cameras differ from LeRobot's by {worst:.2g}, its actions by {gap:.2g}")
    print(f"[agent kind lerobot on that ACT] state bit-exact: {not problems}; camera max |diff| "
          f"{worst:.2g}; action max |diff| {gap:.2g}")
    return problems


def daa_eval_runs_it(root: Path) -> list[str]:
    """`daa eval --agent lerobot:act=FOLDER` in this env: one episode through our runner."""
    out = root.parent / f"eval-{root.name}"
    cmd = [str(Path(sys.executable).parent / "daa"), "eval", "--agent",
           f"lerobot:act={root.parent / f'act-{root.name}'}", "--data", str(root), "--tasks", "grasp",
           "--episodes", "1", "--horizon", "3", "--workers", "1", "--videos", "0",
           "--no-progress", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    summary = [x for x in proc.stdout.splitlines() if x.startswith("{")]
    ok = proc.returncode == 0 and (out / "results.json").is_file() and bool(summary) and '"act": "' in summary[-1]
    print(f"[daa eval --agent lerobot:act=...] {'ok: ' + summary[-1] if ok else 'FAILED'}")
    return [] if ok else [f"daa eval of the LeRobot policy failed (rc {proc.returncode}): {proc.stderr[-1500:]}"]


FORMAT_CHECKS = "metadata,temporal,videos,consistency,portability"
"""lerobot-doctor's checks of the format; the others judge the content (constant state
dimensions, lost gaze samples), which a synthetic dataset has by design."""
GENERATED_CHECKS = "metadata,temporal,actions,videos,statistics,episodes,consistency,training,portability,per_episode"
"""Every lerobot-doctor 0.2 check but `anomalies`, which crashes (`only length-1 arrays can
be converted`) on any feature of more than one axis, such as `depth.left` (H, W): it does
so on the datasets LeRobot itself writes with that feature (`ours_reads_lerobot`)."""


def doctor_checks_ours(root: Path, checks: str | None = None) -> list[str]:
    """The third-party validator `lerobot-doctor`, when installed in this env."""
    doctor = Path(sys.executable).parent / "lerobot-doctor"
    if not doctor.exists():
        print("[lerobot-doctor] not installed: skipped (pip install lerobot-doctor)")
        return []
    cmd = [str(doctor), "check", str(root), *(["--checks", checks] if checks else [])]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    failed = [line for line in proc.stdout.splitlines() if line.startswith(("[FAIL]", "[ERROR]"))]
    print(f"[lerobot-doctor check on {root.name}, {'checks ' + checks if checks else 'every check'}] "
          f"exit {proc.returncode}, {len(failed)} failing: {', '.join(failed) or 'none'}")
    if proc.returncode != 0 or failed:
        return [f"lerobot-doctor: exit {proc.returncode}: {(proc.stdout + proc.stderr)[-1500:]}"]
    return []


def ours_reads_lerobot(root: Path, image_kind: str = "video") -> list[str]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    # mp4 cameras with `depth.left` arrays (daa's form); PNG cameras with LeRobot's own depth
    # camera (a TIFF per frame, the older daa form)
    camera = image_kind == "image"
    schema = Schema(image_height=64, image_width=96, image_kind=image_kind, depth=True,
                    depth_storage="image" if camera else "array")
    depth_key = schema.depth_key
    features = {k: {**f.lerobot_info()} for k, f in schema.features.items()}
    for f in features.values():
        f["shape"] = tuple(f["shape"])
    ds = LeRobotDataset.create(
        "daa/lerobot",
        fps=schema.fps,
        features=features,
        root=root,
        robot_type="dual_ur5e",
        use_videos=image_kind == "video",
    )
    rng = np.random.default_rng(2)
    written = []
    for ep in range(2):
        frames = make_episode(schema, 8 + 3 * ep, rng)
        task = f"lerobot task {ep}"
        for t in range(len(frames[STATE])):
            frame = {k: v[t] for k, v in frames.items()}
            if camera:
                frame[LEGACY_DEPTH_LEFT] = frame.pop(DEPTH_LEFT)[..., None]  # LeRobot's (H, W, 1)
            ds.add_frame({**frame, "task": task})
        ds.save_episode()
        written.append((frames, task))
    ds.finalize()
    from daa.data.validate import validate_dataset

    ours = DaaDataset(root)
    problems = [f"daa validate: {p}" for p in validate_dataset(root)]
    worst = 0.0
    for ep, (frames, task) in enumerate(written):
        got = ours.episode(ep)
        if ours.episode_task(ep) != task:
            problems.append(f"episode {ep} task {ours.episode_task(ep)!r} != {task!r}")
        if not np.array_equal(got[depth_key], frames[DEPTH_LEFT]):
            problems.append(f"episode {ep} depth differs")
        for key in (*NUMERIC, DUAL_ACTION):
            if not np.array_equal(got[key], frames[key], equal_nan=True):
                problems.append(f"episode {ep} {key} differs")
        for key in CAMERA_KEYS:
            err = float(np.abs(got[key].astype(np.float64) - frames[key]).mean())
            worst = max(worst, err)
            if err > (IMAGE_TOL if image_kind == "video" else 0.0):
                problems.append(f"episode {ep} {key}: mean |diff| {err:.2f} > {IMAGE_TOL}")
    print(
        f"[lerobot -> daa, {image_kind} + {'its depth camera' if camera else DEPTH_LEFT}] {ours.num_episodes} episodes, {ours.num_frames} frames, tasks {ours.tasks}; "
        f"numeric bit-exact: {not any('differs' in p for p in problems)}; "
        f"image mean|diff| vs source ({'AV1, lossy' if image_kind == 'video' else 'PNG'}): {worst:.2f}"
    )
    # daa appends to LeRobot's dataset; LeRobot and daa both see the old and new episodes.
    from daa.data.schema import EpisodeMeta
    from daa.data.writer import DatasetWriter

    extra = make_episode(schema, 6, rng)
    with DatasetWriter(root, schema) as w:
        w.write_episode(extra, "appended by daa", EpisodeMeta(task_group="grasp"))
    again = DaaDataset(root)
    theirs = LeRobotDataset("daa/lerobot", root=root, video_backend="pyav")
    if theirs.num_episodes != 3 or len(theirs) != ours.num_frames + 6:
        problems.append(
            f"after append lerobot sees {theirs.num_episodes} episodes / {len(theirs)} frames"
        )
    last = theirs[len(theirs) - 1]
    if last["task"] != "appended by daa" or not np.array_equal(
        last[STATE].numpy(), extra[STATE][-1]
    ):
        problems.append("appended episode differs in lerobot")
    for ep, (frames, _) in enumerate(written):
        if not np.array_equal(again.episode(ep, cameras=())[STATE], frames[STATE]):
            problems.append(f"episode {ep} changed by the append")
    if not np.array_equal(last[depth_key].numpy().reshape(extra[DEPTH_LEFT][-1].shape),
                                    extra[DEPTH_LEFT][-1]):
        problems.append("appended episode's depth differs in lerobot")
    print(
        f"[daa appends to lerobot's] lerobot sees {theirs.num_episodes} episodes, {len(theirs)} frames; "
        f"tasks {theirs.meta.tasks.index.tolist()}"
    )
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workdir", type=Path, default=None)
    parser.add_argument("--generated", type=Path, default=None,
                        help="a dataset `daa generate` wrote (the main env's): also read, trained on and "
                        "checked by every lerobot-doctor check")
    args = parser.parse_args()
    work = args.workdir or Path(tempfile.mkdtemp(prefix="daa-lerobot-check-"))
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    problems = lerobot_reads_ours(work / "ours-video", "video")
    problems += lerobot_reads_ours(work / "ours-video-depth", "video", depth=True)
    problems += lerobot_reads_ours(work / "ours-image", "image", depth=True)
    problems += lerobot_trains_on_ours(work / "ours-video-depth")
    problems += policy_sees_what_it_trained_on(work / "ours-video-depth")
    problems += doctor_checks_ours(work / "ours-video-depth", FORMAT_CHECKS)
    if args.generated:
        generated = work / "generated"
        shutil.copytree(args.generated, generated)  # lerobot-train writes nothing into it, but keep it safe
        problems += lerobot_reads(generated, "daa generate")
        problems += lerobot_trains_on_ours(generated)
        problems += daa_eval_runs_it(generated)
        problems += doctor_checks_ours(generated, GENERATED_CHECKS)
    problems += ours_reads_lerobot(work / "theirs")
    problems += ours_reads_lerobot(work / "theirs-image", "image")
    for p in problems[:20]:
        print("  MISMATCH", p)
    print(
        "two-way LeRobot check:", "PASSED" if not problems else f"FAILED ({len(problems)} problems)"
    )
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
