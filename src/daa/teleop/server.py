"""The teleoperation web server: the station behind one page, over a websocket (aiohttp).

One thread owns the simulator (its OpenGL context is bound to the thread that made it),
so every station call runs on a one-thread executor; the event loop only moves messages.
While recording, a control loop steps the station at the dataset's rate (10 Hz) against
a deadline clock (`control_loop`), and every step sends each page one binary frame
message, the left view as soon as it is rendered (`preview`):

    [4 bytes: header length, big-endian][header: JSON status][JPEG of the left image]

The header carries the station's status, the server's wall time when the frame was
taken (`t`, seconds) and the sequence number of the input its step applied
(`input_seq`), from which the page measures frame-to-screen and key-to-motion latency.
Pages send JSON text: `input` (arm velocities, gripper toggles), `gaze` (the pointer),
`control` (start, pause, end, keep, discard, reset) and `view` (both eyes). A malformed
message is answered with `{"type": "error"}` and nothing else changes.

The server binds 127.0.0.1 unless told otherwise and serves only requests that carry
the run's secret token, which the printed URL holds.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import io
import json
import secrets
import signal
import struct
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from aiohttp import WSMsgType, web

from daa.errors import ConfigError, DaaError
from daa.teleop.inputs import InputError, OperatorInput, parse_input
from daa.teleop.station import TeleopStation

STATIC = Path(__file__).with_name("static")
CONTROLS = ("start", "pause", "end", "keep", "discard", "reset")


@dataclass(frozen=True)
class ServerConfig:
    """Where and how the station is served."""

    host: str = "127.0.0.1"
    """Interface to bind; anything but loopback opens the station to a network."""
    port: int = 8765
    """TCP port (0: any free one; the printed URL says which)."""
    jpeg_quality: int = 85
    """Quality of the frames sent to the page (the dataset stores its own video)."""
    token: str = ""
    """The secret every request must carry (empty: a new random one per run)."""
    rephase: bool = True
    """A new motion starts the next step as soon as the simulator is free, and the clock
    re-phases from it (False: a step strictly every control period of wall time, as a
    robot's control loop runs)."""


def encode_jpeg(image: np.ndarray, quality: int) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def frame_message(status: dict, jpeg: bytes) -> bytes:
    """The binary frame message of the module docstring."""
    header = json.dumps(status, separators=(",", ":")).encode()
    return struct.pack(">I", len(header)) + header + jpeg


class TeleopServer:
    """The station, its page and the control loop."""

    def __init__(self, station: TeleopStation, config: ServerConfig, sim: ThreadPoolExecutor):
        self.station, self.config, self.sim = station, config, sim
        """`sim`: the one-thread executor that built the station (and owns its OpenGL)."""
        self.token = config.token or secrets.token_urlsafe(16)
        self.clients: dict[web.WebSocketResponse, bool] = {}  # socket -> shows both eyes
        self.axes = OperatorInput()
        self.toggles: list[str] = []
        self.wake = asyncio.Event()
        self.kick = asyncio.Event()
        self.url = ""

    async def call(self, fn, *args):
        """Run `fn(*args)` on the simulator's thread."""
        return await asyncio.get_running_loop().run_in_executor(self.sim, fn, *args)

    # --- HTTP -----------------------------------------------------------------------------

    def _authorised(self, request: web.Request) -> bool:
        return hmac.compare_digest(request.query.get("token", ""), self.token)

    async def index(self, request: web.Request) -> web.StreamResponse:
        if not self._authorised(request):
            return web.Response(status=403, text="daa teleop: this page needs the URL's token\n")
        return web.FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def websocket(self, request: web.Request) -> web.StreamResponse:
        if not self._authorised(request):
            return web.Response(status=403, text="daa teleop: this socket needs the URL's token\n")
        ws = web.WebSocketResponse(heartbeat=20, max_msg_size=1 << 16)
        await ws.prepare(request)
        self.clients[ws] = False
        try:
            await self.send_frame([ws])
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    await self.handle(ws, msg.data)
                elif msg.type == WSMsgType.BINARY:
                    await ws.send_json({"type": "error", "message": "send JSON text messages"})
        finally:
            self.clients.pop(ws, None)
        return ws

    # --- messages -------------------------------------------------------------------------

    async def handle(self, ws: web.WebSocketResponse, text: str) -> None:
        try:
            message = json.loads(text)
            if not isinstance(message, dict):
                raise InputError(f"a message must be a JSON object, got {text[:60]!r}")
            kind = message.get("type")
            if kind == "input":
                before, self.axes = self.axes, parse_input(message)
                self.toggles += list(self.axes.toggle)
                if self.config.rephase and self.axes.arms != before.arms and any(
                        any(a.move) or any(a.rotate) for a in self.axes.arms.values()):
                    self.kick.set()  # a new motion: the next step need not wait for the clock
            elif kind == "gaze":
                self.station.gaze.update(message)
            elif kind == "view":
                self.clients[ws] = bool(message.get("both", False))
                await self.send_frame([ws])
            elif kind == "control":
                action = message.get("action")
                if action not in CONTROLS:
                    raise InputError(f"control action must be one of {', '.join(CONTROLS)}, got {action!r}")
                await self.call(getattr(self.station, action))
                self.wake.set()
                await self.send_frame()
            else:
                raise InputError(f"unknown message type {kind!r}: input, gaze, view or control")
        except (ValueError, InputError) as e:  # json's errors are ValueErrors
            await ws.send_json({"type": "error", "message": str(e)})
        except DaaError as e:  # e.g. the dataset could not be written: the episode stays
            self.station.message = f"error: {e}"
            await ws.send_json({"type": "error", "message": str(e)})
            await self.send_frame()

    def _take_input(self) -> OperatorInput:
        a = self.axes
        toggles, self.toggles = tuple(self.toggles), []
        return OperatorInput(a.arms, toggles, a.fine, a.device, a.seq)

    # --- frames ---------------------------------------------------------------------------

    def _render(self, both: set[bool]) -> tuple[dict, dict[bool, bytes]]:
        status = {**self.station.status(), "t": time.time()}
        images = {b: encode_jpeg(self.station.images(b), self.config.jpeg_quality) for b in both}
        return status, images

    async def send_frame(self, clients=None) -> None:
        """The current frame to `clients` (default: every page)."""
        clients = list(self.clients) if clients is None else clients
        if not clients:
            return
        status, images = await self.call(self._render, {self.clients.get(c, False) for c in clients})
        for c in clients:
            both = self.clients.get(c, False)
            with contextlib.suppress(ConnectionError, RuntimeError):  # a page that just left
                await c.send_bytes(frame_message({**status, "both": both}, images[both]))

    def preview(self, status: dict, left: np.ndarray) -> None:
        """The station's mid-step hook (simulator thread): the left view to the pages that
        show only it, before the right eye is rendered."""
        if all(self.clients.values()):  # no page to show it to: no JPEG to encode
            return
        message = frame_message({**status, "t": time.time(), "both": False},
                                encode_jpeg(left, self.config.jpeg_quality))
        asyncio.run_coroutine_threadsafe(self._send_preview(message), self.loop)

    async def _send_preview(self, message: bytes) -> None:
        for c in [c for c, both in self.clients.items() if not both]:
            with contextlib.suppress(ConnectionError, RuntimeError):
                await c.send_bytes(message)

    async def control_loop(self) -> None:
        """Step while recording, at the dataset's rate on a deadline clock; wait otherwise.

        A new motion (a key or stick leaving rest, or changing) starts the next step as soon
        as the simulator is free and the clock re-phases from it: the operator's command
        waits for the simulator, not for the clock. Each step still advances the simulation
        by one control period, so the recording is the same 10 Hz data; only the wall time
        between two steps shortens, once per new motion."""
        loop = asyncio.get_running_loop()
        self.loop = loop
        self.station.on_preview = self.preview
        period = 1.0 / self.station.schema.fps
        deadline = loop.time()
        while True:
            if self.station.phase != "recording":
                self.wake.clear()
                await self.wake.wait()
                deadline = loop.time()
                continue
            before = (self.station.seed, self.station.phase)
            self.kick.clear()
            try:
                await self.call(self.station.step, self._take_input())
            except Exception as e:  # noqa: BLE001 - e.g. an impossible pose: the operator decides
                self.station.message = f"error: {type(e).__name__}: {e}"
                await self.call(self.station.end)
            if (self.station.seed, self.station.phase) != before:
                await self.send_frame()  # a new episode, or the end of this one
            else:  # the left view went out mid-step (`preview`); both eyes need the right
                await self.send_frame([c for c, both in self.clients.items() if both])
            deadline += period
            delay = deadline - loop.time()
            if delay < -period:  # fell behind (a slow step): catch up without a burst
                deadline, delay = loop.time(), 0.0
            if delay > 0:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self.kick.wait(), delay)
            if self.kick.is_set():  # a new motion since the step began: step now, re-phased
                deadline = loop.time()

    # --- running --------------------------------------------------------------------------

    def app(self) -> web.Application:
        app = web.Application()
        app.router.add_get("/", self.index)
        app.router.add_get("/ws", self.websocket)
        app.router.add_static("/static", STATIC)
        return app

    async def run(self, ready=None) -> None:
        """Serve until cancelled; `ready(url)` is called once the socket is bound."""
        runner = web.AppRunner(self.app(), access_log=None)
        await runner.setup()
        site = web.TCPSite(runner, self.config.host, self.config.port)
        try:
            await site.start()
        except OSError as e:
            await runner.cleanup()
            await self.call(self.station.close)
            raise ConfigError(f"cannot serve on {self.config.host}:{self.config.port}: "
                              f"{e.strerror or e}") from e
        host, port = runner.addresses[0][:2]
        shown = f"[{host}]" if ":" in host else host
        self.url = f"http://{shown}:{port}/?token={self.token}"
        loop_task = asyncio.create_task(self.control_loop())
        try:
            if ready is not None:
                ready(self.url)
            await asyncio.Event().wait()
        finally:
            loop_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await loop_task
            for ws in list(self.clients):
                await ws.close()
            await runner.cleanup()
            await self.call(self.station.close)
            self.sim.shutdown()


def serve(station_factory, config: ServerConfig, announce=None) -> None:
    """Build the station on the simulator thread and serve it until Ctrl-C."""

    async def main():
        loop = asyncio.get_running_loop()
        task = asyncio.current_task()
        loop.add_signal_handler(signal.SIGTERM, task.cancel)  # closes as Ctrl-C does
        sim = ThreadPoolExecutor(max_workers=1, thread_name_prefix="daa-sim")
        station = await loop.run_in_executor(sim, station_factory)
        server = TeleopServer(station, config, sim)
        await server.run(announce or (lambda url: print(url, file=sys.stdout, flush=True)))

    with contextlib.suppress(KeyboardInterrupt, asyncio.CancelledError):
        asyncio.run(main())
