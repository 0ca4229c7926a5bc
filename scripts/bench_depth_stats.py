"""Writer cost with depth: per-pixel depth statistics (before 2026-12-17) vs over the whole map.

    python scripts/bench_depth_stats.py per-pixel 40; python scripts/bench_depth_stats.py whole 40
"""
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from daa.data.schema import EpisodeMeta, Schema
from daa.data.synthetic import make_episode, sample_calibration
from daa.data.writer import DatasetWriter


def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 // 2**20

schema = Schema(image_height=180, image_width=320, depth=True)
eps = [make_episode(schema, 52, np.random.default_rng(i), texture=40) for i in range(4)]
form = sys.argv[1]
root = Path(tempfile.mkdtemp()) / form
r0 = rss()
t0 = time.perf_counter()
with DatasetWriter(root, schema, sample_calibration(schema)) as w:
    if form == "per-pixel":
        w._whole_stats = set()
    for i in range(int(sys.argv[2])):
        w.write_episode(eps[i % 4], "task", EpisodeMeta(task_group="grasp", seed=i))
    dt = time.perf_counter() - t0
    grow = rss() - r0
meta = sum(p.stat().st_size for p in (root / "meta").rglob("*") if p.is_file()) / 2**20
shutil.rmtree(root.parent)
print(f"{form}: {int(sys.argv[2])} episodes of 52 frames 180x320 + depth: {dt / int(sys.argv[2]):.2f} s/episode, "
      f"writer RSS +{grow} MB, meta {meta:.1f} MB")
