"""The server admits only the URL's token, answers a malformed message with an error and
keeps serving, and streams frames whose header says what the station is doing."""

import asyncio
import io
import json
import struct
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest


def parse_frame(data: bytes) -> tuple[dict, np.ndarray]:
    from PIL import Image

    n = struct.unpack(">I", data[:4])[0]
    return json.loads(data[4 : 4 + n]), np.asarray(Image.open(io.BytesIO(data[4 + n :])))


async def session(root, body):
    """Run `body(client, server)` against a station served on a test server."""
    from aiohttp.test_utils import TestClient, TestServer

    from daa.teleop.server import ServerConfig, TeleopServer
    from daa.teleop.station import TeleopConfig, TeleopStation

    sim = ThreadPoolExecutor(max_workers=1)
    loop = asyncio.get_running_loop()
    station = await loop.run_in_executor(
        sim, lambda: TeleopStation(root, TeleopConfig(tasks=("grasp",), height=36, width=64)))
    server = TeleopServer(station, ServerConfig(), sim)
    control = asyncio.create_task(server.control_loop())
    client = TestClient(TestServer(server.app()))
    await client.start_server()
    try:
        await body(client, server)
    finally:
        control.cancel()
        await client.close()
        await loop.run_in_executor(sim, station.close)
        sim.shutdown()


async def next_frame(ws) -> tuple[dict, np.ndarray]:
    while True:
        msg = await asyncio.wait_for(ws.receive(), 30)
        if msg.type.name == "BINARY":
            return parse_frame(msg.data)


def test_requests_without_the_token_are_refused(tmp_path):
    async def body(client, server):
        assert (await client.get("/")).status == 403
        assert (await client.get("/?token=wrong")).status == 403
        assert (await client.get("/ws")).status == 403
        page = await client.get(f"/?token={server.token}")
        assert page.status == 200 and "daa teleop" in await page.text()
        assert (await client.get("/static/teleop.js")).status == 200

    asyncio.run(session(tmp_path / "d", body))


def test_malformed_messages_get_an_error_and_the_station_keeps_serving(tmp_path):
    async def body(client, server):
        ws = await client.ws_connect(f"/ws?token={server.token}")
        header, image = await next_frame(ws)
        assert header["phase"] == "ready" and image.shape == (36, 64, 3)
        for bad in ("not json", "[1, 2]", json.dumps({"type": "teleport"}),
                    json.dumps({"type": "control", "action": "explode"}),
                    json.dumps({"type": "input", "arms": {"left": {"move": [1]}}}),
                    json.dumps({"type": "gaze", "x": "here", "y": 0})):
            await ws.send_str(bad)
            reply = await asyncio.wait_for(ws.receive_json(), 10)
            assert reply["type"] == "error" and reply["message"], bad
        await ws.send_json({"type": "gaze", "x": 0.5, "y": 0.5})
        await ws.send_json({"type": "input", "seq": 4, "arms": {"left": {"move": [1, 0, 0]}}})
        await ws.send_json({"type": "control", "action": "start"})
        steps = []
        while len(steps) < 3:
            header, _ = await next_frame(ws)
            if header["phase"] == "recording" and header["step"] > 0:
                steps.append(header)
        assert [h["step"] for h in steps] == sorted(h["step"] for h in steps)
        assert steps[-1]["input_seq"] == 4 and steps[-1]["gaze"][0] == pytest.approx(0.5)
        await ws.send_json({"type": "view", "both": True})
        while True:
            header, image = await next_frame(ws)
            if header["both"]:
                break
        assert image.shape == (36, 128, 3)
        await ws.close()

    asyncio.run(session(tmp_path / "d", body))
