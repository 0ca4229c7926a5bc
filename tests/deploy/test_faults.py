"""Faults between the robot and the policy server: either side killed mid-episode crashes
neither; a reply older than two control periods is never executed (the robot holds)."""

import asyncio
import contextlib
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np

from daa.data.schema import DEPTH_LEFT
from daa.deploy.client import PolicyClient, RemoteController
from daa.deploy.protocol import VERSION, pack, unpack

TOKEN = "fault-test-token"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(run, port):
    proc = subprocess.Popen([sys.executable, "-m", "daa.cli", "serve", "--agent", f"tiny={run}",
                             "--port", str(port), "--threads", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "DAA_SERVE_TOKEN": TOKEN})
    line = proc.stdout.readline()
    assert "ws://" in line, proc.stderr.read()[-2000:]
    return proc


def _calibration():
    from daa.sim.camera import StereoRig, calibration

    return calibration(StereoRig(), 64, 36)


def _observation(seed=0):
    rng = np.random.default_rng(seed)
    state = np.r_[-0.3, 0.36, 1.06, 0, 1, 0, 1, 0, 0, 1.0, -0.3, -0.36, 1.06, 0, 1, 0, 1, 0, 0, 1.0]
    return {"observation.images.left": rng.integers(0, 255, (36, 64, 3), dtype=np.uint8),
            "observation.images.right": rng.integers(0, 255, (36, 64, 3), dtype=np.uint8),
            DEPTH_LEFT: np.full((36, 64), 900, np.uint16),
            "observation.state": state.astype(np.float32)}


def test_a_killed_server_makes_the_robot_hold_and_a_restarted_one_serves_it_again(run):
    port = free_port()
    url = f"ws://127.0.0.1:{port}/?token={TOKEN}"
    server = start_server(run, port)
    try:
        robot = RemoteController(url, _calibration(), max_age_s=2.0)  # generous: a loaded CI machine
        robot.reset("grasp the cube")
        for t in range(3):
            last = robot.step(_observation(t)).target
        assert robot.held == 0
        server.send_signal(signal.SIGKILL)
        server.wait(10)
        info = robot.step(_observation(3))  # no server: hold the last target, raise nothing
        assert robot.held == 1 and np.array_equal(info.target, last) and not info.replanned
        server = start_server(run, port)
        served = False
        for t in range(20):  # the next steps reconnect and reset the episode on the server
            before = robot.held
            robot.step(_observation(4 + t))
            if robot.held == before:
                served = True
                break
        assert served and robot.client is not None
        robot.close()
    finally:
        server.kill()


def test_a_client_killed_mid_episode_leaves_the_server_serving_others(run, tmp_path):
    port = free_port()
    url = f"ws://127.0.0.1:{port}/?token={TOKEN}"
    server = start_server(run, port)
    try:
        script = textwrap.dedent(f"""
            import sys
            sys.path.insert(0, {os.path.dirname(__file__)!r})
            from test_faults import _calibration, _observation
            from daa.deploy.client import RemoteController
            robot = RemoteController({url!r}, _calibration(), max_age_s=None)
            robot.reset("grasp the cube")
            for t in range(10**6):
                robot.step(_observation(t % 5))
                if t == 2:
                    print("stepping", flush=True)
        """)
        client = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
        assert client.stdout.readline().strip() == "stepping"
        client.send_signal(signal.SIGKILL)
        client.wait(10)
        other = PolicyClient(url)
        other.reset("grasp the cube", _calibration())
        assert other.step(_observation()).target.shape == (20,)
        other.close()
        assert server.poll() is None
    finally:
        server.kill()


def test_a_reply_older_than_two_control_periods_is_never_executed():
    from websockets.asyncio.server import serve

    async def slow(ws):
        async for data in ws:
            message = unpack(data)
            if message["type"] == "reset":
                await ws.send(pack({"type": "ready", "version": VERSION, "agent": "slow", "controller": {}}))
            else:
                await asyncio.sleep(0.35)  # 3.5 control periods
                await ws.send(pack({"type": "step", "id": message["id"], "target": np.ones(20, np.float32),
                                    "gaze": np.zeros(4), "mode": 1, "replanned": True, "latency_s": 0.35,
                                    "p_local": None}))

    ready, state = threading.Event(), {}

    async def main():
        async with serve(slow, "127.0.0.1", 0) as server:
            state["port"] = next(iter(server.sockets)).getsockname()[1]
            state["loop"], state["stop"] = asyncio.get_running_loop(), asyncio.Event()
            ready.set()
            await state["stop"].wait()

    thread = threading.Thread(target=asyncio.run, args=(main(),), daemon=True)
    thread.start()
    assert ready.wait(10)
    try:
        robot = RemoteController(f"ws://127.0.0.1:{state['port']}/", _calibration())  # max age 0.2 s
        robot.reset("x")
        obs = _observation()
        t0 = time.perf_counter()
        info = robot.step(obs)
        assert time.perf_counter() - t0 < 0.3  # it did not wait for the late reply
        assert robot.held == 1 and np.array_equal(info.target, obs["observation.state"])
        with contextlib.suppress(Exception):
            robot.close()
    finally:
        state["loop"].call_soon_threadsafe(state["stop"].set)
        thread.join(10)
