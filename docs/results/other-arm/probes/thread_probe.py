"""Roll a run out on one thread seed and print, every few steps, what the success test
measures: the ring's height above the table, where the rod's axis crosses the ring's
plane (mm from its centre; success needs < 15), the rod's bottom against the ring's lower
face (success needs < 0) and the rod's tilt. NEWEST=1 acts on the newest local chunk alone
(no temporal ensembling). usage: thread_probe.py RUN GAZE_RUN SEED"""
import os
import sys

import numpy as np
import torch

from daa.eval.controller import ControllerConfig, DualActionController
from daa.eval.policies import DaaPolicy
from daa.sim import make
from daa.sim.tasks.thread import RING_HALF, ROD_HALF

torch.set_num_threads(1)
if os.environ.get("NEWEST"):  # act on the newest chunk only (no temporal ensembling)
    from daa.eval import controller as _c
    def _newest(self, step):
        found = self.pending.pop(step)
        for old in [s for s in self.pending if s < step]:
            del self.pending[old]
        return found[-1]
    _c.TemporalEnsemble.target = _newest
run, gaze_run, seed = sys.argv[1], sys.argv[2], int(sys.argv[3])
policy = DaaPolicy.from_run(run, gaze_run=gaze_run)
env = make("thread", height=180, width=320, max_steps=10**6, controller_kp=2500.0)
obs, _ = env.reset(seed=seed, options={"object_set": "train", "lighting": "easy", "background": "green"})
u = env.unwrapped
ctrl = DualActionController(policy, u.calibration, ControllerConfig().trained_with(policy))
ctrl.reset(u.instruction)
scene = u.scene
best, entry, raised = (1e9, None), None, False
for t in range(147):
    info = ctrl.step(obs)
    obs, *_ = env.step(info.target)
    ring, Rr = scene.body_pose("ring")
    rod, Rd = scene.body_pose("rod")
    n, axis = Rr[:, 2], Rd[:, 2]
    s = float(np.dot(ring - rod, n)) / max(float(np.dot(axis, n)), 1e-6)
    cross = rod + s * axis - ring
    lateral = 1000 * np.linalg.norm(cross - np.dot(cross, n) * n)
    below = 1000 * (float(np.dot(rod - axis * ROD_HALF - ring, n)) + RING_HALF)
    tilt = np.degrees(np.arccos(min(1.0, abs(float(axis[2])))))
    height = 1000 * (ring[2] - scene.table_top)
    if below < 60:
        best = min(best, (lateral, t))
    raised = raised or (height > 50 and below > 2 * RING_HALF * 1000)
    if raised and entry is None and below < 2 * RING_HALF * 1000:  # the rod's bottom passes the ring's top face
        entry = (lateral, t)
    if t % 4 == 0 or t == 146:
        print(f"t={t:3d} mode {info.mode} ring height {height:5.0f} mm  crossing {lateral:5.1f} mm  "
              f"rod bottom {below:6.1f} mm over the ring's lower face  tilt {tilt:4.1f} deg  "
              f"success {u.task_group.success(scene)}")
    if u.task_group.success(scene):
        print(f"success at t={t}")
        break
print("entry (the rod's bottom first down past the ring's top face, ring raised): "
      + (f"crossing {entry[0]:.1f} mm at t={entry[1]}" if entry else "never"))
print(f"nearest crossing with the rod's bottom within 6 cm above the ring's lower face: {best[0]:.1f} mm at t={best[1]}")
