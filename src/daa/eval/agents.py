"""Who can act in an evaluation: agent kinds by name, each built lazily in a worker.

An agent is built once per worker process (loading weights, opening a dataset) and gives a
controller `Policy` for each episode after the environment's reset (the scripted expert
plans from the scene it finds); an agent whose controller runs elsewhere (a policy server,
`daa.deploy.agent.RemoteAgent`) gives `controller_for(calibration, controller_config,
episode)` instead. A new baseline is its own module with a class of this shape and one
line in `AGENT_KINDS`:

    class MyAgent:
        recorded_gaze = False            # True: gaze comes from a recording, never held
        def __init__(self, spec: AgentSpec, device: str): ...
        def policy_for(self, env, episode: EpisodeSpec) -> Policy: ...
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

import numpy as np

from daa.errors import ConfigError
from daa.eval.experiments import EpisodeSpec

AGENT_KINDS: dict[str, str] = {
    "daa": "daa.eval.agents:DaaAgent",
    "expert": "daa.eval.agents:ExpertAgent",
    "oracle": "daa.eval.agents:OracleAgent",
    "expert-gaze": "daa.eval.agents:ExpertGazeAgent",
    "remote": "daa.deploy.agent:RemoteAgent",
    "lerobot": "daa.eval.lerobot_agent:LeRobotAgent",
}
"""Agent kind -> "module:Class", imported only where an agent of that kind is built."""

NEEDS = {"daa": "run_dir", "oracle": "data_dir", "expert-gaze": "run_dir", "remote": "server",
         "lerobot": "policy_dir"}
"""What an `AgentSpec` of a kind must name (a training run, a dataset)."""


@dataclass(frozen=True)
class AgentSpec:
    """Who acts, described so a worker process can build it."""

    name: str
    """Row label in the results (`daa`, `expert`, `daa-no-dual`, ...)."""
    kind: str = "daa"
    """A key of `AGENT_KINDS`: `daa` (a trained run), `expert` (the scripted expert),
    `oracle` (replays the recorded episode of each spec's `episode` from `data_dir`),
    `expert-gaze` (a trained run's policy, looking where the scripted expert looks),
    `remote` (the policy and controller `daa serve` serves at `server`) or `lerobot` (a
    policy `lerobot-train` wrote, in `run_dir`; `daa.eval.lerobot_agent`)."""
    run_dir: str = ""
    """Training run folder (kind `daa`), or a LeRobot policy folder (kind `lerobot`)."""
    data_dir: str = ""
    """Dataset whose episodes the oracle replays (kind `oracle`)."""
    annotator: str = ""
    """Annotator checkpoint used as the online mode source; empty = the fovea rule."""
    local_chunk: int = 1
    """Local steps per plan the oracle replays (kind `oracle`): more than 1 sends the
    recording's chunked targets through the controller's temporal ensemble."""
    gaze_run: str = ""
    """Training run whose gaze predictor the run's policy looks with (kinds `daa`); empty =
    the run's own."""
    ensemble: tuple[str, ...] = ()
    """More training runs of the same recipe whose policies are averaged with `run_dir`'s
    (kinds `daa`, `expert-gaze`; `daa.eval.policies.EnsemblePolicy`); empty = those the run's
    `ensemble.json` lists, if any (the shipped reference's)."""

    server: str = ""
    """A policy server's URL with its token (kind `remote`)."""

    def __post_init__(self):
        if self.kind not in AGENT_KINDS:
            raise ConfigError(f"unknown agent kind {self.kind!r}; valid: {', '.join(AGENT_KINDS)}")
        need = NEEDS.get(self.kind)
        if need == "run_dir" and not self.run_dir:
            raise ConfigError(f"agent {self.name!r} needs a training run folder")
        if need == "policy_dir" and not self.run_dir:
            raise ConfigError(f"agent {self.name!r} needs a LeRobot policy folder")
        if need == "data_dir" and not self.data_dir:
            raise ConfigError(f"agent {self.name!r} needs the dataset it replays (daa eval --data DATA)")
        if need == "server" and not self.server.startswith(("ws://", "wss://")):
            raise ConfigError(f"agent {self.name!r} needs a policy server URL ws://HOST:PORT/?token=..., "
                              f"got {self.server!r}")
        if self.ensemble and NEEDS.get(self.kind) != "run_dir":
            raise ConfigError(f"agent {self.name!r}: only trained runs can form an ensemble")
        if self.local_chunk < 1:
            raise ConfigError(f"agent {self.name!r}: local_chunk must be >= 1, got {self.local_chunk}")


def build_agent(spec: AgentSpec, device: str = "cpu"):
    """The agent of `spec`, its kind's module imported now."""
    module, cls = AGENT_KINDS[spec.kind].split(":")
    return getattr(importlib.import_module(module), cls)(spec, device)


def renders_antialiased(spec: AgentSpec, default: bool) -> bool:
    """Whether the simulator renders `spec`'s images with multisampling: as its run's
    training data was rendered (a trained run, the oracle's recordings), else `default`
    (the evaluation's, `RunnerConfig.antialias`). Agents of one evaluation may differ: each
    sees images like those it learned from."""
    from daa.data.facts import run_facts, training_facts

    if spec.kind in ("daa", "expert-gaze"):
        facts = run_facts(spec.run_dir)
        return default if facts is None else facts.rendered_antialiased
    if spec.kind == "oracle":
        return training_facts(spec.data_dir).rendered_antialiased
    return default


AGENT_SYNTAX = ("NAME=RUN[+RUN2...][@GAZE_RUN] (kind daa), expert, oracle, "
                "expert-gaze:NAME=RUN[@GAZE_RUN], lerobot:NAME=FOLDER, remote:NAME=URL")
"""What `--agent` takes, for help texts and errors."""

_SCRIPTED = {"expert": "the scripted expert", "oracle": "the recordings' replay"}


def parse_agent(text: str, data_dir: str = "") -> AgentSpec:
    """One `--agent` of the command line as an AgentSpec: `KIND:NAME=WHAT` (`KIND:` left
    out is `daa:`) or a scripted agent by its kind alone (`expert`; `oracle`, which
    replays `data_dir`'s recordings).

    - `daa:NAME=RUN` a trained run; `RUN@GAZE_RUN` looking with GAZE_RUN's gaze predictor;
      `RUN+RUN2+...` the policies of runs trained alike, averaged (an ensemble);
    - `expert-gaze:NAME=RUN[@GAZE_RUN]` that run's policy looking where the expert looks;
    - `lerobot:NAME=FOLDER` a policy `lerobot-train` wrote;
    - `remote:NAME=URL` the policy and controller `daa serve` serves at URL."""
    if text in _SCRIPTED:
        return AgentSpec(text, text, data_dir=data_dir if text == "oracle" else "")
    head, sep, what = text.partition("=")
    kind, colon, name = head.rpartition(":")
    kind = kind if colon else "daa"
    if kind not in ("daa", "expert-gaze", "lerobot", "remote"):
        raise ConfigError(f"--agent {text!r}: unknown agent kind {kind!r}; --agent takes {AGENT_SYNTAX}")
    if not sep or not name or not what:
        raise ConfigError(f"--agent {text!r}: expected {AGENT_SYNTAX}, e.g. --agent small=runs/small")
    if name in _SCRIPTED:
        raise ConfigError(f"--agent {text!r}: {name!r} names {_SCRIPTED[name]}; pick another name")
    if kind == "lerobot":
        return AgentSpec(name, kind, run_dir=what)
    if kind == "remote":
        return AgentSpec(name, kind, server=what)
    run, at, gaze_run = what.partition("@")
    run, *more = run.split("+")
    if not run or (at and not gaze_run) or not all(more):
        raise ConfigError(f"--agent {text!r}: expected {kind}:NAME=RUN, RUN@GAZE_RUN or RUN+RUN2@GAZE_RUN")
    return AgentSpec(name, kind, run_dir=run, gaze_run=gaze_run, ensemble=tuple(more))


class DaaAgent:
    """A trained DAA run (gaze predictor + policy), loaded once per worker."""

    recorded_gaze = False

    def __init__(self, spec: AgentSpec, device: str):
        from daa.eval.policies import load_policy

        self.policy = load_policy(spec.run_dir, device, spec.gaze_run or None, spec.ensemble)
        self.policy.require_gaze(spec.run_dir)

    def policy_for(self, env, episode: EpisodeSpec):
        import torch

        torch.manual_seed(episode.seed)  # a sampling policy draws the same on the same seed
        return self.policy


class ExpertAgent:
    """The simulator's scripted expert, planned anew from each episode's scene."""

    recorded_gaze = True

    def __init__(self, spec: AgentSpec, device: str):
        pass

    def policy_for(self, env, episode: EpisodeSpec):
        from daa.eval.policies import ExpertPolicy

        return ExpertPolicy(env, np.random.default_rng([episode.seed, 7]))


class OracleAgent:
    """Replays each recorded episode's own training targets (the seam's invariant)."""

    recorded_gaze = True

    def __init__(self, spec: AgentSpec, device: str):
        from daa.data.reader import DaaDataset

        self.dataset, self.chunk = DaaDataset(spec.data_dir), spec.local_chunk

    def policy_for(self, env, episode: EpisodeSpec):
        from daa.eval.policies import OraclePolicy

        if episode.episode < 0:
            raise ConfigError(f"the oracle replays recorded episodes; {episode.task} seed "
                              f"{episode.seed} names none (use daa eval --oracle)")
        from daa.data.schema import GAZE
        from daa.data.views import ViewSettings, policy_gaze

        numeric = self.dataset.numeric(episode.episode)
        views = ViewSettings()  # the controller's defaults (daa.fovea.SIDE_FRAC, vergence hold 0.5)
        trained = policy_gaze(self.dataset, episode.episode, numeric[GAZE], views)
        return OraclePolicy(numeric, self.chunk, trained, views.fovea)


class ExpertGazeAgent:
    """A trained run's policy predictor fed the scripted expert's gaze instead of its own
    gaze predictor's: with the demonstrator's attention given, what is left of a failure
    is the policy's (the gaze predictor's share is the difference to agent `daa`)."""

    recorded_gaze = True

    def __init__(self, spec: AgentSpec, device: str):
        from daa.eval.policies import load_policy

        # the run's gaze predictor is not needed: a run of `daa train policy` alone will do
        self.learned = load_policy(spec.run_dir, device, spec.gaze_run or None, spec.ensemble)
        self.expert = ExpertAgent(spec, device)

    def policy_for(self, env, episode: EpisodeSpec):
        from daa.eval.policies import ExpertGazePolicy

        return ExpertGazePolicy(self.learned, self.expert.policy_for(env, episode))
