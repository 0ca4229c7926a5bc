"""`daa serve`: a trained policy and its dual-action controller behind a websocket.

A robot process (or `daa eval --agent remote:NAME=URL`) connects, sends `reset` with the episode's
instruction and its camera's calibration, then one `step` per control period with the
observation; the server answers each with the controller's `StepInfo` (the absolute
target to send the arms, the gaze, the mode). The controller's per-episode state (the
trajectory being executed, the fixation, the vergence, the ensembled chunks) lives here,
one controller per connection, so the robot side is a thin loop and the GPU machine and
the robot's real-time loop stay apart (as openpi's websocket policy server and LeRobot's
async inference do). websockets + msgpack, as openpi: one persistent connection per robot,
binary frames, no code generation (gRPC's protobufs buy nothing for one message pair).

Inference runs on one worker thread, so pings and other clients are answered meanwhile
and steps of several clients run one at a time. A malformed message gets an `error`
reply and the connection, and every other, goes on. The server binds 127.0.0.1 unless
told otherwise and refuses a connection without the run's token.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import secrets
import signal
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, fields
from http import HTTPStatus
from urllib.parse import parse_qs, urlparse

import numpy as np

from daa.data.schema import STATE, StereoCalibration
from daa.deploy.protocol import VERSION, ProtocolError, pack, unpack
from daa.errors import ConfigError, DaaError


@dataclass(frozen=True)
class ServeConfig:
    """Where the policy is served."""

    host: str = "127.0.0.1"
    """Interface to bind; anything but loopback serves a network."""
    port: int = 8000
    """TCP port (0: any free one; the printed URL says which)."""
    token: str = ""
    """The secret a client's URL must carry (empty: a new random one per run)."""


class PolicyServer:
    """One loaded policy, a controller per connection."""

    def __init__(self, agent_name: str, policy, config: ServeConfig):
        self.name, self.policy, self.config = agent_name, policy, config
        self.token = config.token or secrets.token_urlsafe(16)
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="daa-policy")
        self.url = ""

    def _authorised(self, connection, request):
        query = parse_qs(urlparse(request.path).query)
        if not hmac.compare_digest(query.get("token", [""])[0], self.token):
            return connection.respond(HTTPStatus.FORBIDDEN, "daa serve: this socket needs the URL's token\n")
        return None

    def _reset(self, message: dict):
        import torch

        from daa.config import dataclass_from_dict
        from daa.eval.controller import ControllerConfig, DualActionController

        known = {f.name for f in fields(ControllerConfig)}
        given = message.get("controller") or {}
        if not isinstance(given, dict) or not set(given) <= known:
            raise ProtocolError(f"reset controller must map fields of ControllerConfig ({', '.join(sorted(known))})")
        instruction = message.get("instruction")
        if not isinstance(instruction, str):
            raise ProtocolError("reset needs the episode's `instruction` (a string)")
        try:
            calibration = StereoCalibration.from_dict(message["calibration"])
        except (KeyError, TypeError, ValueError) as e:
            raise ProtocolError(f"reset needs the camera's `calibration`: {e}") from e
        seed = message.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise ProtocolError(f"reset seed must be an integer, got {seed!r}")
        try:
            cfg = dataclass_from_dict(ControllerConfig, given, "reset controller").trained_with(self.policy)
        except ConfigError as e:
            raise ProtocolError(str(e)) from e
        torch.manual_seed(seed)  # a sampling policy draws as in process on the same seed
        controller = DualActionController(self.policy, calibration, cfg)
        controller.reset(instruction)
        return controller

    @staticmethod
    def _step(controller, message: dict) -> dict:
        obs = message.get("obs")
        if not isinstance(obs, dict) or not isinstance(obs.get(STATE), np.ndarray):
            raise ProtocolError(f"step needs `obs` with at least {STATE}")
        info = controller.step(obs)
        return {"type": "step", "id": message.get("id"), "target": info.target,
                "gaze": np.asarray(info.gaze), "mode": int(info.mode), "replanned": bool(info.replanned),
                "latency_s": float(info.latency_s), "p_local": info.p_local}

    async def handler(self, ws) -> None:
        loop = asyncio.get_running_loop()
        controller = None
        async for data in ws:
            try:
                message = unpack(data)
                kind = message["type"]
                if kind == "reset":
                    controller = await loop.run_in_executor(self.pool, self._reset, message)
                    reply = {"type": "ready", "version": VERSION, "agent": self.name,
                             "controller": asdict(controller.config)}
                elif kind == "step":
                    if controller is None:
                        raise ProtocolError("step before reset: send reset first")
                    reply = await loop.run_in_executor(self.pool, self._step, controller, message)
                else:
                    raise ProtocolError(f"unknown message type {kind!r}: reset or step")
            except (DaaError, KeyError, TypeError, ValueError) as e:  # this message's fault
                reply = {"type": "error", "message": f"{type(e).__name__}: {e}"}
            await ws.send(pack(reply))

    async def run(self, ready=None) -> None:
        from websockets.asyncio.server import serve

        try:
            server = await serve(self.handler, self.config.host, self.config.port,
                                 process_request=self._authorised, max_size=64 << 20,
                                 compression=None)
        except OSError as e:
            raise ConfigError(f"cannot serve on {self.config.host}:{self.config.port}: "
                              f"{e.strerror or e}") from e
        host, port = next(iter(server.sockets)).getsockname()[:2]
        shown = f"[{host}]" if ":" in host else host
        self.url = f"ws://{shown}:{port}/?token={self.token}"
        try:
            if ready is not None:
                ready(self.url)
            await server.serve_forever()
        finally:
            server.close()
            self.pool.shutdown(wait=False)


def serve(agent_name: str, policy, config: ServeConfig, announce) -> None:
    """Serve `policy` until Ctrl-C or SIGTERM."""

    async def main():
        task = asyncio.current_task()
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, task.cancel)
        await PolicyServer(agent_name, policy, config).run(announce)

    with contextlib.suppress(KeyboardInterrupt, asyncio.CancelledError):
        asyncio.run(main())


@contextlib.contextmanager
def serving_in_thread(agent_name: str, policy, config: ServeConfig | None = None):
    """A `PolicyServer` for `policy` on a thread of this process (tests, benchmarks); yields
    the server, whose `url` is set."""
    import threading

    server = PolicyServer(agent_name, policy, config or ServeConfig(port=0))
    ready, state = threading.Event(), {}

    async def main():
        state["loop"], state["stop"] = asyncio.get_running_loop(), asyncio.Event()
        task = asyncio.create_task(server.run(lambda url: ready.set()))
        stop = asyncio.create_task(state["stop"].wait())
        await asyncio.wait([task, stop], return_when=asyncio.FIRST_COMPLETED)
        stop.cancel()
        if task.done():  # it could not start (the port, say)
            state["error"] = task.exception()
            return
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task

    thread = threading.Thread(target=asyncio.run, args=(main(),), daemon=True)
    thread.start()
    while not ready.wait(0.1):
        if not thread.is_alive():
            raise ConfigError(f"the policy server did not start: {state.get('error')}")
    try:
        yield server
    finally:
        state["loop"].call_soon_threadsafe(state["stop"].set)
        thread.join(10)

