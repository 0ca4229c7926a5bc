"""`daa bench dataset`: write speed and random-access read speed, beside LeRobot's reader.

Writes a synthetic dataset of 360x640 stereo episodes (textured, so the codecs have work),
then times random frame reads: (a) state/action only, (b) state/action plus
one camera, (c) plus both cameras; H.264 with `tune=fastdecode` (daa's default), plain H.264, and AV1
(SVT-AV1 preset 12, crf 30, LeRobot's settings). Where `.venv-lerobot` exists, LeRobot 0.6 reads the same
H.264 dataset in a subprocess: (a) via its `hf_dataset` rows, (c) via `__getitem__`, which
decodes every camera. Not a test: numbers depend on the machine; see docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from daa.data.reader import DaaDataset
from daa.data.schema import ACTION, IMAGE_LEFT, STATE, EpisodeMeta, Schema
from daa.data.synthetic import make_episode
from daa.data.video import VideoCodec
from daa.data.writer import DatasetWriter

REPO = Path(__file__).resolve().parents[3]
LEROBOT_PYTHON = REPO / ".venv-lerobot" / "bin" / "python"

LEROBOT_SCRIPT = """
import json, sys, time
import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.video_utils import decode_video_frames
root, idx, repeats = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3])
key = "observation.images.left"
ds = LeRobotDataset("bench/daa", root=root, video_backend="pyav")
hf = ds.hf_dataset.with_format(None).select_columns(["observation.state", "action", "episode_index", "timestamp"])
eps = ds.meta.episodes
def state_action():
    for i in idx:
        row = hf[i]; np.asarray(row["observation.state"]); np.asarray(row["action"])
def one_camera():  # LeRobot's own decode call, one camera, as DatasetReader._query_videos does
    for i in idx:
        row = hf[i]; np.asarray(row["observation.state"]); np.asarray(row["action"])
        ep = row["episode_index"]
        ts = eps[ep][f"videos/{key}/from_timestamp"] + row["timestamp"]
        decode_video_frames(root + "/" + str(ds.meta.get_video_file_path(ep, key)), [ts], 1e-4, "pyav")
def both_cameras():
    for i in idx[: max(1, len(idx) // 2)]:
        ds[i]
out = {}
for name, fn, n in (("state_action_fps", state_action, len(idx)), ("one_camera_fps", one_camera, len(idx)),
                    ("two_cameras_fps", both_cameras, max(1, len(idx) // 2))):
    best = 0.0
    for _ in range(repeats):
        t = time.perf_counter(); fn(); best = max(best, n / (time.perf_counter() - t))
    out[name] = best
print(json.dumps(out))
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=6, help="episodes in the bench dataset")
    parser.add_argument("--length", type=int, default=60, help="frames per episode")
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--reads", type=int, default=200, help="random frame reads per measurement")
    parser.add_argument(
        "--repeats", type=int, default=3, help="read measurements kept at their best"
    )
    parser.add_argument("--no-av1", action="store_true", help="skip the AV1 comparison")
    parser.add_argument("--no-lerobot", action="store_true", help="skip LeRobot's reader")
    parser.add_argument(
        "--workdir", type=Path, default=None, help="where to write (default: a temp dir)"
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")


def _write(root: Path, schema: Schema, codec: VideoCodec, episodes: list[dict]) -> float:
    """Write the episodes; return frames per second (validation, encoding, fsync, meta)."""
    shutil.rmtree(root, ignore_errors=True)
    t = time.perf_counter()
    with DatasetWriter(root, schema, codec=codec) as w:
        for i, frames in enumerate(tqdm(episodes, desc=f"write {root.name}", leave=False)):
            w.write_episode(frames, f"bench task {i % 3}", EpisodeMeta(task_group="grasp", seed=i))
    return sum(len(f[STATE]) for f in episodes) / (time.perf_counter() - t)


def _reads(ds: DaaDataset, idx: list[int], cameras: tuple[str, ...]) -> float:
    """Random frame reads per second on an opened (metadata-warm) dataset."""
    t = time.perf_counter()
    for i in idx:
        f = ds.frame(i, cameras=cameras)
        _ = f[STATE], f[ACTION]
    return len(idx) / (time.perf_counter() - t)


def _sequential(ds: DaaDataset) -> float:
    t = time.perf_counter()
    n = sum(len(ds.episode(e, cameras=(IMAGE_LEFT,))[IMAGE_LEFT]) for e in range(ds.num_episodes))
    return n / (time.perf_counter() - t)


def _open_warm(root: Path) -> DaaDataset:
    """Open with every episode's numeric columns loaded, as LeRobot loads its table up front."""
    ds = DaaDataset(root, cache_episodes=10**6)
    for ep in range(ds.num_episodes):
        ds.numeric(ep)
    return ds


def _lerobot(root: Path, idx: list[int], repeats: int) -> dict | None:
    proc = subprocess.run(
        [str(LEROBOT_PYTHON), "-c", LEROBOT_SCRIPT, str(root), json.dumps(idx), str(repeats)],
        capture_output=True,
        text=True,
        timeout=1800,
    )
    if proc.returncode != 0:
        print("lerobot reader failed:", proc.stderr.strip().splitlines()[-1:])
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1's banner to errors only
    schema = Schema(image_height=args.height, image_width=args.width)
    work = args.workdir or Path(tempfile.mkdtemp(prefix="daa-bench-dataset-"))
    work.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    episodes = [
        make_episode(schema, args.length, rng, texture=30)
        for _ in tqdm(range(args.episodes), desc="synthesise", leave=False)
    ]
    total = args.episodes * args.length
    idx = np.random.default_rng(1).integers(0, total, args.reads).tolist()
    codecs = {"h264-fastdecode": VideoCodec()}
    if not args.no_av1:
        codecs["h264"] = VideoCodec(tune="")
        codecs["av1"] = VideoCodec(name="libsvtav1", crf=30, preset="12")  # LeRobot's defaults
    results: dict = {
        "frames": total,
        "image": f"{args.width}x{args.height}",
        "reads": args.reads,
        "repeats": args.repeats,
        "codecs": {label: {} for label in codecs},
    }
    for label, codec in codecs.items():
        root = work / label
        r = results["codecs"][label]
        r["write_fps"] = _write(root, schema, codec, episodes)
        r["video_bytes_per_frame"] = (
            sum(p.stat().st_size for p in (root / "videos").rglob("*.mp4")) / total / 2
        )
    half = idx[: max(1, args.reads // 2)]
    measures = {
        "read_state_action_fps": lambda ds: _reads(ds, idx, ()),
        "read_one_camera_fps": lambda ds: _reads(ds, idx, (IMAGE_LEFT,)),
        "read_two_cameras_fps": lambda ds: _reads(ds, half, schema.camera_keys),
        "sequential_one_camera_fps": _sequential,
    }
    # Interleave codecs and repeat, keeping the best: the machine is shared.
    for _ in tqdm(range(args.repeats), desc="read repeats", leave=False):
        for label in codecs:
            with _open_warm(work / label) as ds:
                for name, measure in measures.items():
                    r = results["codecs"][label]
                    r[name] = max(r.get(name, 0.0), measure(ds))
    if not args.no_lerobot and LEROBOT_PYTHON.exists():
        results["lerobot"] = _lerobot(work / "h264-fastdecode", idx, args.repeats)
    _print(results)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    if args.workdir is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0


def _print(results: dict) -> None:
    print(
        f"dataset bench: {results['frames']} frames of 2 x {results['image']}, {results['reads']} random reads, "
        f"best of {results['repeats']}"
    )
    print(f"{'':34}" + "".join(f"{name:>14}" for name in results["codecs"]))
    keys = [
        "write_fps",
        "read_state_action_fps",
        "read_one_camera_fps",
        "read_two_cameras_fps",
        "sequential_one_camera_fps",
        "video_bytes_per_frame",
    ]
    for key in keys:
        print(f"{key:34}" + "".join(f"{r[key]:>14.1f}" for r in results["codecs"].values()))
    lr = results.get("lerobot")
    if lr:
        ours = results["codecs"]["h264-fastdecode"]
        print("lerobot 0.6 reader on the same h264-fastdecode dataset (pyav backend):")
        for name, theirs in (
            ("read_state_action_fps", "state_action_fps"),
            ("read_one_camera_fps", "one_camera_fps"),
            ("read_two_cameras_fps", "two_cameras_fps"),
        ):
            print(f"  {name:32}{lr[theirs]:>14.1f}   daa/lerobot = {ours[name] / lr[theirs]:.2f}x")
