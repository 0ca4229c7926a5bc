"""`daa teleop`: parse, validate, serve the teleoperation station."""

from __future__ import annotations

import argparse
import sys

from daa.cliargs import add_horizon_argument, is_loopback
from daa.errors import ConfigError


def register(subparsers: argparse._SubParsersAction) -> None:
    from daa.teleop.station import ASSISTS

    p = subparsers.add_parser(
        "teleop", help="record human demonstrations with gaze in the browser",
        description="Serve a teleoperation page: drive both arms from the keyboard or a "
        "gamepad while the pointer over the head camera's image is recorded as your gaze; "
        "kept episodes are appended to the dataset --out (created, or resumed). "
        "Example: daa teleop --tasks grasp place --out data/human",
    )
    p.add_argument("--out", required=True, help="dataset directory (created, or appended to)")
    p.add_argument("--tasks", nargs="+", default=["grasp"], metavar="TASK",
                   help="task groups (daa.sim.TASKS); each episode takes the group with the fewest "
                   "episodes so far (default grasp)")
    p.add_argument("--variations", nargs="*", default=None, metavar="KEY=V1,V2",
                   help="allowed variations as for daa generate, e.g. lighting=easy background=green")
    p.add_argument("--seed", type=int, default=0, help="base seed; episode seeds derive from it")
    p.add_argument("--assist", choices=ASSISTS, default="none",
                   help="expert: the scripted expert drives the arms and you only gaze; gaze: you "
                   "drive and the expert's gaze is recorded (default none)")
    add_horizon_argument(p, 900, "900; then the episode ends for review")
    p.add_argument("--height", type=int, default=None,
                   help="image height of a new dataset (default 180; a resumed one keeps its own)")
    p.add_argument("--width", type=int, default=None,
                   help="image width of a new dataset (default 320)")
    p.add_argument("--no-depth", action="store_const", const=False, default=None, dest="depth",
                   help="do not store the left depth (default: stored, or as the resumed dataset)")
    p.add_argument("--kp", type=float, default=None, metavar="KP",
                   help="stiffness of the arms (default: the resumed dataset's, else the simulator's)")
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to serve on (default 127.0.0.1; another opens the station to a "
                   "network, for anyone who has the URL)")
    p.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0: any free one)")
    p.add_argument("--fixed-clock", action="store_true",
                   help="step strictly every 100 ms of wall time, as a robot's control loop does "
                   "(default: a new key or stick motion starts the next step as soon as the "
                   "simulator is free; the recording is the same 10 Hz data either way)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from daa.outdir import prepare_out_dir
    from daa.teleop.server import ServerConfig, serve
    from daa.teleop.station import TeleopConfig, TeleopStation

    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port must be in 0..65535, got {args.port}")
    prepare_out_dir(args.out, "--out")
    config = TeleopConfig(tasks=tuple(args.tasks), variations=args.variations, seed=args.seed,
                          height=args.height, width=args.width, depth=args.depth,
                          controller_kp=args.kp, max_steps=args.horizon, assist=args.assist)
    command = " ".join(["daa", *sys.argv[1:]])
    if not is_loopback(args.host):
        print(f"daa teleop: serving on {args.host}, not only this machine: anyone on that network "
              "who has the URL (its token) can drive the station", file=sys.stderr)

    def announce(url: str) -> None:
        print(f"daa teleop: recording to {args.out}; open {url}", flush=True)
        print("daa teleop: Ctrl-C stops (the episode in progress is not kept)", file=sys.stderr, flush=True)

    serve(lambda: TeleopStation(args.out, config, command=command),
          ServerConfig(host=args.host, port=args.port, rephase=not args.fixed_clock), announce)
    return 0
