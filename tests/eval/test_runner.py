import types

import numpy as np
import pytest

from daa.data.schema import IMAGE_LEFT, IMAGE_RIGHT, STATE, CameraIntrinsics, StereoCalibration
from daa.errors import ConfigError, SimError, UnknownNameError
from daa.eval.controller import Plan
from daa.eval.experiments import EVAL_SEED_BASE, check_disjoint, episode_specs
from daa.eval.runner import AgentSpec, RunnerConfig, jobs_of, run_episode

W, H = 64, 36
EYE = tuple(tuple(float(v) for v in row) for row in np.eye(4))
CAL = StereoCalibration(*(CameraIntrinsics(50.0, 50.0, W / 2, H / 2, W, H),) * 2, 0.063, EYE, EYE)


class FakeEnv:
    """Succeeds once the left arm's x passes 0.05; the scene comes from the seed."""

    def __init__(self, fail_at=None):
        self.unwrapped = self
        self.calibration = CAL
        self.instruction = "push the cube"
        self.task_group = types.SimpleNamespace(name="grasp")
        self.state = None
        self.fail_at = fail_at
        self.t = 0

    def _obs(self):
        img = np.full((H, W, 3), 100, np.uint8)
        return {IMAGE_LEFT: img, IMAGE_RIGHT: img, STATE: self.state.astype(np.float32)}

    def reset(self, seed, options=None):
        self.state = np.tile([0.0, 0.0, 1.0, 1, 0, 0, 0, 1, 0, 0.5], 2)
        self.state[10] = 3.0  # right arm out of view
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        if self.fail_at is not None and self.t == self.fail_at:
            raise SimError("arm out of reach")
        self.state = np.asarray(action, np.float64)
        done = self.success()
        return self._obs(), float(done), done, self.t >= 50, {}

    def success(self):
        return bool(self.state[0] > 0.05)

    def holding(self):
        return False

    def project(self, p):
        p = np.asarray(p, float)
        xy = np.stack([p[..., 0] / p[..., 2] * 50 / W + 0.5, p[..., 1] / p[..., 2] * 50 / H + 0.5], -1)
        return xy, xy


class Pusher:
    """Looks away (global mode): a 4-step trajectory moving x by 0.02 per step."""

    def encode(self, instruction):
        return instruction

    def gaze(self, obs, lang):
        return np.array([0.05, 0.05])

    def plan(self, obs, gaze, lang):
        s = np.asarray(obs[STATE], np.float64)
        traj = np.repeat(s[None], 4, 0)
        traj[:, 0] += 0.02 * np.arange(1, 5)
        return Plan(np.zeros(20), traj, 4)


class PusherAgent:
    """An agent of the registry's shape whose every episode's policy is a Pusher."""

    recorded_gaze = False

    def policy_for(self, env, episode):
        return Pusher()


SPEC = episode_specs(["grasp"], 1)[0]


def test_run_episode_counts_steps_modes_replans_and_success(tmp_path):
    r = run_episode(FakeEnv(), AgentSpec("daa", "daa", run_dir="x"), SPEC, PusherAgent(), RunnerConfig())
    assert r.success and r.steps == 3 and r.local_steps == 0 and r.replans == 1
    assert r.latency_s > 0 and r.instruction == "push the cube" and r.task_group == "grasp"


def test_run_episode_writes_an_overlay_video(tmp_path):
    path = tmp_path / "v.mp4"
    run_episode(FakeEnv(), AgentSpec("daa", "daa", run_dir="x"), SPEC, PusherAgent(), RunnerConfig(), path)
    assert path.stat().st_size > 0 and path.with_suffix(".png").is_file()


def test_a_crashing_episode_is_a_failure_with_its_error_kept():
    r = run_episode(FakeEnv(fail_at=2), AgentSpec("daa", "daa", run_dir="x"), SPEC, PusherAgent(), RunnerConfig())
    assert not r.success and "arm out of reach" in r.extra["error"]


def test_experiments_expand_to_variations_on_shared_evaluation_seeds():
    specs = episode_specs(["grasp", "place"], 3, ["lighting", "background"])
    assert len(specs) == 2 * 3 * (3 + 4)
    assert {s.variation.lighting for s in specs if s.experiment == "lighting"} == {"easy", "medium", "difficult"}
    assert {s.variation.background for s in specs if s.experiment == "background"} == {"green", "yellow", "complex", "gray"}
    assert {s.seed for s in specs} == {EVAL_SEED_BASE, EVAL_SEED_BASE + 1, EVAL_SEED_BASE + 2}


def test_unknown_experiment_is_named():
    with pytest.raises(UnknownNameError, match="weather"):
        episode_specs(["grasp"], 1, ["weather"])


def test_evaluation_seeds_used_for_training_are_refused():
    specs = episode_specs(["grasp"], 2, seed_base=10)
    with pytest.raises(ConfigError, match="11"):
        check_disjoint(specs, {0, 1, 11})
    check_disjoint(specs, {0, 1, 2})


def test_jobs_interleave_agents_and_record_every_episode_unless_videos_are_off():
    agents = [AgentSpec("daa", "daa", run_dir="r"), AgentSpec("expert", "expert")]
    jobs = jobs_of(agents, episode_specs(["grasp"], 3), videos_per_task=1)
    assert [j[0].name for j in jobs] == ["daa", "expert"] * 3
    assert all(j[2] for j in jobs) and len({j[2] for j in jobs}) == 6
    assert not any(j[2] for j in jobs_of(agents, episode_specs(["grasp"], 3), videos_per_task=0))


def test_the_kept_videos_show_a_success_and_a_failure_where_both_exist(tmp_path):
    from daa.eval.metrics import EpisodeResult
    from daa.eval.runner import keep_videos

    def result(seed, success, task="grasp"):
        video = f"videos/daa/{task}-{seed}.mp4"
        for suffix in (".mp4", ".png"):
            (tmp_path / video).with_suffix(suffix).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / video).with_suffix(suffix).write_bytes(b"x")
        return EpisodeResult(agent="daa", task=task, task_group=task, seed=seed, success=success,
                             steps=1, video=video)

    rs = [result(1, False), result(2, False), result(3, True), result(4, True),
          result(5, False, "place"), result(6, False, "place")]
    keep_videos(rs, tmp_path, per_task=2)
    assert [r.seed for r in rs if r.video] == [1, 3, 5, 6]  # grasp: its first failure and success
    assert sorted(p.name for p in (tmp_path / "videos/daa").iterdir()) == [
        "grasp-1.mp4", "grasp-1.png", "grasp-3.mp4", "grasp-3.png",
        "place-5.mp4", "place-5.png", "place-6.mp4", "place-6.png"]
    keep_videos(rs, tmp_path, per_task=1)
    assert [r.seed for r in rs if r.video] == [3, 5]  # a success first


def test_agent_spec_needs_a_run_for_the_trained_policy():
    with pytest.raises(ConfigError, match="run folder"):
        AgentSpec("daa", "daa")


def test_each_task_gets_one_and_a_half_times_its_longest_demonstration():
    from daa.eval.experiments import task_horizons

    horizons = task_horizons({"grasp": [30, 39, 35], "place": [66, 60]})
    assert horizons == {"grasp": 59, "place": 99}
    specs = episode_specs(["grasp", "place"], 2, horizons=horizons)
    assert {(s.task, s.max_steps) for s in specs} == {("grasp", 59), ("place", 99)}
    assert episode_specs(["bottle"], 1, horizons=horizons)[0].max_steps == 0  # the runner's default


def test_agents_are_built_by_kind_and_named_on_the_command_line():
    from daa.eval.agents import AGENT_KINDS, ExpertAgent, build_agent, parse_agent

    assert set(AGENT_KINDS) >= {"daa", "expert", "oracle"}
    assert isinstance(build_agent(AgentSpec("expert", "expert")), ExpertAgent)
    assert parse_agent("small=runs/small") == AgentSpec("small", "daa", run_dir="runs/small")
    assert parse_agent("ref=models/ref@runs/gaze") == AgentSpec("ref", "daa", run_dir="models/ref",
                                                                gaze_run="runs/gaze")
    assert parse_agent("ens=runs/a+runs/b@runs/g") == AgentSpec("ens", "daa", run_dir="runs/a",
                                                                gaze_run="runs/g", ensemble=("runs/b",))
    assert parse_agent("expert") == AgentSpec("expert", "expert")
    assert parse_agent("oracle", "data/sim") == AgentSpec("oracle", "oracle", data_dir="data/sim")
    assert parse_agent("expert-gaze:eg=runs/a@runs/g") == AgentSpec("eg", "expert-gaze", run_dir="runs/a",
                                                                    gaze_run="runs/g")
    assert parse_agent("remote:daa=ws://h:1/?token=t") == AgentSpec("daa", "remote", server="ws://h:1/?token=t")
    for bad in ("small", "=runs/x", "small=", "expert=runs/x", "small=runs/x@", "small=@runs/g",
                "ens=runs/a+", "ens=+runs/b", "oracle:o=x", "remote:r="):
        with pytest.raises(ConfigError, match="--agent"):
            parse_agent(bad)
    with pytest.raises(ConfigError, match="unknown agent kind 'rt9'"):
        AgentSpec("x", "rt9")


def test_expert_gaze_policy_looks_where_the_expert_looks_and_acts_as_the_policy():
    from daa.eval.policies import ExpertGazePolicy

    class Learned:
        name = "daa"

        def encode(self, instruction):
            return f"lang:{instruction}"

        def gaze(self, obs, lang):
            raise AssertionError("the learned gaze must not be asked")

        def plan(self, obs, gaze, lang):
            return Plan(np.full(20, gaze[0]))

    class Expert:
        def gaze(self, obs, lang):
            return np.array([0.25, 0.75])

    p = ExpertGazePolicy(Learned(), Expert())
    lang = p.encode("grasp")
    gaze = p.gaze({}, lang)
    assert lang == "lang:grasp" and gaze.tolist() == [0.25, 0.75] and p.name == "daa-expert-gaze"
    assert p.plan({}, np.array([0.25, 0.75, 0.2, 0.75]), lang).local_delta[0] == 0.25
    with pytest.raises(ConfigError, match="needs a training run"):
        AgentSpec("x", "expert-gaze")


def test_the_oracle_replays_chunks_of_at_least_one_step():
    with pytest.raises(ConfigError, match="local_chunk"):
        AgentSpec("oracle", "oracle", data_dir="d", local_chunk=0)


def test_a_renderer_that_cannot_start_stops_the_evaluation_with_one_error(tmp_path, monkeypatch):
    """No OpenGL context is no episode's outcome: `evaluate` raises it (the CLI prints one
    line) instead of recording every episode, the expert's too, as a failure."""
    import mujoco

    from daa.errors import RenderError
    from daa.eval.experiments import EpisodeSpec
    from daa.eval.runner import evaluate

    def no_gl(*args, **kwargs):
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr(mujoco, "MjrContext", no_gl)
    with pytest.raises(RenderError, match="gladLoadGL error"):
        evaluate([AgentSpec("expert", "expert")], [EpisodeSpec("grasp", 1)],
                 RunnerConfig(height=36, width=64, videos_per_task=0), tmp_path, progress=False)


def test_an_unreadable_run_config_is_one_error_before_any_worker_starts(tmp_path):
    import json

    from daa.eval.runner import evaluate

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"train": {"no_such_field": 1}}))
    with pytest.raises(ConfigError, match="unknown config key train.no_such_field"):
        evaluate([AgentSpec("daa", "daa", str(run))], [], RunnerConfig(workers=2), tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_worker_that_cannot_start_ends_the_evaluation_with_its_reason(tmp_path):
    from daa.config import preset
    from daa.errors import DaaError
    from daa.eval.runner import evaluate

    run = tmp_path / "run"
    run.mkdir()
    preset("tiny").to_json(run / "config.json")  # a config, but no weights
    specs = episode_specs(["grasp"], 2)
    with pytest.raises(DaaError, match="could not start"):
        evaluate([AgentSpec("daa", "daa", str(run))], specs, RunnerConfig(workers=2, height=36, width=64),
                 tmp_path / "out", progress=False)


@pytest.mark.slow
def test_ray_workers_give_the_process_pools_results_on_the_same_seeds(tmp_path, local_ray):
    """The Ray backend starts each worker as a pool worker and feeds it the same jobs."""
    from daa.eval.runner import evaluate

    specs = episode_specs(["grasp"], 2)

    def results(**backend):
        config = RunnerConfig(height=36, width=64, videos_per_task=1, workers=2, **backend)
        out = tmp_path / str(backend)
        rs = evaluate([AgentSpec("expert", "expert")], specs, config, out, progress=False)
        return [{k: v for k, v in r.to_dict().items() if k != "latency_s"} for r in rs], out

    (pool, pool_out), (ray, ray_out) = results(), results(ray_address="")
    assert ray == pool and len(ray) == 2 and any(r["success"] for r in ray)
    assert sorted(p.name for p in (ray_out / "videos").rglob("*.mp4")) == \
        sorted(p.name for p in (pool_out / "videos").rglob("*.mp4"))


def test_a_ray_worker_that_cannot_start_ends_the_evaluation_with_its_reason(tmp_path, local_ray):
    from daa.config import preset
    from daa.errors import DaaError
    from daa.eval.runner import evaluate

    run = tmp_path / "run"
    run.mkdir()
    preset("tiny").to_json(run / "config.json")  # a config, but no weights
    with pytest.raises(DaaError, match="could not start"):
        evaluate([AgentSpec("daa", "daa", str(run))], episode_specs(["grasp"], 2),
                 RunnerConfig(workers=2, height=36, width=64, ray_address=""), tmp_path / "out", progress=False)
    import time

    deadline = time.monotonic() + 60  # ray.kill returns before the worker is gone
    while local_ray.available_resources().get("CPU", 0) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert local_ray.available_resources().get("CPU", 0) == 2  # its workers are gone
