"""`daa serve` (a trained run's policy, `daa.deploy.server`) and `daa robot` (a dual UR5e rig
that a served policy drives, `daa.deploy.ur5e`): parse, validate, call."""

from __future__ import annotations

import argparse
import os
import sys

from daa.cliargs import add_horizon_argument, renamed


def register(subparsers: argparse._SubParsersAction) -> None:
    register_serve(subparsers)
    register_robot(subparsers)


def register_serve(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "serve", help="serve a trained policy and its controller to robots over a websocket",
        description="Load a trained run (gaze predictor, policy, the controller's per-episode "
        "state) and serve it: a robot process connects with daa.deploy.client.RemoteController "
        "(or daa eval --agent remote:NAME=URL). The URL's token is new each run unless DAA_SERVE_TOKEN sets "
        "it (a restarted server that robots reconnect to). "
        "Example: daa serve --agent ref=models/reference --port 8000",
    )
    p.add_argument("--agent", required=True, metavar="NAME=RUN[+RUN2...][@GAZE_RUN]",
                   help="the trained run to serve, as for daa eval --agent")
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to serve on (default 127.0.0.1; another serves a network, to "
                   "anyone who has the URL with its token)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default 8000; 0: any free one)")
    p.add_argument("--device", default="cpu", help="torch device of the policy (default cpu)")
    p.add_argument("--threads", type=int, default=0,
                   help="torch CPU threads (0 = torch's default, as daa eval in one process)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from daa.cliargs import is_loopback
    from daa.deploy.server import ServeConfig, serve
    from daa.errors import ConfigError
    from daa.eval.agents import build_agent, parse_agent
    from daa.train.distributed import check_device

    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port must be in 0..65535, got {args.port}")
    if args.threads < 0:
        raise ConfigError(f"--threads must be >= 0, got {args.threads}")
    check_device(args.device, "--device")
    spec = parse_agent(args.agent)
    if spec.kind != "daa":
        raise ConfigError(f"--agent {args.agent!r}: daa serve serves a trained run (NAME=RUN), not "
                          f"an agent of kind {spec.kind}")
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    policy = build_agent(spec, args.device).policy
    if not is_loopback(args.host):
        print(f"daa serve: serving on {args.host}: anyone on that network with the URL (its token) "
              "can drive the policy", file=sys.stderr)

    def announce(url: str) -> None:
        print(f"daa serve: {spec.name} ({spec.run_dir}) at {url}", flush=True)

    token = os.environ.get("DAA_SERVE_TOKEN", "")
    serve(spec.name, policy, ServeConfig(host=args.host, port=args.port, token=token), announce)
    return 0


def register_robot(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "robot", help="run a served policy on a dual UR5e rig (or a dry run of it)",
        description="Drive a dual UR5e + Robotiq rig with the policy daa serve serves at --server, "
        "at 10 Hz, every command limited (workspace, speed, acceleration) and a watchdog that "
        "stops the arms when commands go stale. --dry-run logs the commands instead of sending "
        "them. Not yet run on robot hardware (docs/deploy.md). Example: daa robot --rig "
        "rig.json --server ws://gpu:8000/?token=... --instruction 'grasp the red nut' --dry-run",
    )
    p.add_argument("--rig", required=True, help="the rig's JSON file (docs/deploy.md)")
    renamed(p, "--config", "--rig", "the rig's JSON file; --config names a model config elsewhere")
    p.add_argument("--server", required=True, metavar="URL", help="the policy server (daa serve)")
    p.add_argument("--instruction", required=True, help="the episode's language instruction")
    add_horizon_argument(p, 300, "300")
    p.add_argument("--camera", default=None, help="a /dev/video* device or a video file (default: the rig file's)")
    p.add_argument("--dry-run", action="store_true", help="log the commands (JSON lines) instead of sending them")
    p.add_argument("--log", default="-", help="where a dry run logs its commands (default: standard output)")
    p.set_defaults(func=run_robot)


def run_robot(args: argparse.Namespace) -> int:
    from daa.deploy.client import RemoteController
    from daa.deploy.ur5e import load_rig
    from daa.errors import ConfigError

    if args.horizon < 1:
        raise ConfigError(f"--horizon must be >= 1, got {args.horizon}")
    log = sys.stdout if args.log == "-" else open(args.log, "a")  # noqa: SIM115 (closed below)
    try:
        robot = load_rig(args.rig, args.dry_run, args.camera, log)
        controller = RemoteController(args.server, robot.calibration)
        robot.start_watchdog()
        try:
            infos = controller.drive(robot, args.instruction, args.horizon)
        finally:
            robot.close()
            controller.close()
    finally:
        if log is not sys.stdout:
            log.close()
    print(f"daa robot: {len(infos)} steps, {controller.held} held", file=sys.stderr)
    return 0
