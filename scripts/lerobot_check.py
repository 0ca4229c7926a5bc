"""Two-way check against LeRobot 0.6: run with the side env (scripts/lerobot_env.sh).

    .venv-lerobot/bin/python scripts/lerobot_check.py [--workdir DIR]

1. daa writes synthetic datasets (mp4 cameras; PNG cameras + uint16 depth);
   LeRobotDataset(repo_id, root=path) loads them and every frame's state, action, gaze,
   dual-action label, task, images (and depth) are compared.
2. LeRobot writes a dataset with the same features; DaaDataset reads it and compares;
   DatasetWriter appends an episode to it and LeRobot loads the result.
Prints one line per check and exits 1 on any mismatch.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from daa.data.reader import DaaDataset
from daa.data.schema import ACTION, CAMERA_KEYS, DEPTH_LEFT, DUAL_ACTION, GAZE, STATE, Schema
from daa.data.synthetic import make_episode, write_sample_dataset

NUMERIC = (STATE, ACTION, GAZE)
IMAGE_TOL = 12.0  # mean absolute pixel error allowed after lossy video (0..255)


def lerobot_reads_ours(root: Path, image_kind: str, depth: bool = False) -> list[str]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    schema = Schema(image_height=64, image_width=96, image_kind=image_kind, depth=depth)
    write_sample_dataset(root, episodes=3, length=12, schema=schema, seed=1)
    ours = DaaDataset(root)
    theirs = LeRobotDataset("daa/check", root=root, video_backend="pyav")
    problems = []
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
        if depth and not np.array_equal(a[DEPTH_LEFT], b[DEPTH_LEFT].numpy()):
            problems.append(f"frame {i} depth differs")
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
        f"[daa -> lerobot, {image_kind}{' + depth' if depth else ''}] {ours.num_episodes} episodes, {ours.num_frames} frames; "
        f"numeric bit-exact: {not any('differs' in p for p in problems)}; "
        f"image max mean|diff| lerobot vs daa decode: {worst:.3f}"
    )
    return problems


def ours_reads_lerobot(root: Path, image_kind: str = "video") -> list[str]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    schema = Schema(image_height=64, image_width=96, image_kind=image_kind)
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
            ds.add_frame({**frame, "task": task})
        ds.save_episode()
        written.append((frames, task))
    ds.finalize()
    ours = DaaDataset(root)
    problems = []
    worst = 0.0
    for ep, (frames, task) in enumerate(written):
        got = ours.episode(ep)
        if ours.episode_task(ep) != task:
            problems.append(f"episode {ep} task {ours.episode_task(ep)!r} != {task!r}")
        for key in (*NUMERIC, DUAL_ACTION):
            if not np.array_equal(got[key], frames[key], equal_nan=True):
                problems.append(f"episode {ep} {key} differs")
        for key in CAMERA_KEYS:
            err = float(np.abs(got[key].astype(np.float64) - frames[key]).mean())
            worst = max(worst, err)
            if err > (IMAGE_TOL if image_kind == "video" else 0.0):
                problems.append(f"episode {ep} {key}: mean |diff| {err:.2f} > {IMAGE_TOL}")
    print(
        f"[lerobot -> daa, {image_kind}] {ours.num_episodes} episodes, {ours.num_frames} frames, tasks {ours.tasks}; "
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
    print(
        f"[daa appends to lerobot's] lerobot sees {theirs.num_episodes} episodes, {len(theirs)} frames; "
        f"tasks {theirs.meta.tasks.index.tolist()}"
    )
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workdir", type=Path, default=None)
    args = parser.parse_args()
    work = args.workdir or Path(tempfile.mkdtemp(prefix="daa-lerobot-check-"))
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    problems = lerobot_reads_ours(work / "ours-video", "video")
    problems += lerobot_reads_ours(work / "ours-image", "image", depth=True)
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
