"""The served policy acts as the in-process one; the server admits only its token and
answers a malformed message with an error while it goes on serving everyone."""

from contextlib import contextmanager

import numpy as np
import pytest

from daa.data.schema import DEPTH_LEFT
from daa.deploy.client import PolicyClient, RemoteController, ServerError
from daa.deploy.protocol import pack, unpack

STATE = np.r_[-0.3, 0.36, 1.06, 0, 1, 0, 1, 0, 0, 1.0, -0.3, -0.36, 1.06, 0, 1, 0, 1, 0, 0, 1.0].astype(np.float32)


def calibration():
    from daa.sim.camera import StereoRig
    from daa.sim.camera import calibration as make

    return make(StereoRig(), 64, 36)


def observation(seed=0):
    rng = np.random.default_rng(seed)
    return {"observation.images.left": rng.integers(0, 255, (36, 64, 3), dtype=np.uint8),
            "observation.images.right": rng.integers(0, 255, (36, 64, 3), dtype=np.uint8),
            DEPTH_LEFT: np.full((36, 64), 900, np.uint16), "observation.state": STATE}


@contextmanager
def served(run):
    """`daa serve`'s server for `run`, in a thread of this process."""
    from daa.deploy.server import serving_in_thread
    from daa.eval.agents import AgentSpec, build_agent

    with serving_in_thread("tiny", build_agent(AgentSpec("tiny", "daa", str(run)), "cpu").policy) as server:
        yield server


def test_the_token_is_required(run):
    with served(run) as server:
        bad = server.url.split("?")[0] + "?token=wrong"
        with pytest.raises(ServerError, match="cannot connect"):
            PolicyClient(bad)
        PolicyClient(server.url).close()


def test_a_malformed_message_gets_an_error_and_every_client_is_still_served(run):
    from websockets.sync.client import connect

    with served(run) as server:
        good = PolicyClient(server.url)
        good.reset("grasp the red nut with the right gripper", calibration(), seed=1)
        with connect(server.url) as raw:  # a client that speaks nonsense
            for data in (b"garbage", pack({"type": "fly"}), pack({"type": "step", "obs": {}}),
                         pack({"type": "reset", "instruction": 3}),
                         pack({"type": "reset", "instruction": "x", "calibration": {"left": 1}})):
                raw.send(data)
                reply = unpack(raw.recv(timeout=10))
                assert reply["type"] == "error" and reply["message"], data
            raw.send(pack({"type": "reset", "instruction": "x", "calibration": calibration().to_dict(),
                           "controller": {"warp": 9}}))
            assert unpack(raw.recv(timeout=10))["type"] == "error"
        info = good.step(observation())  # the other connection was never disturbed
        assert info.target.shape == (20,) and np.all(np.isfinite(info.target))
        good.close()


def test_the_remote_controller_acts_as_the_in_process_one_step_by_step(run):
    from daa.eval.agents import AgentSpec, build_agent
    from daa.eval.controller import DualActionController

    policy = build_agent(AgentSpec("tiny", "daa", str(run)), "cpu").policy
    import torch

    torch.manual_seed(5)
    local = DualActionController(policy, calibration())
    local.reset("grasp the cube")
    with served(run) as server:
        remote = RemoteController(server.url, calibration(), seed=5, max_age_s=None)
        remote.reset("grasp the cube")
        for t in range(6):
            a, b = local.step(observation(t)), remote.step(observation(t))
            assert np.array_equal(a.target, b.target) and np.array_equal(a.gaze, b.gaze, equal_nan=True)
            assert (a.mode, a.replanned) == (b.mode, b.replanned)
        remote.close()


def test_daa_eval_on_a_server_gives_the_in_process_outcomes(run, tmp_path):
    from daa.eval.agents import AgentSpec
    from daa.eval.experiments import episode_specs
    from daa.eval.runner import RunnerConfig, evaluate

    specs = episode_specs(["grasp"], 2, ["default"], 2**31, {"grasp": 25})
    config = RunnerConfig(height=36, width=64, videos_per_task=0)
    local = evaluate([AgentSpec("daa", "daa", str(run))], specs, config, tmp_path / "local", progress=False)
    with served(run) as server:
        remote = evaluate([AgentSpec("daa", "remote", server=server.url)], specs, config, tmp_path / "remote",
                          progress=False)
    assert len(local) == len(remote) == 2
    for a, b in zip(local, remote, strict=True):
        assert (a.seed, a.success, a.steps, a.replans, a.extra["modes"]) == \
               (b.seed, b.success, b.steps, b.replans, b.extra["modes"])
        assert a.extra.get("gaze0") == b.extra.get("gaze0")
    assert "token" not in (tmp_path / "remote" / "results.json").read_text()
