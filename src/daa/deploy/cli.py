"""`daa serve`: parse, validate, serve a trained run's policy (`daa.deploy.server`)."""

from __future__ import annotations

import argparse
import os
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "serve", help="serve a trained policy and its controller to robots over a websocket",
        description="Load a trained run (gaze predictor, policy, the controller's per-episode "
        "state) and serve it: a robot process connects with daa.deploy.client.RemoteController "
        "(or daa eval --server URL). The URL's token is new each run unless DAA_SERVE_TOKEN sets "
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
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    policy = build_agent(spec, args.device).policy
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"daa serve: serving on {args.host}: anyone on that network with the URL (its token) "
              "can drive the policy", file=sys.stderr)

    def announce(url: str) -> None:
        print(f"daa serve: {spec.name} ({spec.run_dir}) at {url}", flush=True)

    token = os.environ.get("DAA_SERVE_TOKEN", "")
    serve(spec.name, policy, ServeConfig(host=args.host, port=args.port, token=token), announce)
    return 0
