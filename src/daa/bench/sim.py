"""`daa bench sim`: simulator steps per second, daa's renderer against robosuite's stock one
(and, for gym-aloha's tasks, daa's interface to them against gym-aloha's own `AlohaEnv`).

Both run the same scene (the grasp task's, same seed; `--tasks` adds daa rows for others) with both eyes at the same size plus
the left depth, in the same process, one after the other:
- daa: decimated visual meshes, one render pass per eye (depth read from the left colour
  pass), no shadows or reflections, 4 ms physics step.
- stock: robosuite's camera observables (a colour pass per eye plus a separate depth pass),
  original meshes, robosuite's 2 ms physics step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=20, help="timed steps per configuration")
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--no-stock", action="store_true", help="skip the stock robosuite run")
    parser.add_argument("--tasks", nargs="+", default=["grasp"], metavar="TASK",
                        help="scenes daa's renderer runs (the stock run is grasp's)")
    parser.add_argument("--no-antialias", action="store_true",
                        help="also run each daa scene without MuJoCo's 4x multisampling (SimConfig.antialias)")


def _wiggle(state: np.ndarray, k: int) -> np.ndarray:
    a = state.copy()
    a[0] += 0.03 * np.sin(k / 3)
    a[12] += 0.03 * np.cos(k / 3)
    return a


def bench_daa(steps: int, height: int, width: int, task: str = "grasp", antialias: bool = True) -> dict:
    import daa.sim

    env = daa.sim.make(task, height=height, width=width, depth=True, antialias=antialias)
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    start = obs["observation.state"]
    physics = render = 0.0
    env.step(start)  # warm-up
    for k in range(steps):
        t0 = time.perf_counter()
        u._apply(_wiggle(start, k))
        t1 = time.perf_counter()
        u._observe()
        t2 = time.perf_counter()
        physics += t1 - t0
        render += t2 - t1
    faces = int(u.scene.mj_model.mesh_facenum.sum())
    env.close()
    total = physics + render
    return {"name": f"daa {task}" + ("" if antialias else " no-aa"), "steps_per_s": steps / total, "physics_ms": 1e3 * physics / steps,
            "render_ms": 1e3 * render / steps, "mesh_faces": faces}


def bench_stock(steps: int, height: int, width: int) -> dict:
    from daa.sim.camera import LEFT_CAMERA, RIGHT_CAMERA, StereoRig
    from daa.sim.scene import TabletopScene
    from daa.sim.tasks import get_task
    from daa.sim.variations import Variation

    task = get_task("grasp")
    spec = task.sample(np.random.default_rng(0), Variation())
    cams = {"camera_names": [LEFT_CAMERA, RIGHT_CAMERA], "camera_heights": height, "camera_widths": width,
            "camera_depths": [True, False]}
    scene = TabletopScene(task, spec, StereoRig(), mesh_faces=0, kp=700.0, timestep=0.002, stock_cameras=cams)
    scene.reset()
    hold = np.zeros(14)
    for arm, robot in (("left", 1), ("right", 0)):
        import robosuite.utils.transform_utils as T

        p, R = scene.eef_pose(arm)
        hold[7 * robot : 7 * robot + 6] = np.concatenate([p, T.quat2axisangle(T.mat2quat(R))])
    scene.step(hold)
    t0 = time.perf_counter()
    for k in range(steps):
        a = hold.copy()
        a[0] += 0.03 * np.sin(k / 3)
        obs, *_ = scene.step(a)
    total = time.perf_counter() - t0
    assert f"{LEFT_CAMERA}_depth" in obs and obs[f"{RIGHT_CAMERA}_image"].shape == (height, width, 3)
    faces = int(scene.sim.model._model.mesh_facenum.sum())
    scene.close()
    return {"name": "robosuite stock", "steps_per_s": steps / total, "physics_ms": float("nan"),
            "render_ms": float("nan"), "mesh_faces": faces}


def bench_gym_aloha(steps: int, task: str) -> dict:
    """gym-aloha's own `AlohaEnv` on `task`, timed per 0.1 s of simulated time as daa's step:
    five of its 50 Hz steps, each rendering its three 480x640 cameras (`top`, `angle`,
    `front_close`), as it does for every observation."""
    import gym_aloha  # noqa: F401  (registers its ids)
    import gymnasium as gym
    from gym_aloha.constants import START_ARM_POSE

    from daa.sim.aloha.scene import CONTROL_SUBSTEPS
    from daa.sim.tasks import get_task

    env = gym.make(get_task(task).gym_id).unwrapped
    env.reset(seed=0)
    pose = np.asarray(START_ARM_POSE)
    hold = np.concatenate([pose[:6], [0.1], pose[8:14], [0.1]])
    env.step(hold)
    t0 = time.perf_counter()
    for k in range(steps):
        a = hold.copy()
        a[0] += 0.05 * np.sin(k / 3)
        for _ in range(CONTROL_SUBSTEPS):
            env.step(a)
    total = time.perf_counter() - t0
    env.close()
    return {"name": f"gym-aloha {task[6:]}", "steps_per_s": steps / total, "physics_ms": float("nan"),
            "render_ms": float("nan"), "mesh_faces": 0}


def run(args: argparse.Namespace) -> int:
    from daa.errors import UnknownNameError
    from daa.sim import TASKS

    for task in args.tasks:
        if task not in TASKS:
            raise UnknownNameError("task", task, TASKS)
    rows = [bench_daa(args.steps, args.height, args.width, task, antialias)
            for task in args.tasks for antialias in ((True, False) if args.no_antialias else (True,))]
    aloha = [t for t in args.tasks if t.startswith("aloha-")]
    if not args.no_stock:
        rows += [bench_gym_aloha(args.steps, t) for t in aloha]
        rows.append(bench_stock(args.steps, args.height, args.width))
    print(f"stereo {args.height}x{args.width} + left depth, {args.steps} steps at 10 Hz")
    print(f"{'renderer':<28}{'steps/s':>9}{'physics ms':>12}{'render ms':>11}{'mesh faces':>12}")
    for r in rows:
        print(f"{r['name']:<28}{r['steps_per_s']:>9.2f}{r['physics_ms']:>12.1f}{r['render_ms']:>11.1f}"
              f"{r['mesh_faces']:>12}")
    for name in ("daa grasp", "daa grasp no-aa"):
        ours = [r for r in rows if r["name"] == name]
        if not args.no_stock and ours:
            print(f"speed-up ({name[4:]}): {ours[0]['steps_per_s'] / rows[-1]['steps_per_s']:.2f}x")
    for task in aloha if not args.no_stock else ():
        ours = next(r for r in rows if r["name"] == f"daa {task}")
        theirs = next(r for r in rows if r["name"] == f"gym-aloha {task[6:]}")
        print(f"{task} against gym-aloha's AlohaEnv (same simulated time): "
              f"{ours['steps_per_s'] / theirs['steps_per_s']:.2f}x")
    return 0
