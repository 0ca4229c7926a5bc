"""The rollout runner: every (agent, episode) of an evaluation in the simulator, in parallel.

`evaluate(agents, specs, config, out_dir)` runs each agent (the trained DAA policy, the
scripted expert, the oracle replaying recorded targets, later baselines) on the same
episodes through the same `DualActionController.drive` loop that drives a real robot, the
simulator behind `RobotInterface` (`daa.sim.robot.SimRobot`), in `workers` processes (spawned, each loading the policy once and
keeping one environment per task), with a progress bar; it returns the
`EpisodeResult`s, writes `results.json` and optionally the rollout videos. With
`RunnerConfig.ray_address` the workers are Ray actors instead, started and fed the same
way (`daa.cluster`), for a cluster's cores. An episode
that crashes counts as a failure, with the error kept in its result (never dropped).

Each result also keeps what the failure analysis (`daa.eval.stages`) compares against the
expert on the same seed: the first step's gaze, the mode of every step, where the end
effectors were when the agent first switched to local action, and whether a gripper ever
held an object.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from daa.data.schema import ARM_OFFSET, ARMS, IMAGE_LEFT, STATE
from daa.errors import ConfigError, DaaError, RenderError
from daa.eval.agents import AgentSpec, build_agent, renders_antialiased
from daa.eval.controller import ControllerConfig, DualActionController, ModeSource
from daa.eval.experiments import EpisodeSpec
from daa.eval.metrics import EpisodeResult, rate_of
from daa.eval.results import save_results
from daa.fovea import end_effector_xy
from daa.sim.config import SimConfig


@dataclass
class RunnerConfig:
    """How episodes are run and recorded."""

    height: int = 360
    """Rendered image height; use the training data's resolution."""
    width: int = 640
    """Rendered image width."""
    controller_kp: float = SimConfig.controller_kp
    """Stiffness of the simulated arms; use the training data's (`TrainingFacts.controller_kp`):
    a policy learns the commands of an arm with the dynamics it was recorded on."""
    antialias: bool = SimConfig.antialias
    """Render with multisampling, for agents that learned from no record of it (the expert,
    a served policy); a trained run and the oracle render as their data was rendered
    (`daa.eval.agents.renders_antialiased`)."""
    max_steps: int = 80
    """Control steps (10 Hz) before an episode counts as failed, where the episode spec
    sets none (`EpisodeSpec.max_steps`, from the task's expert episodes)."""
    workers: int = 1
    """Worker processes (1 = run in this process), or Ray workers with `ray_address`."""
    ray_address: str | None = None
    """Run the workers as Ray actors (`pip install 'daa[ray]'`), each started as a worker
    process is and given the same jobs, so the results are the same: `""` (`daa.cluster.LOCAL`)
    = `ray.init()` (RAY_ADDRESS, else a new Ray on this machine), else a running cluster's
    address; at most as many workers as the cluster has CPUs, videos written to `out_dir`
    at the same path on every node. None = processes on this machine."""
    videos_per_task: int = 2
    """Videos kept per agent, task and experiment (0 = none, -1 = all): every episode is
    recorded, and the first success and the first failure are kept before the other
    episodes, in seed order, fill the rest (`keep_videos`)."""
    video_scale: float = 1.0
    """Size of the video frames relative to the rendered images."""
    device: str = "cpu"
    """Torch device of the policy."""
    torch_threads: int = 0
    """Torch threads per worker (0 = the CPU count shared among workers)."""
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    """Controller settings (the fovea is taken from the trained run when there is one)."""

    def __post_init__(self):
        if self.workers < 1:
            raise ConfigError(f"workers must be >= 1, got {self.workers}")
        if self.max_steps < 1:
            raise ConfigError(f"max_steps must be >= 1, got {self.max_steps}")
        if self.ray_address is not None and not isinstance(self.ray_address, str):
            raise ConfigError(f"ray_address must be an address or \"\" (a local Ray), got {self.ray_address!r}")


# --- one episode ----------------------------------------------------------------------------


def _gaze_mismatch_px(oracle, calibration) -> float:
    """Largest distance (left-image pixels, either eye) between the stereo gaze the
    controller gave the oracle's plans and the one its training views hold (0 when equal)."""
    trained = getattr(oracle, "trained_gaze", None)
    if trained is None or not oracle.given:
        return 0.0
    size = np.array([calibration.left.width, calibration.left.height] * 2, np.float64)
    worst = 0.0
    for t, g in oracle.given.items():
        d = (np.asarray(g) - trained[min(t, len(trained) - 1)]) * size
        worst = max(worst, float(np.nanmax(np.hypot(d[0::2], d[1::2]))))
    return worst


def run_episode(
    env,
    agent: AgentSpec,
    spec: EpisodeSpec,
    actor,
    config: RunnerConfig,
    video_path: Path | None = None,
    mode_source: ModeSource | None = None,
) -> EpisodeResult:
    """One episode of `spec` on `env` (made with the spec's options) by `actor`, the agent
    `build_agent(agent)` built: it gives its policy after the reset (the scripted expert
    plans from the scene it finds)."""
    from daa.eval.draw import draw_overlay, write_video
    from daa.sim.robot import SimRobot

    robot = SimRobot(env)
    robot.reset(spec.seed, spec.sim_options())
    u = env.unwrapped
    remote = getattr(actor, "controller_for", None)
    if remote is not None:  # the controller runs where the policy is served
        if mode_source is not None:
            raise ConfigError("a served policy's controller takes its mode from the fovea rule: no annotator")
        ctrl = policy = remote(robot.calibration, config.controller, spec)
    else:
        policy = actor.policy_for(u, spec)
        ctrl_cfg = config.controller.trained_with(policy)
        if actor.recorded_gaze and ctrl_cfg.fixation_frac:  # a recorded gaze is never held
            ctrl_cfg = replace(ctrl_cfg, fixation_frac=0.0)
        ctrl = DualActionController(policy, robot.calibration, ctrl_cfg, mode_source)
    max_steps = spec.max_steps or config.max_steps
    result = EpisodeResult(
        agent=agent.name, task=spec.task, task_group=u.task_group.name, seed=spec.seed,
        success=False, steps=0, variation=spec.variation, experiment=spec.experiment,
        instruction=robot.instruction,
    )
    result.extra["max_steps"] = max_steps
    frames, modes, held = [], [], False

    def record(obs: dict[str, np.ndarray], info) -> bool:
        """What the results keep of a step, after its target was sent; True ends the episode."""
        nonlocal held
        t = result.steps
        if t == 0 and np.all(np.isfinite(info.gaze[:2])):  # (none from an agent that does not look)
            result.extra["gaze0"] = [float(v) for v in info.gaze[:2]]
        if info.mode and "local_at" not in result.extra:
            result.extra["local_at"] = t
            result.extra["eef_at_local"] = _eef_positions(obs[STATE])
        modes.append(info.mode)
        result.steps += 1
        result.local_steps += info.mode
        result.replans += int(info.replanned)
        result.latency_s += info.latency_s
        if video_path is not None:
            frames.append(draw_overlay(
                obs[IMAGE_LEFT], info.gaze, info.mode, ctrl.config.fovea.side_frac, t, info.replanned,
                end_effector_xy(obs[STATE], robot.calibration)[0], scale=config.video_scale,
                inset=0.4 if getattr(policy, "sees_fovea", True) else 0.0,
            ))
        if robot.error is None:
            held = held or robot.holding()
        return robot.done

    try:
        ctrl.drive(robot, robot.instruction, max_steps, on_step=record)
        if robot.error is not None:  # e.g. the policy drove the arm to an impossible pose
            raise robot.error
        result.success = bool(robot.success())
    except DaaError as e:
        result.extra["error"] = f"{type(e).__name__}: {e}"
    result.extra["modes"] = "".join(str(m) for m in modes)
    result.extra["held"] = held
    labels = getattr(policy, "labels", None)  # the oracle: the recorded dual-action labels
    if labels is not None:
        n = min(len(modes), len(labels))
        result.extra["label_mismatches"] = int(np.sum(np.asarray(modes[:n]) != labels[:n]))
        result.extra["gaze_mismatch_px"] = _gaze_mismatch_px(policy, robot.calibration)
    if video_path is not None and frames:
        obs = robot.observe()
        last = draw_overlay(obs[IMAGE_LEFT], np.full(4, np.nan), ctrl.mode or 0, ctrl.config.fovea.side_frac,
                            result.steps, False, end_effector_xy(obs[STATE], robot.calibration)[0],
                            result.success, config.video_scale)
        frames += [last] * 5  # hold the final frame half a second
        write_video(video_path, frames)
    return result


def _eef_positions(state: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in state[ARM_OFFSET[a] : ARM_OFFSET[a] + 3]] for a in ARMS]


# --- workers ----------------------------------------------------------------------------------


class _Worker:
    """Per-process state: the loaded policies and one environment per task."""

    def __init__(self, agents: list[AgentSpec], config: RunnerConfig, out_dir: str, threads: int):
        import logging

        import torch

        logging.getLogger("robosuite_logs").setLevel(logging.ERROR)  # per-reset warnings drown the bar

        if threads > 0:
            torch.set_num_threads(threads)
        self.config, self.out_dir = config, Path(out_dir)
        self.actors, self.modes, self.antialias = {}, {}, {}
        for a in agents:
            self.actors[a.name] = build_agent(a, config.device)
            self.antialias[a.name] = renders_antialiased(a, config.antialias)
            if a.annotator:
                from daa.annotate.online import AnnotatorModeSource

                self.modes[a.name] = AnnotatorModeSource.from_checkpoint(a.annotator, config.device)
        self.envs: dict[tuple, object] = {}

    def env(self, spec: EpisodeSpec, antialias: bool):
        if spec.task not in self.envs:  # variations are reset options of the same environment
            from daa.sim import make

            self.envs[spec.task] = make(  # episodes are bounded by run_episode, not the env
                spec.task, height=self.config.height, width=self.config.width, max_steps=10**6,
                controller_kp=self.config.controller_kp,
            )
        env = self.envs[spec.task]
        env.unwrapped.render_antialiased(antialias)  # as the agent's data was rendered
        return env

    def run(self, agent: AgentSpec, spec: EpisodeSpec, video: str) -> EpisodeResult:
        try:
            video_path = self.out_dir / video if video else None
            env = self.env(spec, self.antialias[agent.name])
            r = run_episode(env, agent, spec, self.actors[agent.name], self.config,
                            video_path, self.modes.get(agent.name))
            if video_path is not None and video_path.is_file():
                r.video = video
            return r
        except RenderError:  # not this episode's outcome: nothing can run
            raise
        except Exception as e:  # a bug: keep the episode as a failure, with the traceback
            r = EpisodeResult(agent=agent.name, task=spec.task, task_group=spec.task, seed=spec.seed,
                              success=False, steps=0, variation=spec.variation,
                              experiment=spec.experiment)
            r.extra["error"] = f"{type(e).__name__}: {e}"
            r.extra["traceback"] = traceback.format_exc(limit=8)
            return r

    def close(self):
        for env in self.envs.values():
            env.close()
        self.envs.clear()


_WORKER: _Worker | None = None  # only ever set inside a spawned worker process
_WORKER_ERROR: Exception | None = None  # why it could not be set


def _init_worker(agents, config, out_dir, threads):
    # An initializer that raises makes multiprocessing.Pool start the worker again, forever:
    # keep the error and raise it from the first job instead, which ends the evaluation.
    global _WORKER, _WORKER_ERROR
    from daa.sim.camera import one_render_thread_per_worker

    os.environ.setdefault("MUJOCO_GL", "egl")
    one_render_thread_per_worker(config.workers)
    try:
        _WORKER = _Worker(agents, config, out_dir, threads)
    except Exception as e:  # noqa: BLE001 - re-raised by _run_job
        _WORKER_ERROR = e


def _run_job(job):
    if _WORKER_ERROR is not None:  # as a plain message: not every error type unpickles
        e = _WORKER_ERROR
        kind = DaaError if isinstance(e, DaaError) else RuntimeError
        raise kind(f"an evaluation worker could not start: {e}")
    agent, spec, video = job
    return _WORKER.run(agent, spec, video)


class _RayWorker:
    """A Ray actor (its own process) started as a pool worker is, running jobs as one does."""

    def __init__(self, agents, config, out_dir, threads):
        _init_worker(agents, config, out_dir, threads)

    def run(self, job) -> EpisodeResult:
        return _run_job(job)


def _run_on_ray(jobs: list[tuple], agents: list[AgentSpec], config: RunnerConfig, out: Path,
                collect) -> int:
    """Every job on Ray workers, two queued on each (no worker waits for the next), each
    result to `collect` as it comes; returns the number of workers."""
    from daa.cluster import actor_options, first_done, ray_session, worker_count

    with ray_session(config.ray_address) as ray:
        n = min(worker_count(ray, config.workers), max(1, len(jobs)))
        actor = ray.remote(**actor_options())(_RayWorker)
        actors = [actor.remote(agents, config, str(out), config.torch_threads or 1) for _ in range(n)]
        queue, pending = deque(jobs), {}
        try:
            for a in actors * 2:
                if queue:
                    pending[a.run.remote(queue.popleft())] = a
            while pending:
                a, result = first_done(ray, pending)
                collect(result)
                if queue:
                    pending[a.run.remote(queue.popleft())] = a
        finally:  # a caller's Ray session lives on: its CPUs must not stay taken
            for a in actors:
                ray.kill(a)
    return n


# --- the runner ---------------------------------------------------------------------------


def _video_name(agent: AgentSpec, spec: EpisodeSpec) -> str:
    return f"videos/{agent.name}/{spec.experiment}/{spec.task}-{spec.variation.label()}-{spec.seed}.mp4"


def jobs_of(agents: list[AgentSpec], specs: list[EpisodeSpec], videos_per_task: int) -> list[tuple]:
    """(agent, spec, video path or "") for every run, agents interleaved episode by episode;
    every episode is recorded unless `videos_per_task` is 0 (the outcome that decides which
    videos stay is known only at the end)."""
    return [(agent, spec, _video_name(agent, spec) if videos_per_task else "")
            for spec in specs for agent in agents]


def keep_videos(results: list[EpisodeResult], out_dir: Path, per_task: int) -> None:
    """Keep `per_task` videos per agent, experiment and task (all when negative): the first
    success and the first failure where there are both, then the earliest seeds; the other
    videos (and their thumbnails) are deleted and their results lose the `video` link."""
    if per_task < 0:
        return
    groups: dict[tuple, list[EpisodeResult]] = {}
    for r in results:
        if r.video:
            groups.setdefault((r.agent, r.experiment, r.task), []).append(r)
    for rs in groups.values():
        rs.sort(key=lambda r: r.seed)
        firsts = [next((r for r in rs if r.success is outcome), None) for outcome in (True, False)]
        chosen = [r for r in firsts if r is not None][:per_task]
        chosen += [r for r in rs if r not in chosen][:per_task - len(chosen)]
        for r in rs:
            if r not in chosen:
                video = out_dir / r.video
                video.unlink(missing_ok=True)
                video.with_suffix(".png").unlink(missing_ok=True)
                r.video = ""


def acts_from(agent: AgentSpec) -> str:
    """What an agent acts from, for the results' header (a server's URL without its token)."""
    return agent.run_dir or agent.data_dir or agent.server.split("?")[0]


def _horizons(specs: list[EpisodeSpec], default: int) -> dict[str, int] | int:
    """Each task's episode horizon (one number when every task has the default)."""
    per_task = {}
    for s in specs:
        per_task[s.task] = max(per_task.get(s.task, 0), s.max_steps or default)
    return per_task if set(per_task.values()) - {default} else default


def _check_runs(agents: list[AgentSpec]) -> None:
    """Read every agent's run configs here, so that a missing or unreadable one is one
    clear error before any worker starts (a worker's failing start would be retried)."""
    from daa.eval.policies import ensemble_members
    from daa.train.checkpoint import load_config

    for a in agents:
        if a.kind == "lerobot":  # LeRobot's folder, not a daa run
            from daa.eval.lerobot_agent import policy_folder

            policy_folder(a.run_dir)
            continue
        members = a.ensemble or (ensemble_members(a.run_dir) if a.run_dir else ())
        for run in (a.run_dir, a.gaze_run, *members):
            if run:
                load_config(run)


def evaluate(
    agents: list[AgentSpec],
    specs: list[EpisodeSpec],
    config: RunnerConfig,
    out_dir: str | Path,
    meta: dict | None = None,
    progress: bool = True,
) -> list[EpisodeResult]:
    """Run every agent on every episode; write `out_dir/results.json`; return the results."""
    if not agents:
        raise ConfigError("no agents to evaluate")
    names = [a.name for a in agents]
    if len(set(names)) != len(names):
        raise ConfigError(f"agent names must be distinct, got {names}")
    _check_runs(agents)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = jobs_of(agents, specs, config.videos_per_task)
    workers = min(config.workers, len(jobs))
    threads = config.torch_threads or max(1, (os.cpu_count() or 1) // workers)
    results: list[EpisodeResult] = []
    bar = tqdm(total=len(jobs), desc="evaluating", unit="episode", disable=not progress)

    def collect(r: EpisodeResult):
        results.append(r)
        bar.update(1)
        bar.set_postfix({a: f"{rate_of(x for x in results if x.agent == a).successes}/"
                            f"{sum(1 for x in results if x.agent == a)}" for a in names}, refresh=False)

    try:
        if config.ray_address is not None:
            workers = _run_on_ray(jobs, agents, config, out, collect)
        elif workers == 1:
            worker = _Worker(agents, config, str(out), config.torch_threads)
            try:
                for agent, spec, video in jobs:
                    collect(worker.run(agent, spec, video))
            finally:
                worker.close()
        else:
            ctx = mp.get_context("spawn")
            with ctx.Pool(workers, _init_worker, (agents, config, str(out), threads)) as pool:
                for r in pool.imap_unordered(_run_job, jobs):
                    collect(r)
    finally:
        bar.close()
    keep_videos(results, out, config.videos_per_task)
    order = {n: i for i, n in enumerate(names)}
    results.sort(key=lambda r: (order[r.agent], r.experiment, r.task, r.variation, r.seed))
    full_meta = {
        "agents": ", ".join(f"{a.name} ({a.kind}{': ' + where if (where := acts_from(a)) else ''})"
                            for a in agents),
        "episodes": len(specs),
        "seeds": f"{min(s.seed for s in specs)}..{max(s.seed for s in specs)}" if specs else "",
        "image size": f"{config.height}x{config.width}",
        "antialiased images": ", ".join(f"{a.name} {'yes' if renders_antialiased(a, config.antialias) else 'no'}"
                                        for a in agents),
        "max steps": _horizons(specs, config.max_steps),
        "workers": workers,
        **(meta or {}),
    }
    from daa.eval.stages import StageSettings, failure_stages

    stages = failure_stages(results, StageSettings(config.width, config.height, config.controller.fovea.side_frac))
    save_results(out, results, full_meta, stages)
    return results


__all__ = ["AgentSpec", "RunnerConfig", "evaluate", "jobs_of", "keep_videos", "run_episode"]
