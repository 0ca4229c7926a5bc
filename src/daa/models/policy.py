"""The policy predictor: foveated vision + arm states + gaze + language -> dual action.

    fovea L/R [B,3,S,S] --FiLM-EfficientNetV2(pooled language)--> [B,C,S/r,S/r] each (r = vision_stride)
        -> 1x1 projection + 2-D sine-cosine position -> visual tokens
    [goal token, visual L, visual R, state L, state R, gaze, language tokens] + type embeddings
        -> Transformer encoder
            goal token  -> MDN head: the episode's goal state as a K-component mixture
        -> Transformer decoder, learned queries (H global steps + K local)
            global queries -> commands a(t..t+H-1) [B,H,20] and per-step validity logits
            local queries  -> deltas a(t+k) - s(t) [B,K,20] (K = `local_chunk`, 1 in the paper)
    (with `vision_goal_weight`) visual tokens alone, pooled -> the goal's rotations [B,12],
        an auxiliary target that only the images can give (an object's yaw)

Gaze anchoring (`gaze_anchor`; on in the tiny and small presets): the stereo gaze triangulates to the world
point p it fixates (`daa.geometry.triangulate_gaze`, with the camera the trainer stores by
`set_camera`); every arm's predicted position in the goal and the global steps is
s + g (p - s) + r, and its local delta g (p - s) + r, each with its own learned gate g in
(0, 1) and residual r; each arm token also gets its offset to p (and, with `other_arm`, to
the other hand). The crop has lost where on the table it was cut; anchored outputs
let "reach what I look at" be learned once instead of once per table position. A lost
gaze (NaN) closes the gates.

Contract with the caller (training normaliser, controller):
- States, goals and trajectories come normalised by the caller's statistics, which the
  policy also holds (`set_state_stats(mean, std)`, saved in its state dict; identity by
  default). Absolute states are predicted as the current state plus a correction, then
  de-normalised, their 6D rotation parts put back on SO(3) by Gram-Schmidt
  (`orthonormalize_state`) and normalised again, so every predicted rotation is valid
  whatever the normaliser does. The local delta is a difference and is not
  orthonormalised; the controller orthonormalises s + delta.
- The global action has no fixed length: the validity logit of each of the H steps says
  whether that step belongs to it (trained by binary cross-entropy against the target's
  mask). The controller executes the leading valid steps (`global_length`).
- Global losses count only global-action frames (dual_action == 0) and their valid steps;
  the local loss counts every frame, so the local head is a usable one-step policy
  anywhere (and the whole policy of the No-dual ablation, `dual_action=False`).
- `vision="global"` is the No-gaze ablation (the paper: "lacks the visual attention
  mechanism, but uses global vision instead of foveated vision"): the caller passes
  resized whole left / right frames (`daa.fovea.resize_global`) in place of the crops,
  and the network has no gaze token and no gaze anchor, so nothing it predicts depends
  on where the gaze is (the controller still asks the gaze predictor for the mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from daa.config import PolicyConfig
from daa.data.schema import ARM_OFFSET, ARM_STATE_DIM, ARMS, GAZE_DIM, POS, ROT6D, STATE_DIM
from daa.geometry import camera_vector, orthonormalize_state, triangulate_gaze
from daa.models.backbones import backbone_from_config
from daa.models.language import LanguageEmbedding
from daa.models.layers import decoder_layer, encoder_layer, sincos_2d
from daa.models.mdn import LOG_STD_MAX, LOG_STD_MIN, mdn_nll

# Token types of the encoder input, in sequence order.
TOKEN_TYPES = ("goal", "vision.left", "vision.right", "state.left", "state.right", "gaze", "language")


def rotation_mask() -> torch.Tensor:
    """[20] bool, True at the 6D rotation entries of the state."""
    mask = torch.zeros(STATE_DIM, dtype=torch.bool)
    for offset in ARM_OFFSET.values():
        mask[offset + ROT6D.start : offset + ROT6D.stop] = True
    return mask


POSITION_INDEX = torch.tensor([ARM_OFFSET[a] + i for a in ARMS for i in range(POS.start, POS.stop)])
"""[6] state entries of the two arms' positions (left x, y, z, right x, y, z)."""


@dataclass
class MixtureParams:
    """A diagonal Gaussian mixture over the 20-D state (see `daa.models.mdn`)."""

    logits: torch.Tensor
    """[B, K] unnormalised component log-weights."""
    mean: torch.Tensor
    """[B, K, 20] component means (rotation parts orthonormal)."""
    log_std: torch.Tensor
    """[B, K, 20] component log standard deviations, clamped to [log goal_min_std, 5]."""


@dataclass
class PolicyOutput:
    """What the policy predicts for one frame."""

    goal: MixtureParams
    """The episode's final state as a Gaussian mixture."""
    global_traj: torch.Tensor | None
    """[B, H, 20] absolute commands a(t..t+H-1); None when dual_action is off."""
    global_valid_logits: torch.Tensor | None
    """[B, H] logit that step h belongs to the global action; None when dual_action is off."""
    local: torch.Tensor
    """[B, 20] the reactive delta a(t) - s(t)."""
    local_chunk: torch.Tensor | None = None
    """[B, K, 20] the deltas a(t+k) - s(t), k < K, each step in its own normalised units
    (step 0 is `local`); None when `local_chunk` is 1."""
    vision_goal: torch.Tensor | None = None
    """[B, 12] the goal's rotations (both arms' 6D, normalised) from the visual tokens
    alone; None when `vision_goal_weight` is 0."""


def global_length(valid_logits: torch.Tensor, threshold: float = 0.5) -> torch.Tensor:
    """[B, H] validity logits -> [B] number of leading steps with p(valid) > threshold,
    at least 1 (the controller always has a next target)."""
    ok = torch.sigmoid(valid_logits) > threshold
    leading = torch.cumprod(ok.long(), dim=-1).sum(-1)
    return leading.clamp_min(1)


class PolicyPredictor(nn.Module):
    """The DAA policy network (see the module docstring for the data flow and contract)."""

    @classmethod
    def from_config(cls, cfg) -> PolicyPredictor:
        """The policy of a whole `DaaConfig` (`daa.models.build_policy`)."""
        return cls(cfg.policy, cfg.language.dim)

    def __init__(self, cfg: PolicyConfig, lang_dim: int):
        super().__init__()
        self.cfg = cfg
        w, k = cfg.width, cfg.mdn_components
        self.backbone = backbone_from_config(cfg.backbone, lang_dim, strides=(cfg.vision_stride,))
        self.vision_proj = nn.Conv2d(self.backbone.channels[0], w, 1)
        anchor, previous = cfg.gaze_anchor, cfg.previous_command
        # per arm: state, + its previous command's lead or its velocity, + its offset to the
        # anchor, + the other hand's offset
        self.state_proj = nn.Linear(
            ARM_STATE_DIM * (1 + (previous or cfg.velocity)) + 3 * anchor + 3 * cfg.other_arm, w)
        self.sees_gaze = cfg.vision != "global"  # No-gaze: no gaze token
        if self.sees_gaze:
            self.gaze_proj = nn.Linear(GAZE_DIM, w)
            self.gaze_lost = nn.Parameter(torch.zeros(w))
        self.lang_proj = nn.Linear(lang_dim, w)
        self.goal_token = nn.Parameter(torch.zeros(w))
        self.type_embed = nn.Embedding(len(TOKEN_TYPES), w)
        self.encoder = nn.ModuleList(
            encoder_layer(w, cfg.heads, cfg.ffn, cfg.dropout) for _ in range(cfg.enc_layers)
        )
        self.encoder_norm = nn.LayerNorm(w)
        self.gates = 2 * anchor  # one anchor gate per arm
        self.goal_head = nn.Linear(w, k * (1 + 2 * STATE_DIM + self.gates))
        n_queries = cfg.local_chunk + (cfg.horizon if cfg.dual_action else 0)
        self.queries = nn.Parameter(torch.randn(n_queries, w) * 0.02)
        self.decoder = nn.ModuleList(
            decoder_layer(w, cfg.heads, cfg.ffn, cfg.dropout) for _ in range(cfg.dec_layers)
        )
        self.decoder_norm = nn.LayerNorm(w)
        self.local_head = nn.Linear(w, STATE_DIM + self.gates)
        if cfg.dual_action:
            self.global_head = nn.Linear(w, STATE_DIM + self.gates)
            self.valid_head = nn.Linear(w, 1)
        if cfg.vision_goal_weight > 0:  # both eyes' pooled tokens -> both arms' goal rotations
            self.vision_goal_head = nn.Linear(2 * w, len(ARMS) * (ROT6D.stop - ROT6D.start))
        self.register_buffer("state_mean", torch.zeros(STATE_DIM))
        self.register_buffer("state_std", torch.ones(STATE_DIM))
        if anchor:  # the left camera (fx, fy, cx, cy, width, height, baseline) and its pose
            self.register_buffer("camera", torch.zeros(7))
            self.register_buffer("world_from_left", torch.eye(4))
        if anchor or previous or cfg.velocity:
            self.register_buffer("delta_std", torch.ones(STATE_DIM))  # the local delta's units
        if cfg.global_step_norm and cfg.dual_action:  # the spread of each global step's offset
            self.register_buffer("global_step_std", torch.ones(cfg.horizon, STATE_DIM))
        if cfg.local_chunk > 1:  # the units of each local step
            self.register_buffer("chunk_std", torch.ones(cfg.local_chunk, STATE_DIM))
        # Small output heads: predictions start near "stay where you are".
        for head in (self.goal_head, self.local_head, getattr(self, "global_head", None)):
            if head is not None:
                head.weight.data.mul_(0.1)
                head.bias.data.zero_()
        if anchor:  # gates start almost closed: "stay where you are"
            self.local_head.bias.data[-self.gates:] = -3.0
            self.goal_head.bias.data[k:].view(k, -1)[:, -self.gates:] = -3.0
            if cfg.dual_action:
                self.global_head.bias.data[-self.gates:] = -3.0

    def set_state_stats(self, mean, std, delta_std=None, chunk_std=None, global_step_std=None) -> None:
        """The normaliser's state statistics [20] (z = (s - mean) / std), so predicted
        rotations can be orthonormalised in the state's own units, and the std of the
        local delta [20] and of each chunked local step [K, 20] (the units an anchored
        local pull is written in), and the spread of each global step's offset [H, 20]
        (with `global_step_norm`)."""
        self.state_mean.copy_(torch.as_tensor(mean, dtype=torch.float32).reshape(STATE_DIM))
        given = {"state_std": std, "delta_std": delta_std, "chunk_std": chunk_std,
                 "global_step_std": global_step_std}
        for name, value in given.items():  # buffers this configuration lacks are skipped
            if value is None or not hasattr(self, name):
                continue
            buffer = getattr(self, name)
            value = torch.as_tensor(value, dtype=torch.float32).reshape(buffer.shape)
            if not bool((value > 0).all()):
                raise ValueError(f"{name.replace('_', ' ')} must be positive")
            buffer.copy_(value)

    def set_camera(self, calibration) -> None:
        """The stereo calibration (`StereoCalibration`) gaze anchoring triangulates with;
        saved in the state dict, so a run's checkpoint keeps the camera it was trained on."""
        if not self.gates:
            return
        self.camera.copy_(torch.as_tensor(camera_vector(calibration), dtype=torch.float32))
        self.world_from_left.copy_(torch.as_tensor(calibration.world_from_left, dtype=torch.float32))

    @property
    def has_camera(self) -> bool:
        return bool(self.gates) and bool(self.camera[0] > 0)

    def _check_camera(self) -> None:
        """Once per model (not per step: reading the buffer syncs a GPU)."""
        if not getattr(self, "_camera_ok", False):
            if not self.has_camera:
                raise RuntimeError("gaze anchoring needs the camera: call set_camera(calibration)")
            self._camera_ok = True

    def anchor(self, gaze: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """gaze [B,4] -> (the fixated point as a normalised position of each arm [B,2,3],
        [B] whether the gaze is there to anchor to)."""
        self._check_camera()
        ok = ~torch.isnan(gaze).any(-1)
        g = torch.nan_to_num(gaze.float(), nan=0.5)
        p = triangulate_gaze(g, self.camera, self.world_from_left)  # [B, 3] metres
        mean, std = self._position_stats()
        return ((p[:, None] - mean) / std).to(gaze.dtype), ok

    def _position_stats(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Each arm's position mean and std [2, 3] (metres)."""
        idx = POSITION_INDEX.to(self.state_mean.device)
        return self.state_mean[idx].view(2, 3), self.state_std[idx].view(2, 3)

    def _anchored(self, base: torch.Tensor, raw: torch.Tensor, anchor, ok) -> torch.Tensor:
        """base [B,...,20] + residual, each arm's position pulled toward the anchor by its gate.

        raw [B,...,20+2]: residual then the two gate logits; anchor [B,2,3]; ok [B]."""
        out = base + raw[..., :STATE_DIM]
        if not self.gates:
            return out
        gate = torch.sigmoid(raw[..., STATE_DIM:]) * ok.view(-1, *([1] * (raw.dim() - 1)))
        idx = POSITION_INDEX.to(out.device)
        shape = base.shape[:-1] + (2, 3)
        a = anchor.view(anchor.shape[0], *([1] * (base.dim() - 2)), 2, 3)
        pull = gate[..., None] * (a - base[..., idx].view(shape))
        return out.index_add(-1, idx, pull.reshape(*base.shape[:-1], 6))

    def _local_delta(self, raw: torch.Tensor, state: torch.Tensor, base: torch.Tensor,
                     anchor, ok) -> torch.Tensor:
        """The local deltas a(t+k) - s(t) [B,K,20], each in its step's units: the residual,
        plus the base's lead over the state (with `previous_command`), plus each arm's
        gated pull from the base toward the anchor (with `gaze_anchor`); the last two are
        written in state units and converted. raw [B,K,20+gates]."""
        out = raw[..., :STATE_DIM]
        if not (self.gates or self.cfg.previous_command):
            return out
        units = self.chunk_std if self.cfg.local_chunk > 1 else self.delta_std[None]
        scale = (self.state_std / units).to(out.dtype)  # [K, 20]
        if self.cfg.previous_command:
            out = out + (base - state)[:, None] * scale
        if not self.gates:
            return out
        gate = torch.sigmoid(raw[..., STATE_DIM:]) * ok[:, None, None]  # [B, K, 2]
        idx = POSITION_INDEX.to(out.device)
        to_anchor = (anchor - base[:, idx].view(-1, 2, 3))[:, None]  # [B, 1, 2, 3]
        pull = gate[..., None] * to_anchor * scale[:, idx].view(-1, 2, 3)
        return out.index_add(-1, idx, pull.reshape(*out.shape[:-1], 6))

    def _other_arm_offset(self, state: torch.Tensor) -> torch.Tensor:
        """[B,20] normalised states -> [B,2,3]: for each arm, the other hand's position minus
        its own, in its own normalised position units (each arm has its own statistics)."""
        mean, std = (x.to(state.dtype) for x in self._position_stats())
        metres = state[:, POSITION_INDEX.to(state.device)].view(-1, 2, 3) * std + mean
        return (metres.flip(1) - metres) / std

    def _valid_states(self, z: torch.Tensor) -> torch.Tensor:
        """Normalised states [..., 20] -> the same with orthonormal rotation parts."""
        mean, std = self.state_mean.to(z.dtype), self.state_std.to(z.dtype)
        return (orthonormalize_state(z * std + mean) - mean) / std

    # --- encoder input ------------------------------------------------------------------

    def vision_features(self, fovea_left: torch.Tensor, fovea_right: torch.Tensor,
                        pooled: torch.Tensor) -> torch.Tensor:
        """The backbone's maps of both eyes' crops [B,2,C,h,w]: what a frozen backbone
        makes of a crop never changes, so a trainer may compute them once
        (`daa.train.features`) and pass them to `forward` as `features`."""
        b = fovea_left.shape[0]
        both = torch.cat([fovea_left, fovea_right])  # one backbone pass for both eyes
        fmap = self.backbone(both, torch.cat([pooled, pooled]))[0]
        return torch.stack([fmap[:b], fmap[b:]], 1)

    def _vision_tokens(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b = features.shape[0]
        fmap = self.vision_proj(torch.cat([features[:, 0], features[:, 1]]))  # [2B, w, h', w']
        rows, cols = fmap.shape[-2:]
        tokens = fmap.flatten(2).transpose(1, 2)  # [2B, rows*cols, w]
        tokens = tokens + sincos_2d(rows, cols, self.cfg.width, tokens.device, tokens.dtype)
        return tokens[:b], tokens[b:]

    def encode(
        self, vision, state, gaze, lang: LanguageEmbedding, previous=None, anchored=None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Encoder output [B, N, w] and its padding mask [B, N] (True = padding), from the
        visual tokens `vision` (left, right: `_vision_tokens`); `anchored` is
        `anchor(gaze)` when the caller has it already."""
        b, dev = state.shape[0], state.device
        vis_l, vis_r = vision
        arm_states = state.view(b, 2, ARM_STATE_DIM)
        if self.cfg.previous_command:
            lead = (previous - state).view(b, 2, ARM_STATE_DIM)
            arm_states = torch.cat([arm_states, lead], -1)
        if self.cfg.velocity:  # in the units of one step's motion, not of the whole workspace
            step = (state - previous) * (self.state_std / self.delta_std).to(state.dtype)
            arm_states = torch.cat([arm_states, step.view(b, 2, ARM_STATE_DIM)], -1)
        if self.gates:
            anchor, ok = anchored if anchored is not None else self.anchor(gaze)
            offset = (state.view(b, 2, ARM_STATE_DIM)[..., POS] - anchor) * ok.view(b, 1, 1)
            arm_states = torch.cat([arm_states, offset.to(state.dtype)], -1)
        if self.cfg.other_arm:
            arm_states = torch.cat([arm_states, self._other_arm_offset(state)], -1)
        arms = self.state_proj(arm_states)  # [B, 2, w]
        if self.sees_gaze:
            lost = torch.isnan(gaze).any(-1, keepdim=True)  # [B, 1]
            gaze_tok = (self.gaze_proj(torch.nan_to_num(gaze, nan=0.5)) + lost * self.gaze_lost)[:, None]
        else:
            gaze_tok = arms.new_zeros(b, 0, arms.shape[-1])
        lang_tok = self.lang_proj(lang.tokens.to(state.dtype))
        parts = [
            self.goal_token.expand(b, 1, -1), vis_l, vis_r, arms[:, :1], arms[:, 1:],
            gaze_tok, lang_tok,
        ]
        types = torch.cat(
            [torch.full((p.shape[1],), i, device=dev, dtype=torch.long) for i, p in enumerate(parts)]
        )
        x = torch.cat(parts, dim=1) + self.type_embed(types)
        pad = torch.cat([torch.zeros(b, x.shape[1] - lang_tok.shape[1], dtype=torch.bool, device=dev),
                         ~lang.mask.to(dev)], dim=1)
        for layer in self.encoder:
            x = layer(x, src_key_padding_mask=pad)
        return self.encoder_norm(x), pad

    # --- forward ------------------------------------------------------------------------

    def forward(
        self,
        fovea_left: torch.Tensor,
        fovea_right: torch.Tensor,
        state: torch.Tensor,
        gaze: torch.Tensor,
        lang: LanguageEmbedding,
        previous: torch.Tensor | None = None,
        features: torch.Tensor | None = None,
    ) -> PolicyOutput:
        """fovea_left/right [B,3,S,S] float in [0,1]; state [B,20] (normalised);
        gaze [B,4] in [0,1] (NaN = lost); lang: B instructions; previous [B,20] the
        previous command a(t-1) (with `previous_command`) or state s(t-1) (with
        `velocity`), normalised as states; the state itself at an episode's first step;
        features: `vision_features` of the crops, computed before (the crops are then
        not read and may be None) -> PolicyOutput."""
        cfg, b = self.cfg, state.shape[0]
        if cfg.previous_command and previous is None:
            raise ValueError("policy.previous_command needs the previous command a(t-1)")
        if cfg.velocity and previous is None:
            raise ValueError("policy.velocity needs the previous state s(t-1)")
        base = previous if cfg.previous_command else state  # what the outputs are relative to
        anchor, ok = self.anchor(gaze) if self.gates else (None, None)
        if features is None:
            features = self.vision_features(fovea_left, fovea_right, lang.pooled.to(state.dtype))
        vision = self._vision_tokens(features)
        memory, pad = self.encode(vision, state, gaze, lang, previous, (anchor, ok))
        k = cfg.mdn_components
        g = self.goal_head(memory[:, 0])
        logits = g[:, :k]
        comp = g[:, k:].view(b, k, -1)
        log_std = comp[..., STATE_DIM:2 * STATE_DIM]
        mean_raw = torch.cat([comp[..., :STATE_DIM], comp[..., 2 * STATE_DIM:]], -1)
        goal = MixtureParams(
            logits,
            self._valid_states(self._anchored(base[:, None].expand(b, k, -1), mean_raw, anchor, ok)),
            log_std.clamp(max(LOG_STD_MIN, math.log(cfg.goal_min_std)), LOG_STD_MAX),
        )

        q = self.queries.expand(b, -1, -1)
        for layer in self.decoder:
            q = layer(q, memory, memory_key_padding_mask=pad)
        q = self.decoder_norm(q)
        chunk = self._local_delta(self.local_head(q[:, -cfg.local_chunk:]), state, base, anchor, ok)
        global_traj = valid = None
        if cfg.dual_action:
            steps = q[:, : cfg.horizon]
            steps_base = base[:, None].expand(b, cfg.horizon, -1)
            global_traj = self._valid_states(self._anchored(steps_base, self.global_head(steps), anchor, ok))
            valid = self.valid_head(steps).squeeze(-1)
        vision_goal = None
        if cfg.vision_goal_weight > 0:
            vision_goal = self.vision_goal_head(torch.cat([v.mean(1) for v in vision], -1))
        return PolicyOutput(goal, global_traj, valid, chunk[:, 0],
                            chunk if cfg.local_chunk > 1 else None, vision_goal)

    def loss(self, out: PolicyOutput, targets: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Named losses and their weighted sum "total".

        targets: "goal" [B,20], "local" [B,20] (with `local_chunk` > 1 "local_chunk"
        [B,K,20], whose every step counts alike), and with dual_action on "global" [B,H,20]
        (anything, even NaN, where masked), "global_mask" [B,H] bool, "dual_action" [B]
        (0 global, 1 local)."""
        cfg = self.cfg
        if out.local_chunk is not None:
            local = F.mse_loss(out.local_chunk, targets["local_chunk"])
        else:
            local = F.mse_loss(out.local, targets["local"])
        losses = {
            "goal": mdn_nll(out.goal.logits, out.goal.mean, out.goal.log_std, targets["goal"]),
            "local": local,
        }
        total = cfg.goal_weight * losses["goal"] + cfg.local_weight * losses["local"]
        if cfg.dual_action:
            is_global = targets["dual_action"].view(-1) == 0
            mask = targets["global_mask"].bool() & is_global[:, None]  # [B, H]
            diff = torch.where(mask[..., None], out.global_traj - targets["global"], 0.0)
            if cfg.global_step_norm:  # each step in the spread of its own offset
                diff = diff * (self.state_std / self.global_step_std).to(diff.dtype)
            per_step = diff.pow(2).mean(-1)  # [B, H]
            losses["global"] = per_step.sum() / mask.sum().clamp_min(1)
            losses["valid"] = F.binary_cross_entropy_with_logits(
                out.global_valid_logits, mask.to(out.global_valid_logits.dtype)
            )
            total = total + cfg.global_weight * losses["global"] + cfg.valid_weight * losses["valid"]
        if out.vision_goal is not None:
            rotations = torch.cat([targets["goal"][:, o + ROT6D.start:o + ROT6D.stop] for o in ARM_OFFSET.values()], -1)
            losses["vision_goal"] = F.mse_loss(out.vision_goal, rotations)
            total = total + cfg.vision_goal_weight * losses["vision_goal"]
        losses["total"] = total
        return losses
