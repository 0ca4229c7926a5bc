"""Thread, the end of align (the last command before the rod descends): how well does
each input the policy has say where the rod hand must go (its commanded x, y)?
  anchor: the triangulated stereo gaze (gaze_filled), what the anchored pull aims at
  other hand: the ring hand's measured position plus the mean offset over episodes
  own hand: the rod hand's measured position
then, as a check of the triangulation, the same anchor against the closing hand in grasp,
and the right eye's crop centre against the hole in the right image.
usage: anchor_probe.py VIEW_STORE DATASET (VIEW_STORE: the one `daa train` built for it)"""
import json
import sys
from pathlib import Path

import numpy as np

from daa.data.layout import calibration_from_info
from daa.data.schema import ARM_OFFSET, POS
from daa.data.views import ViewStore
from daa.geometry import camera_vector, triangulate_gaze

store = ViewStore(sys.argv[1])
data = Path(sys.argv[2])
cal = calibration_from_info(json.loads((data / "meta/info.json").read_text()), data)
cam, W = camera_vector(cal), np.asarray(cal.world_from_left)
act, st, g = store["action"], store["state"], store["gaze_filled"]
L = slice(ARM_OFFSET["left"] + POS.start, ARM_OFFSET["left"] + POS.stop)
R = slice(ARM_OFFSET["right"] + POS.start, ARM_OFFSET["right"] + POS.stop)


def align_ends():
    """Per thread episode, the frame of the last rod-hand command before the descent."""
    for e in store.info["episodes"]:
        if e["task_group"] == "thread":
            idx = np.arange(e["start"], e["start"] + e["length"])
            z = act[idx, R][:, 2]
            yield idx[np.flatnonzero(z >= z[-1] + 0.05)[-1]]


an, rel, own = [], [], []
for top in align_ends():
    p = np.asarray(triangulate_gaze(g[top].astype(np.float64), cam, W))
    an.append(p[:2] - act[top, R][:2])
    rel.append(act[top, R][:2] - st[top, L][:2])
    own.append(act[top, R][:2] - st[top, R][:2])
an, rel, own = (np.array(x) * 1000 for x in (an, rel, own))
rel_c = rel - rel.mean(0)
for name, x in (("anchor - command", an), ("ring hand + mean offset - command", -rel_c),
                ("rod hand - command", -own)):
    d = np.linalg.norm(x, axis=1)
    print(f"{name:36s} mean {x.mean(0).round(1)} mm, |.| median {np.median(d):.1f} p90 {np.percentile(d, 90):.1f} mm")
print(f"episodes {len(an)}; mean offset command - ring hand {rel.mean(0).round(1)} mm")

# sanity: grasp, the frame the acting gripper's command first closes: anchor - that hand's command
err = []
for e in store.info["episodes"]:
    if e["task_group"] != "grasp":
        continue
    idx = np.arange(e["start"], e["start"] + e["length"])
    for arm, sl in (("left", L), ("right", R)):
        grip = act[idx, ARM_OFFSET[arm] + 9]
        if grip.min() < 0.5:
            t = idx[np.flatnonzero(grip < 0.5)[0]]
            p = np.asarray(triangulate_gaze(g[t].astype(np.float64), cam, W))
            err.append((p - act[t, sl]) * 1000)
err = np.array(err)
print(f"grasp: anchor - closing hand's command mean {err.mean(0).round(1)} mm, |.| median {np.median(np.linalg.norm(err, axis=1)):.1f}")

# the right eye's crop at the end of align: its centre against where the hole is in the right image
left_from_world = np.linalg.inv(W)
fx = cam[0]
wpx = cam[4]
errs, used, true = [], [], []
for t in align_ends():
    hole = np.array([act[t, R][0], act[t, R][1], st[t, L][2]])  # under the rod, at the ring hand's height
    Z = (left_from_world @ np.append(hole, 1.0))[2]
    d_true = fx * cam[6] / Z
    d_used = (g[t, 0] - g[t, 2]) * wpx
    errs.append(d_used - d_true)
    used.append(cam[6] * fx / d_used)
    true.append(Z)
errs = np.array(errs)
print(f"right crop centre off the hole by {np.median(np.abs(errs)):.1f} px median (fovea side {0.2 * wpx:.0f} px); "
      f"fixation depth {np.median(used):.3f} m against the hole's {np.median(true):.3f} m")
