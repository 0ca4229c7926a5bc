from dataclasses import replace

import numpy as np
import pytest
import torch

from daa.config import ABLATIONS
from daa.errors import ConfigError
from daa.geometry import matrix_from_rot6d, orthonormalize_state
from daa.models import build_policy as _build_policy
from daa.models.policy import global_length, rotation_mask
from daa.sim.camera import StereoRig, calibration

CAL = calibration(StereoRig(), 64, 36)


def build_policy(cfg):
    policy = _build_policy(cfg)
    policy.set_camera(CAL)
    return policy

B, H = 4, 20


def _state(b=B):
    s = torch.randn(b, 20) * 0.3
    return orthonormalize_state(s)


def _inputs(cfg, lang, b=B, size=None):
    s = size or cfg.fovea.size
    gaze = torch.rand(b, 4)
    gaze[0] = float("nan")  # a lost eye
    state = _state(b)
    previous = orthonormalize_state(state + 0.05 * torch.randn(b, 20))  # the last command sent
    return torch.rand(b, 3, s, s), torch.rand(b, 3, s, s), state, gaze, lang, previous


def _targets(b=B):
    mask = torch.zeros(b, H, dtype=torch.bool)
    mask[0, :5] = True
    mask[1, :] = True
    mask[2, :1] = True
    glob = torch.randn(b, H, 20)
    glob[~mask] = float("nan")  # masked steps may hold anything
    return {
        "goal": torch.randn(b, 20),
        "global": glob,
        "global_mask": mask,
        "local": torch.randn(b, 20),
        "dual_action": torch.tensor([0, 0, 1, 1][:b]),
    }


def test_outputs_have_the_documented_shapes(cfg, lang):
    policy = build_policy(cfg).eval()
    out = policy(*_inputs(cfg, lang))
    k = cfg.policy.mdn_components
    assert out.goal.logits.shape == (B, k)
    assert out.goal.mean.shape == out.goal.log_std.shape == (B, k, 20)
    assert out.global_traj.shape == (B, H, 20)
    assert out.global_valid_logits.shape == (B, H)
    assert out.local.shape == (B, 20)
    assert torch.isfinite(out.global_traj).all() and torch.isfinite(out.local).all()


def test_predicted_rotations_are_orthonormal_in_the_state_units(cfg, lang):
    policy = build_policy(cfg).eval()
    mean, std = torch.randn(20) * 0.1, torch.rand(20) + 0.5
    policy.set_state_stats(mean, std)
    inputs = list(_inputs(cfg, lang))
    inputs[2] = (inputs[2] - mean) / std
    out = policy(*inputs)
    raw = out.global_traj * std + mean
    for arm in (slice(3, 9), slice(13, 19)):
        R = matrix_from_rot6d(raw[..., arm])
        eye = torch.eye(3).expand_as(R)
        assert torch.allclose(R.transpose(-1, -2) @ R, eye, atol=1e-4)
        assert torch.allclose(raw[..., arm], R.transpose(-1, -2)[..., :2, :].reshape(*R.shape[:-2], 6), atol=1e-4)
    goal_raw = out.goal.mean * std + mean
    assert torch.allclose(orthonormalize_state(goal_raw), goal_raw, atol=1e-4)


def test_every_loss_is_finite_and_a_gradient_reaches_every_parameter(cfg, lang):
    policy = build_policy(cfg).train()
    losses = policy.loss(policy(*_inputs(cfg, lang)), _targets())
    assert set(losses) == {"goal", "global", "valid", "local", "total"}
    assert all(torch.isfinite(v) for v in losses.values())
    losses["total"].backward()
    dead = [n for n, p in policy.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert dead == []


def test_global_loss_counts_only_valid_steps_of_global_frames(cfg, lang):
    policy = build_policy(cfg).eval()
    out = policy(*_inputs(cfg, lang))
    targets = _targets()
    targets["global"] = torch.where(targets["global_mask"][..., None], out.global_traj.detach(), 1e3)
    targets["global"][2:] = -1e3  # local frames: their steps do not count
    assert policy.loss(out, targets)["global"].item() == pytest.approx(0.0, abs=1e-10)
    targets["global"][1, 7] += 1.0  # a valid step of a global frame
    assert policy.loss(out, targets)["global"].item() > 0


def test_no_dual_ablation_has_only_the_local_head(cfg, lang):
    cfg = cfg.override(["policy.dual_action=false"])
    policy = build_policy(cfg).train()
    out = policy(*_inputs(cfg, lang))
    assert out.global_traj is None and out.global_valid_logits is None
    assert out.local.shape == (B, 20)
    t = _targets()
    losses = policy.loss(out, {"goal": t["goal"], "local": t["local"]})
    assert set(losses) == {"goal", "local", "total"}
    losses["total"].backward()


def test_no_gaze_ablation_takes_whole_frames_and_nothing_depends_on_the_gaze(cfg, lang):
    cfg = cfg.override(list(ABLATIONS["no-gaze"]))
    policy = build_policy(cfg).eval()
    inputs = list(_inputs(cfg, lang, size=96))
    out = policy(*inputs)
    inputs[3] = torch.rand(B, 4)  # look elsewhere: the No-gaze policy cannot tell
    moved = policy(*inputs)
    assert out.local.shape == (B, 20)
    assert torch.equal(out.local, moved.local) and torch.equal(out.global_traj, moved.global_traj)
    assert not any("gaze" in name for name, _ in policy.named_parameters())


def test_no_gaze_with_a_gaze_anchor_is_refused(cfg):
    with pytest.raises(ConfigError, match="gaze_anchor=false"):
        cfg.override(["policy.vision=global", "policy.gaze_anchor=true"])


def test_global_length_counts_leading_valid_steps():
    logits = torch.tensor([[5.0, 5.0, -5.0, 5.0], [-5.0, 5.0, 5.0, 5.0], [5.0, 5.0, 5.0, 5.0]])
    assert global_length(logits).tolist() == [2, 1, 4]


def test_rotation_mask_marks_both_arms_6d_entries():
    mask = rotation_mask()
    assert mask.sum() == 12 and mask[3:9].all() and mask[13:19].all() and not mask[[0, 9, 10, 19]].any()


def test_instruction_changes_the_action(cfg, lang):
    policy = build_policy(cfg).eval()
    a, b, s, g, _, p = _inputs(cfg, lang)
    same = [x[:1].expand(B, *x.shape[1:]) for x in (a, b, s, g, p)]
    out = policy(*same[:4], lang, same[4])
    assert not torch.allclose(out.local[0], out.local[1])


def test_a_few_steps_on_one_batch_lower_every_loss(cfg, lang):
    policy = build_policy(cfg).train()
    inputs, targets = _inputs(cfg, lang), _targets()
    opt = torch.optim.Adam(policy.parameters(), lr=3e-3)
    first = {k: v.item() for k, v in policy.loss(policy(*inputs), targets).items()}
    for _ in range(15):
        opt.zero_grad()
        policy.loss(policy(*inputs), targets)["total"].backward()
        opt.step()
    last = {k: v.item() for k, v in policy.loss(policy(*inputs), targets).items()}
    assert all(last[k] < first[k] for k in first), (first, last)


def test_open_anchor_gates_send_both_arms_to_the_point_the_stereo_gaze_fixates(cfg, lang):
    from daa.geometry import invert_transform, normalize_pixels, project_points

    policy = build_policy(cfg).eval()
    mean, std, delta_std = torch.randn(20) * 0.1, torch.rand(20) + 0.5, torch.rand(20) * 0.02 + 0.01
    policy.set_state_stats(mean, std, delta_std)
    point = np.array([0.05, -0.1, 0.82])  # on the table, in the world
    K = CAL.left.matrix()
    gaze = []
    for T in (CAL.world_from_left, CAL.world_from_right):
        uv, _ = project_points(point, invert_transform(np.array(T)), K)
        gaze.append(normalize_pixels(uv, CAL.left.width, CAL.left.height))
    g = torch.tensor(np.concatenate(gaze), dtype=torch.float32).expand(B, 4).clone()
    g[0] = float("nan")  # a lost eye: no anchor, the gates stay shut
    with torch.no_grad():  # gates wide open, no residual: every position goes to the anchor
        for head in (policy.goal_head, policy.global_head, policy.local_head):
            head.weight.zero_()
            head.bias.zero_()
        policy.goal_head.bias[cfg.policy.mdn_components:].view(cfg.policy.mdn_components, -1)[:, -2:] = 30.0
        policy.global_head.bias[-2:] = 30.0
        policy.local_head.bias[-2:] = 30.0
    inputs = list(_inputs(cfg, lang))
    inputs[3] = g
    inputs[5] = inputs[2]  # the arm is where it was sent
    out = policy(*inputs)
    raw_traj = out.global_traj * std + mean
    raw_state = inputs[2] * std + mean
    for arm in (slice(0, 3), slice(10, 13)):
        np.testing.assert_allclose(raw_traj[1:, :, arm].detach().numpy(), np.broadcast_to(point, (B - 1, H, 3)), atol=1e-4)
        np.testing.assert_allclose(raw_traj[0, :, arm].detach().numpy(),
                                   np.broadcast_to(raw_state[0, arm].numpy(), (H, 3)), atol=1e-4)
        goal = (out.goal.mean * std + mean)[1:, :, arm].detach().numpy()
        np.testing.assert_allclose(goal, np.broadcast_to(point, goal.shape), atol=1e-4)
        # the local delta (in its own units) is the whole way to the fixated point
        delta = (out.local * delta_std)[:, arm].detach().numpy()
        np.testing.assert_allclose(delta[1:], point - raw_state[1:, arm].numpy(), atol=1e-4)
        np.testing.assert_allclose(delta[0], 0.0, atol=1e-6)


def test_anchoring_without_a_camera_is_an_error_not_a_silent_origin(cfg, lang):
    policy = _build_policy(cfg).eval()
    with pytest.raises(RuntimeError, match="set_camera"):
        policy(*_inputs(cfg, lang))


def test_outputs_are_relative_to_the_previous_command_not_to_the_lagging_state(cfg, lang):
    cfg = cfg.override(["policy.previous_command=true"])
    policy = build_policy(cfg).eval()
    std, delta_std = torch.rand(20) + 0.5, torch.rand(20) * 0.02 + 0.01
    policy.set_state_stats(torch.zeros(20), std, delta_std)
    with torch.no_grad():  # no residual, gates shut: "keep sending what you sent"
        for head in (policy.goal_head, policy.global_head, policy.local_head):
            head.weight.zero_()
            head.bias.zero_()
            head.bias[-2:] = -30.0
        policy.goal_head.bias[cfg.policy.mdn_components:].view(cfg.policy.mdn_components, -1)[:, -2:] = -30.0
    *rest, previous = _inputs(cfg, lang)
    out = policy(*rest, previous)
    state = rest[2]
    want = orthonormalize_state(previous * std)
    assert torch.allclose(out.global_traj * std, want[:, None].expand_as(out.global_traj), atol=1e-4)
    assert torch.allclose(out.local * delta_std, (previous - state) * std, atol=1e-4)
    with pytest.raises(ValueError, match="previous command"):
        policy(*rest)


def test_velocity_is_an_input_and_outputs_stay_relative_to_the_state(cfg, lang):
    from daa.errors import ConfigError

    cfg = cfg.override(["policy.velocity=true", "policy.gaze_anchor=false"])
    policy = build_policy(cfg).eval()
    *rest, previous = _inputs(cfg, lang)
    with torch.no_grad():
        moving, resting = policy(*rest, previous), policy(*rest, rest[2])
    assert not torch.allclose(moving.local, resting.local)  # the velocity reaches the heads
    with pytest.raises(ValueError, match="previous state"):
        policy(*rest)
    with pytest.raises(ConfigError, match="exclude each other"):
        cfg.override(["policy.previous_command=true"])


def test_other_arm_offset_is_the_other_hands_position_in_each_arms_own_units(cfg, lang):
    from daa.models.policy import POSITION_INDEX

    cfg = cfg.override(["policy.other_arm=true"])
    policy = build_policy(cfg).eval()
    mean, std = torch.randn(20), torch.rand(20) + 0.5
    policy.set_state_stats(mean, std)
    state = _state()
    offset = policy._other_arm_offset(state)
    metres = (state * std + mean)[:, POSITION_INDEX].view(B, 2, 3)
    want_left = (metres[:, 1] - metres[:, 0]) / std[POSITION_INDEX[:3]]
    assert torch.allclose(offset[:, 0], want_left, atol=1e-5)
    assert torch.allclose(offset[:, 1] * std[POSITION_INDEX[3:]], metres[:, 0] - metres[:, 1], atol=1e-5)
    # translating both hands together leaves it unchanged: it is where one is against the other
    shifted = state.clone()
    shifted[:, POSITION_INDEX] += (0.3 / std[POSITION_INDEX]).repeat(B, 1)
    assert torch.allclose(policy._other_arm_offset(shifted), offset, atol=1e-5)
    assert policy(*_inputs(cfg, lang)).local.shape == (B, 20)


def test_a_chunked_local_action_has_k_steps_in_their_own_units_and_every_step_is_trained(cfg, lang):
    cfg.policy.local_chunk = 3
    policy = build_policy(cfg)
    chunk_std = torch.tensor([1.0, 2.0, 3.0])[:, None] * (torch.rand(20) * 0.02 + 0.01)
    policy.set_state_stats(torch.zeros(20), torch.ones(20), chunk_std[0], chunk_std)
    assert torch.equal(policy.chunk_std, chunk_std)
    out = policy(*_inputs(cfg, lang))
    assert out.local_chunk.shape == (B, 3, 20) and out.local.shape == (B, 20)
    assert torch.equal(out.local, out.local_chunk[:, 0])
    t = _targets() | {"local_chunk": torch.randn(B, 3, 20)}
    later = t | {"local_chunk": t["local_chunk"].clone()}
    later["local_chunk"][:, 2] += 1.0  # only the last step's target moves
    assert policy.loss(out, later)["local"] > policy.loss(out, t)["local"]


def test_the_goal_mixture_cannot_sharpen_below_its_std_floor(cfg, lang):
    """A floor keeps a memorised goal's 1/std^2 gradient from taking the whole clip."""
    import math

    policy = build_policy(cfg)
    with torch.no_grad():
        policy.goal_head.bias.fill_(-50.0)  # every log-std asks for far below the floor
    out = policy(*_inputs(cfg, lang))
    assert torch.allclose(out.goal.log_std, torch.full_like(out.goal.log_std, math.log(cfg.policy.goal_min_std)))


def test_global_step_norm_weighs_each_steps_error_by_its_own_spread(cfg, lang):
    cfg.policy.global_step_norm = True
    policy = build_policy(cfg)
    spread = torch.ones(H, 20)
    spread[0] = 0.01  # the first step moves little: its errors count 100 times over
    policy.set_state_stats(torch.zeros(20), torch.ones(20), global_step_std=spread)
    out = policy(*_inputs(cfg, lang))
    t = _targets() | {"global": out.global_traj.detach().clone()}  # no error anywhere
    first, last = (t | {"global": t["global"].clone()} for _ in range(2))
    first["global"][:, 0] += 0.1
    last["global"][:, 4] += 0.1
    both_valid = t["global_mask"][:, 4] & t["global_mask"][:, 0]
    assert bool(both_valid[:2].all())  # frames 0 and 1 are global with steps 0 and 4 valid
    assert policy.loss(out, t)["global"] == 0
    assert policy.loss(out, first)["global"] > 1000 * policy.loss(out, last)["global"]


def test_a_finer_vision_stride_gives_more_tokens_from_a_shorter_backbone(cfg, lang):
    from dataclasses import replace

    from daa.errors import ConfigError

    def tokens_and_blocks(stride):
        c = replace(cfg, policy=replace(cfg.policy, vision_stride=stride))
        p = build_policy(c).eval()
        left, right = p._vision_tokens(p.vision_features(*_inputs(c, lang)[:2], lang.pooled))
        assert p(*_inputs(c, lang)).local.shape == (B, 20)
        return left.shape[1], sum(1 for _ in p.backbone.blocks.modules())

    s = cfg.fovea.size
    (n32, blocks32), (n16, blocks16) = tokens_and_blocks(32), tokens_and_blocks(16)
    assert (n32, n16) == ((s // 32) ** 2, (s // 16) ** 2) and blocks16 < blocks32
    with pytest.raises(ConfigError, match="vision_stride"):
        replace(cfg.policy, vision_stride=4)


def test_the_vision_goal_reads_only_the_images_and_is_trained_toward_the_goals_rotations(cfg, lang):
    cfg = cfg.override(["policy.vision_goal_weight=0.1"])
    policy = build_policy(cfg).eval()
    a, b, s, g, _, p = _inputs(cfg, lang)
    out = policy(a, b, s, g, lang, p)
    assert out.vision_goal.shape == (B, 12)
    other = policy(a, b, _state(), torch.rand(B, 4), lang, p)  # other states and gaze
    assert torch.allclose(out.vision_goal, other.vision_goal)
    assert not torch.allclose(out.vision_goal, policy(a.flip(0), b.flip(0), s, g, lang, p).vision_goal)

    targets = _targets()
    want = torch.cat([targets["goal"][:, 3:9], targets["goal"][:, 13:19]], -1)
    losses = policy.loss(out, targets)
    assert torch.isclose(losses["vision_goal"], torch.nn.functional.mse_loss(out.vision_goal, want))
    assert torch.isclose(losses["total"] - 0.1 * losses["vision_goal"],
                         policy.loss(replace(out, vision_goal=None), targets)["total"])

    plain = build_policy(cfg.override(["policy.vision_goal_weight=0"])).eval()  # the paper's losses
    assert plain(a, b, s, g, lang, p).vision_goal is None and not hasattr(plain, "vision_goal_head")


def test_the_vision_goal_is_refused_on_rt1():
    from daa.config import preset

    with pytest.raises(ConfigError, match="vision_goal_weight"):
        preset("tiny").override([*ABLATIONS["rt1"], "policy.vision_goal_weight=0.1"])
