"""`daa generate`: parse, validate, call `daa.sim.generate.generate`."""

from __future__ import annotations

import argparse
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("generate", help="write simulated expert demonstrations to a dataset")
    p.add_argument("--out", required=True, help="dataset directory (created, or resumed if it exists)")
    p.add_argument("--tasks", nargs="+", default=["grasp"], help="task groups (daa.sim.TASKS; default grasp)")
    p.add_argument("--episodes", type=int, default=10, help="successful episodes per task (default 10)")
    p.add_argument("--workers", type=int, default=None,
                   help="simulation workers: processes here, or Ray workers with --ray (default 1; "
                        "with --ray, one per CPU of the cluster)")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="simulate on a Ray cluster (pip install 'daa[ray]'): the one at ADDRESS, "
                        "else ray.init()'s (RAY_ADDRESS, or a new one on this machine); each worker "
                        "writes a shard under OUT/shards, merged into OUT at the end. Every node "
                        "must see OUT at the same path")
    p.add_argument("--variations", nargs="*", default=None, metavar="KEY=V1,V2",
                   help="allowed variations, e.g. lighting=easy,medium background=green object_set=train "
                        "clutter=none,some table_height=low,standard,high (default: every lighting, "
                        "tablecloths green/yellow/complex, training objects, no clutter, the standard table)")
    p.add_argument("--seed", type=int, default=0, help="base seed; episode seeds derive from it")
    p.add_argument("--height", type=int, default=None,
                   help="image height per eye (default 360, or the resumed dataset's)")
    p.add_argument("--width", type=int, default=None,
                   help="image width per eye (default 640, or the resumed dataset's)")
    p.add_argument("--no-depth", action="store_const", const=False, default=None, dest="depth",
                   help="do not store the left depth (default: stored, or as the resumed dataset)")
    p.add_argument("--image-kind", choices=("video", "image"), default=None,
                   help="mp4 video or PNG images (default video, or the resumed dataset's)")
    p.add_argument("--noise", type=float, default=0.0, metavar="METRES",
                   help="DART-style command noise: std of a drifting offset added to the executed "
                   "command (the clean one is recorded); default 0")
    p.add_argument("--local-noise", type=float, default=0.0, metavar="METRES",
                   help="the same noise's std in local (precise-interaction) frames, where it "
                   "otherwise decays; default 0")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--kp", type=float, default=None, metavar="KP",
                   help="stiffness of the arms' operational-space controller (default: the "
                   "simulator's, or the resumed dataset's); recorded in each episode")
    p.add_argument("--antialias", action=argparse.BooleanOptionalAction, default=None,
                   help="render with MuJoCo's 4x multisampling (default: the simulator's, or as the "
                   "resumed dataset was); recorded in each episode, and evaluation renders the same")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from daa.outdir import prepare_out_dir
    from daa.sim.generate import generate

    prepare_out_dir(args.out, "--out")
    summary = generate(
        args.out, args.tasks, args.episodes, ray_address=args.ray,
        workers=args.workers if args.workers is not None or args.ray is not None else 1,
        variations=args.variations,
        seed=args.seed, height=args.height, width=args.width, depth=args.depth,
        image_kind=args.image_kind, noise=args.noise, local_noise=args.local_noise, controller_kp=args.kp,
        antialias=args.antialias, progress=not args.no_progress,
        command=" ".join(["daa", *sys.argv[1:]]),
    )
    print(summary.table())
    for line in summary.errors[:20]:
        print(f"error: {line}")
    if len(summary.errors) > 20:
        print(f"... and {len(summary.errors) - 20} more errors")
    short = [t for t, s in summary.tasks.items() if s.existing + s.kept < args.episodes]
    if short:
        print(f"incomplete: {', '.join(short)} (expert failures or errors; re-run to retry)")
        return 1
    from daa.logs import Done

    stats = summary.tasks.values()
    kept, tried, before = (sum(getattr(s, k) for s in stats) for k in ("kept", "attempted", "existing"))
    return Done(str(args.out), f"{kept} episodes kept of {tried} simulated ({before} there before)")
