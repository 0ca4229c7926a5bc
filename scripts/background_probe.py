"""Where does an unseen tablecloth break a policy? Each stage at the first frame, per cloth.

    python scripts/background_probe.py RUN [--gaze-run GAZE_RUN] [--tasks grasp bottle ...]
        [--seeds 10] [--backgrounds green yellow complex gray] [--seed-base 2147483648]

Resets the simulator to the same held-out seeds under each tablecloth (the same objects,
poses and arms; only the cloth differs) and, at the first frame, measures the three stages
a cloth can break, each against the first cloth given (the training cloth `green`):

- gaze: the run's predicted left gaze against the scripted expert's, in pixels of the
  320-px-wide image, and the share of seeds within the fovea's half side;
- vision: the policy backbone's maps of the fovea crops at the expert's gaze, as the
  relative L2 change from the first cloth's maps of the same crop (what the cloth does to
  the features with the gaze held right);
- plan: the first commanded target and, when the first step is global, the plan's last
  step, each the distance (mm, the arm that moves most) from the first cloth's, once with
  the expert's gaze (the policy alone) and once with the run's own (the whole agent).

A cloth whose gaze error is the training cloths' but whose vision change and plan
distance are not points at the features; a gaze error far above them at the gaze
predictor. Also printed: the mean brightness of the whole frame and of the fovea crop.

With `--along-expert` it measures the gaze predictor over whole episodes instead: the
scripted expert acts (clean), and at every frame the run's gaze is compared with the
expert's, split by the frame's dual-action label (global reaching, local interaction).
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
import torch

from daa.data.schema import ARM_OFFSET, IMAGE_LEFT
from daa.eval.controller import DualActionController
from daa.eval.policies import ExpertGazePolicy, ExpertPolicy, load_policy
from daa.fovea import crop_squares
from daa.sim import make


def _first_step(policy, env, obs) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """(first target [20], the global plan's last step [20] or None, stereo gaze [4])."""
    ctrl = DualActionController(policy, env.calibration)
    ctrl.reset(env.instruction)
    info = ctrl.step(obs)
    end = None if ctrl.trajectory is None else np.asarray(ctrl.trajectory[-1], np.float64)
    return np.asarray(info.target, np.float64), end, np.asarray(info.gaze, np.float64)


def _mm(a: np.ndarray, b: np.ndarray) -> float:
    """Distance (mm) between two 20-D targets, for the arm whose hand moved more."""
    return 1000.0 * max(float(np.linalg.norm(a[o:o + 3] - b[o:o + 3])) for o in ARM_OFFSET.values())


def along_expert(policy, args) -> None:
    """Print, per task and cloth, the gaze predictor's median error (px) and share within
    the fovea over every frame of the clean expert's episodes, global and local frames apart."""
    from daa.data.schema import DUAL_ACTION, GAZE
    from daa.sim.experts import rollout

    side_px = policy.fovea.side_px(args.width)
    errors: dict[tuple[str, str, int], list[float]] = defaultdict(list)
    for task in args.tasks:
        env = make(task, height=args.height, width=args.width, max_steps=10**6)
        for seed in range(args.seed_base, args.seed_base + args.seeds):
            for bg in args.backgrounds:
                frames, _ = rollout(env, seed, options={"background": bg})
                lang = policy.encode(env.unwrapped.instruction)
                for t in range(len(frames[GAZE])):
                    obs = {k: v[t] for k, v in frames.items()}
                    err = (policy.gaze(obs, lang)[:2] - frames[GAZE][t, :2]) * np.array([args.width, args.height])
                    errors[(task, bg, int(frames[DUAL_ACTION][t, 0]))].append(float(np.abs(err).max()))
        env.close()
    print(f"{args.seeds} seeds per task from {args.seed_base}; the expert acting; per frame the larger "
          f"axis error (px of {args.width}); in fovea: within {side_px / 2:.0f} px")
    print("| task | cloth | global: median px | global: in fovea | local: median px | local: in fovea |")
    print("|---|---|---|---|---|---|")
    for bg in args.backgrounds:
        for task in [*args.tasks, "all"]:
            cells = []
            for label in (0, 1):
                e = [x for (t, b, m), v in errors.items() if b == bg and m == label and task in (t, "all") for x in v]
                cells += [f"{np.median(e):.0f}", f"{np.mean(np.array(e) <= side_px / 2):.2f}"] if e else ["-", "-"]
            print(f"| {task} | {bg} | " + " | ".join(cells) + " |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="a training run or policy folder (an ensemble acts as one)")
    p.add_argument("--gaze-run", help="look with this run's gaze predictor instead of RUN's")
    p.add_argument("--tasks", nargs="+", default=["grasp", "bottle", "move-bowl", "pick", "place", "thread"])
    p.add_argument("--backgrounds", nargs="+", default=["green", "yellow", "complex", "gray"])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--seed-base", type=int, default=2**31)
    p.add_argument("--height", type=int, default=180)
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--along-expert", action="store_true",
                   help="the gaze error at every frame of the expert's episodes, not the first stages")
    args = p.parse_args()
    torch.set_num_threads(1)
    policy = load_policy(args.run, gaze_run=args.gaze_run)
    if args.along_expert:
        along_expert(policy, args)
        return
    first = getattr(policy, "members", [policy])[0]
    maps: list[torch.Tensor] = []
    first.policy_model.backbone.register_forward_hook(lambda _m, _i, out: maps.append(out[0].detach()))
    side_px = first.fovea.side_px(args.width)
    rows: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for task in args.tasks:
        env = make(task, height=args.height, width=args.width, max_steps=10**6)
        u = env.unwrapped
        for seed in range(args.seed_base, args.seed_base + args.seeds):
            base: dict[str, object] = {}
            for bg in args.backgrounds:
                obs, _ = env.reset(seed=seed, options={"background": bg})
                r = rows[(task, bg)]
                expert_target, expert_end, expert_gaze = _first_step(
                    ExpertGazePolicy(policy, ExpertPolicy(u, np.random.default_rng(seed))), u, obs)
                features = maps[-1].flatten()
                target, end, gaze = _first_step(policy, u, obs)
                err = (gaze[:2] - expert_gaze[:2]) * np.array([args.width, args.height])
                r["gaze_px"].append(float(np.linalg.norm(err)))
                r["in_fovea"].append(float(np.all(np.abs(err) <= side_px / 2)))
                r["global"].append(float(end is not None))
                left = obs[IMAGE_LEFT]
                crop = crop_squares(left[None], expert_gaze[None, :2], side_px, round(side_px))[0]
                r["frame_brightness"].append(float(left.mean()))
                r["fovea_brightness"].append(float(crop.mean()))
                if not base:
                    base.update(features=features, expert=(expert_target, expert_end), own=(target, end))
                    continue
                r["vision_change"].append(float((features - base["features"]).norm()
                                                / base["features"].norm()))
                for name, (t, e) in (("expert", (expert_target, expert_end)), ("own", (target, end))):
                    bt, be = base[name]
                    r[f"target_mm_{name}"].append(_mm(t, bt))
                    if e is not None and be is not None:
                        r[f"end_mm_{name}"].append(_mm(e, be))
        env.close()
    cols = ["gaze_px", "in_fovea", "global", "vision_change", "target_mm_expert", "end_mm_expert",
            "target_mm_own", "end_mm_own", "frame_brightness", "fovea_brightness"]
    print(f"first cloth: {args.backgrounds[0]}; {args.seeds} seeds per task from {args.seed_base}; "
          "medians (in_fovea, global: shares)")
    print("| task | cloth | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for bg in args.backgrounds:
        for task in [*args.tasks, "all"]:
            got = defaultdict(list)
            for (t, b), r in rows.items():
                if b == bg and task in (t, "all"):
                    for k, v in r.items():
                        got[k] += v
            cells = []
            for c in cols:
                v = got.get(c)
                if not v:
                    cells.append("-")
                elif c in ("in_fovea", "global"):
                    cells.append(f"{np.mean(v):.2f}")
                else:
                    cells.append(f"{np.median(v):.2f}" if c == "vision_change" else f"{np.median(v):.0f}")
            print(f"| {task} | {bg} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
