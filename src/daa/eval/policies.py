"""Policies the controller can drive: the trained DAA networks, the scripted expert, the oracle.

`DaaPolicy` wraps a training run's gaze predictor, policy predictor, normaliser and
language encoder behind the controller's `Policy` protocol. It builds the network inputs
with the same image functions the training views use (`daa.fovea.resize_frames`,
`crop_squares`), so the model sees at test time what it saw in training.

`ExpertPolicy` puts the simulator's scripted expert behind the same protocol (a plan of
one step: its next action), so the expert's reference row goes through the very same
controller, runner and metrics as the learned policy. Baselines plug in the same way.

`EnsemblePolicy` averages the plans of several runs of one recipe (other seeds); a run
folder lists its members in `ensemble.json` (`load_policy` reads it), as the shipped
reference does.

`OraclePolicy` replays a recorded episode's own training targets (built by
`daa.data.targets.episode_targets`, the reference the training loader is tested against)
and recorded gaze. Run on the episode's seed and variation, it must reproduce the
recording: the guard on the seam between recording, training targets and execution.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from daa.data.schema import IMAGE_LEFT, IMAGE_RIGHT, STATE
from daa.errors import CheckpointError
from daa.eval.controller import PREVIOUS_COMMAND, PREVIOUS_STATE, Plan
from daa.fovea import Fovea, crop_squares, resize_frames


def _chw(images: np.ndarray, device: torch.device) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, H, W) float in [0, 1] on `device`."""
    return torch.from_numpy(np.ascontiguousarray(images)).to(device).permute(0, 3, 1, 2).float() / 255.0


class DaaPolicy:
    """The trained gaze + policy predictors of one run, as a controller `Policy`."""

    name = "daa"

    def __init__(self, cfg, gaze_model, policy_model, normalizer, language, device: str = "cpu",
                 gaze_normalizer=None):
        if policy_model is None:
            raise CheckpointError("the run has no trained policy model; train with `daa train all` "
                                  "or `daa train policy`")
        self.cfg, self.gaze_model, self.policy_model = cfg, gaze_model, policy_model
        self.normalizer, self.language = normalizer, language
        self.gaze_normalizer = normalizer if gaze_normalizer is None else gaze_normalizer
        """The statistics the gaze predictor's state input was trained with (its own run's)."""
        self.device = torch.device(device)
        self.last_prob: np.ndarray | None = None
        """The gaze distribution [rows, cols] of the last step, for drawing."""

    @staticmethod
    def from_run(run_dir: str | Path, device: str = "cpu", gaze_run: str | Path | None = None) -> DaaPolicy:
        """The run's networks; with `gaze_run` (or, for a run without a gaze predictor, the
        run it links to, `daa.train.checkpoint.link_gaze_run`), the gaze predictor of that
        run instead (the two networks never share weights, so each may be trained by its
        own `daa train`)."""
        from dataclasses import replace

        from daa.train.checkpoint import linked_gaze_run, load_models

        cfg, gaze, policy, normalizer, language = load_models(run_dir, device)
        gaze_normalizer = normalizer
        if not gaze_run and gaze is None:
            gaze_run = linked_gaze_run(run_dir)
        if gaze_run:
            gcfg, gaze, _policy, gaze_normalizer, _lang = load_models(gaze_run, device, parts=("gaze",))
            if gaze is None:
                raise CheckpointError(f"{gaze_run}: the run has no trained gaze model")
            if gcfg.language != cfg.language:
                raise CheckpointError(f"{gaze_run}: its language encoder differs from {run_dir}'s "
                                      f"({gcfg.language} vs {cfg.language})")
            cfg = replace(cfg, gaze=gcfg.gaze)
        return DaaPolicy(cfg, gaze, policy, normalizer, language, device, gaze_normalizer)

    @staticmethod
    def policy_of(run_dir: str | Path, device: str = "cpu", like: DaaPolicy | None = None) -> DaaPolicy:
        """The run's policy alone (no gaze predictor read): an ensemble member, sharing the
        language encoder of `like` (the first member) when its own config names the same."""
        from daa.train.checkpoint import load_config, load_models

        shared = like.language if like is not None and load_config(run_dir).language == like.cfg.language else None
        cfg, _gaze, policy, normalizer, language = load_models(run_dir, device, ("policy",), shared)
        if policy is None:
            raise CheckpointError(f"{run_dir}: the run has no trained policy model")
        return DaaPolicy(cfg, None, policy, normalizer, language, device)

    @property
    def fovea(self) -> Fovea:
        """The fovea of the run's training, which the controller crops and derives the
        right gaze with."""
        return self.cfg.fovea

    @property
    def sees_fovea(self) -> bool:
        """False for the No-gaze ablation, which acts on the whole frames (videos then draw
        no fovea inset: the gaze it is shown with only sets the mode)."""
        return self.cfg.policy.vision != "global"

    @property
    def looks(self) -> bool:
        """False for plain RT-1: its network never sees the gaze and, with a new action
        every step, no mode depends on it, so no gaze predictor runs (nor is needed)."""
        p = self.cfg.policy
        return p.vision != "global" or p.dual_action or p.gaze_anchor

    def encode(self, instruction: str) -> Any:
        return self.language.encode([instruction]).to(self.device)

    def require_gaze(self, run: str | Path = "the run") -> None:
        """A CheckpointError unless there is a gaze predictor to look with (if it looks)."""
        if self.gaze_model is None and self.looks:
            raise CheckpointError(f"{run}: the run has no trained gaze model; train with `daa "
                                  "train all` or `daa train gaze`, or look with another run's "
                                  "(daa eval --agent NAME=RUN@GAZE_RUN)")

    @torch.no_grad()
    def gaze(self, obs: dict[str, np.ndarray], lang: Any) -> np.ndarray:
        if not self.looks:
            return np.full(2, np.nan)  # no gaze: the controller's "lost gaze"
        self.require_gaze()
        g = self.cfg.gaze
        small = resize_frames(obs[IMAGE_LEFT][None], g.image_height, g.image_width)
        state = None
        if g.state_input:
            z = self.gaze_normalizer.normalize_state(np.asarray(obs[STATE], np.float32)[None])
            state = torch.from_numpy(z.astype(np.float32)).to(self.device)
        prob, xy = self.gaze_model.predict(_chw(small, self.device), lang, state=state)
        self.last_prob = prob[0].float().cpu().numpy()
        return xy[0].double().cpu().numpy()

    @torch.no_grad()
    def plan(self, obs: dict[str, np.ndarray], gaze: np.ndarray, lang: Any) -> Plan:
        cfg, nrm = self.cfg, self.normalizer
        left, right = obs[IMAGE_LEFT][None], obs[IMAGE_RIGHT][None]
        size = cfg.fovea.size
        g = np.clip(np.nan_to_num(np.asarray(gaze, np.float64), nan=0.5), 0.0, 1.0)
        if cfg.policy.vision == "global":
            fl, fr = resize_frames(left, size, size), resize_frames(right, size, size)
        else:
            side_px = cfg.fovea.side_px(left.shape[2])
            fl = crop_squares(left, g[None, :2], side_px, size)
            fr = crop_squares(right, g[None, 2:], side_px, size)
        state = np.asarray(obs[STATE], np.float32)[None]
        key = PREVIOUS_STATE if cfg.policy.velocity else PREVIOUS_COMMAND
        previous = np.asarray(obs.get(key, obs[STATE]), np.float32)[None]
        z, zp = (torch.from_numpy(nrm.normalize_state(x).astype(np.float32)).to(self.device)
                 for x in (state, previous))
        out = self.policy_model(
            _chw(fl, self.device), _chw(fr, self.device), z,
            torch.from_numpy(g[None].astype(np.float32)).to(self.device), lang, zp,
        )
        local = nrm.unnormalize_delta(out.local[0].float().cpu().numpy().astype(np.float64))
        chunk = None
        if out.local_chunk is not None:
            chunk = nrm.unnormalize_chunk(out.local_chunk[0].float().cpu().numpy().astype(np.float64))
        if out.global_traj is None:
            return Plan(local, local_chunk=chunk)
        from daa.models.policy import global_length

        traj = nrm.unnormalize_state(out.global_traj[0].float().cpu().numpy().astype(np.float64))
        length = int(global_length(out.global_valid_logits.float())[0])
        return Plan(local, traj, length, chunk)


ENSEMBLE_FILE = "ensemble.json"
"""In a run folder: `{"members": [FOLDER, ...]}`, more runs (paths relative to the folder)
whose policies act with the folder's own as one `EnsemblePolicy`."""


def ensemble_members(run_dir: str | Path) -> list[Path]:
    """The extra member runs a run folder's `ensemble.json` names (none without one)."""
    from daa.train.checkpoint import read_json_object

    path = Path(run_dir) / ENSEMBLE_FILE
    if not path.is_file():
        return []
    members = read_json_object(path).get("members")
    if not isinstance(members, list) or not all(isinstance(m, str) and m for m in members):
        raise CheckpointError(f"{path}: 'members' must be a list of run folders")
    return [Path(run_dir) / m for m in members]


def load_policy(run_dir: str | Path, device: str = "cpu", gaze_run: str | Path | None = None,
                ensemble: tuple[str | Path, ...] = ()) -> DaaPolicy | EnsemblePolicy:
    """The run's networks (`DaaPolicy.from_run`) or, with `ensemble` runs given or listed in
    the run's `ensemble.json`, the ensemble of its policy and theirs, looking with its gaze."""
    first = DaaPolicy.from_run(run_dir, device, gaze_run)
    more = list(ensemble) or ensemble_members(run_dir)
    if not more:
        return first
    return EnsemblePolicy([first, *(DaaPolicy.policy_of(run, device, like=first) for run in more)])


class EnsemblePolicy:
    """Policies trained alike (same data and recipe, other seeds), their plans averaged.

    Training draws of one recipe differ by as much as recipe changes do (docs/training.md
    §7): each member's closed-loop errors are partly its own, and the mean of their plans
    keeps what they agree on. The gaze is the first member's (the members look with one
    gaze predictor); every member sees the same fovea.
    """

    name = "daa"

    def __init__(self, members: list[DaaPolicy]):
        if not members:
            raise CheckpointError("an ensemble needs at least one policy")
        first = members[0]
        for m in members[1:]:
            if (m.fovea, m.cfg.policy.vision) != (first.fovea, first.cfg.policy.vision):
                raise CheckpointError("ensemble members must share the fovea, the vergence hold "
                                      "and the vision input of their training")
        self.members = members
        self.shared_backbones = share_backbones([m.policy_model for m in members])

    def __getattr__(self, name: str) -> Any:  # fovea, looks, last_prob, ...: the first's
        if name == "members":
            raise AttributeError(name)
        return getattr(self.members[0], name)

    def encode(self, instruction: str) -> Any:
        return [m.encode(instruction) for m in self.members]

    def gaze(self, obs: dict[str, np.ndarray], lang: Any) -> np.ndarray:
        return self.members[0].gaze(obs, lang[0])

    def plan(self, obs: dict[str, np.ndarray], gaze: np.ndarray, lang: Any) -> Plan:
        plans = [m.plan(obs, gaze, code) for m, code in zip(self.members, lang, strict=True)]
        return average_plans(plans)


class SharedBackbone:
    """The forward of one vision backbone that policies with bitwise-equal backbones (an
    ensemble of one recipe with the frozen ImageNet backbone) all hold: each step every
    member passes it the same crops and language, so it runs once and the others get its
    maps (8 of a member's 12 ms a step on this CPU). It replaces the module's `forward` on
    the instance only, so the members' weights keep their names (`state_dict`, exports)."""

    def __init__(self, backbone: torch.nn.Module):
        self.compute = type(backbone).forward.__get__(backbone)
        self._last: tuple | None = None

    def __call__(self, images: torch.Tensor, cond: torch.Tensor | None = None) -> list[torch.Tensor]:
        last = self._last
        if last is not None and _same(last[0], images) and _same(last[1], cond):
            return last[2]
        maps = self.compute(images, cond)
        self._last = (images, cond, maps)
        return maps


def _same(a: torch.Tensor | None, b: torch.Tensor | None) -> bool:
    from daa.train.checkpoint import same_tensor

    return a is b or (a is not None and b is not None and same_tensor(a, b))


def share_backbones(models: list[torch.nn.Module]) -> int:
    """Give every model whose `backbone` holds the same tensors as the first's that one
    module, its forward run once per input (`SharedBackbone`); returns how many hold it
    (1: none shares). Exact: equal weights on equal inputs give equal maps."""
    from daa.train.checkpoint import same_tensor

    first = getattr(models[0], "backbone", None)
    if first is None:
        return 0
    reference = first.state_dict()

    def equal(backbone) -> bool:
        mine = backbone.state_dict()
        return mine.keys() == reference.keys() and all(same_tensor(mine[k], v) for k, v in reference.items())

    same = [m for m in models[1:] if getattr(m, "backbone", None) is not None
            and (m.backbone is first or equal(m.backbone))]
    if same and not isinstance(first.__dict__.get("forward"), SharedBackbone):
        first.forward = SharedBackbone(first)
    for m in same:
        m.backbone = first
    return 1 + len(same)


def average_plans(plans: list[Plan]) -> Plan:
    """The element-wise mean of plans of one shape; the global length rounded from the mean."""
    def mean(values):
        return None if values[0] is None else np.mean(values, axis=0)

    length = int(round(float(np.mean([p.length for p in plans]))))
    traj = mean([p.trajectory for p in plans])
    return Plan(mean([p.local_delta for p in plans]), traj,
                max(1, length) if traj is not None else 0, mean([p.local_chunk for p in plans]))


class ExpertPolicy:
    """The simulator's scripted expert as a controller `Policy` (the reference row).

    Relies on the controller calling `gaze` exactly once per step: that call advances the
    expert by one step and remembers its action, which `plan` then returns both as a
    one-step trajectory and as the equivalent local delta, so either mode executes it.
    """

    name = "expert"

    def __init__(self, env, rng: np.random.Generator):
        from daa.sim.experts import make_expert

        self.env, self.rng = env, rng
        self.expert = make_expert(env, rng)
        self._action: np.ndarray | None = None

    @property
    def fovea(self) -> Fovea:
        """The fovea of the expert's labels (the simulator's), so the controller's rule agrees."""
        return Fovea(side_frac=self.env.config.fovea_frac)

    def encode(self, instruction: str) -> Any:
        return instruction

    def gaze(self, obs: dict[str, np.ndarray], lang: Any) -> np.ndarray:
        action, gaze, _label = self.expert.act(obs)
        self._action = np.asarray(action, np.float64)
        return np.asarray(gaze, np.float64)[:2]

    def plan(self, obs: dict[str, np.ndarray], gaze: np.ndarray, lang: Any) -> Plan:
        action = self._action
        state = np.asarray(obs[STATE], np.float64)
        return Plan(action - state, action[None], 1)


class ExpertGazePolicy:
    """A policy's actions with the scripted expert's gaze (`ExpertGazeAgent`).

    The expert runs beside the policy on its own schedule, so its gaze follows the phases
    it planned at the reset (where it attends), not the policy's progress."""

    def __init__(self, policy, expert: ExpertPolicy):
        self.policy, self.expert = policy, expert
        self.name = f"{policy.name}-expert-gaze"

    @property
    def fovea(self) -> Fovea:
        return self.policy.fovea

    def encode(self, instruction: str) -> Any:
        return self.policy.encode(instruction)

    def gaze(self, obs: dict[str, np.ndarray], lang: Any) -> np.ndarray:
        return self.expert.gaze(obs, lang)

    def plan(self, obs: dict[str, np.ndarray], gaze: np.ndarray, lang: Any) -> Plan:
        return self.policy.plan(obs, gaze, lang)


class OraclePolicy:
    """A recorded episode's ground-truth targets and gaze as a controller `Policy`.

    Step t (counted by the controller's one `gaze` call per step) answers with the left
    gaze recorded at t and a plan whose local delta and global trajectory are the
    episode's targets at t. Past the recording's end it keeps answering with the last
    frame. `labels` holds the recorded dual-action labels, which the controller's mode
    must match step by step; `given` the stereo gaze the controller handed each plan,
    which must match the training views' (`trained_gaze`). With `chunk` > 1 it also answers the chunked local targets
    a(t+k) - s(t), so the replay goes through the controller's temporal ensemble as a
    chunked policy's actions do.
    """

    name = "oracle"

    def __init__(self, numeric: dict[str, np.ndarray], chunk: int = 1,
                 trained_gaze: np.ndarray | None = None, fovea: Fovea | None = None):
        from daa.data.schema import ACTION, DUAL_ACTION, GAZE
        from daa.data.targets import episode_targets

        self.gazes = np.asarray(numeric[GAZE], np.float64).reshape(-1, 4)
        self.trained_gaze = trained_gaze
        """[T, 4] the stereo gaze the training views give the policy at each frame (the
        controller's, handed to `plan`, must equal it: `given`)."""
        self.fovea = fovea or Fovea()
        self.given: dict[int, np.ndarray] = {}
        self.labels = np.asarray(numeric[DUAL_ACTION]).reshape(-1).astype(np.int64)
        self.targets = episode_targets(numeric[STATE], numeric[ACTION], self.labels, self.gazes,
                                       chunk=chunk)
        self.t = -1

    def encode(self, instruction: str) -> Any:
        self.t = -1
        return instruction

    def gaze(self, obs: dict[str, np.ndarray], lang: Any) -> np.ndarray:
        self.t += 1
        return self.gazes[min(self.t, len(self.gazes) - 1), :2]

    def plan(self, obs: dict[str, np.ndarray], gaze: np.ndarray, lang: Any) -> Plan:
        t = min(self.t, len(self.gazes) - 1)
        self.given.setdefault(self.t, np.asarray(gaze, np.float64).copy())
        traj = self.targets["global"][t].astype(np.float64)
        length = int(self.targets["global_mask"][t].sum())
        chunk = self.targets.get("local_chunk")
        return Plan(self.targets["local"][t].astype(np.float64), traj, length,
                    None if chunk is None else chunk[t].astype(np.float64))
