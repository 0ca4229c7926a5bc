"""Agent kind `remote`: a policy served by `daa serve`, evaluated like one in process."""

from __future__ import annotations

from daa.eval.agents import AgentSpec
from daa.eval.experiments import EpisodeSpec


class RemoteAgent:
    """The served policy and its controller, one connection per worker, reset per episode.
    The simulator waits for the policy, so no reply is ever too late (`max_age_s=None`)."""

    recorded_gaze = False

    def __init__(self, spec: AgentSpec, device: str):
        self.url = spec.server
        self.controller = None

    def controller_for(self, calibration, config, episode: EpisodeSpec):
        from daa.deploy.client import RemoteController

        if self.controller is None:
            self.controller = RemoteController(self.url, calibration, config, episode.seed, max_age_s=None)
        self.controller.calibration, self.controller.requested = calibration, config
        self.controller.seed = episode.seed
        return self.controller
