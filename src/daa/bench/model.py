"""`daa bench model`: control-step latency, training-step time and the FLOPs foveation saves.

- Control step (batch 1, inference): full-resolution left/right frames -> resize to the
  gaze input -> gaze predictor (arg-max) -> right gaze by stereo geometry -> both fovea
  crops -> policy predictor. The language embedding is cached in real use, so a fixed
  one is fed here.
- Training step (batch 8): forward, losses, backward and an AdamW step, for the gaze
  predictor and the policy predictor, on random inputs of the right shapes.
- Ensemble plan (`--ensemble RUN`, a run folder with an `ensemble.json`, e.g.
  models/reference): one plan of its members on one observation, each with its own
  backbone pass against their bitwise-equal backbones run once (`SharedBackbone`).
- FLOPs (torch.utils.flop_counter on the meta device, so nothing is allocated or run):
  the policy's FiLM EfficientNetV2 on a fovea crop against the same network on the whole
  frame (the paper: 256x256 instead of 1280x720).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import torch
from tqdm import tqdm

from daa.cliargs import renamed
from daa.config import ABLATIONS, DaaConfig, config_named, preset
from daa.fovea import crop_fovea_pair, resize_global
from daa.geometry import right_gaze_from_left
from daa.models import build_policy
from daa.models.backbones import build_backbone
from daa.models.gaze import GazePredictor
from daa.models.language import LanguageEmbedding
from daa.sim.camera import StereoRig
from daa.sim.camera import calibration as sim_calibration


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--configs", nargs="+", default=["tiny", "small"],
                        help="presets (or config JSON files, e.g. models/reference/config.json) to time "
                        "(default tiny small)")
    renamed(parser, "--presets", "--configs", "presets or config files, as --config names one")
    parser.add_argument("--ablations", action="store_true",
                        help="also time each one's ablations and RT-1 baselines (daa.config.ABLATIONS)")
    parser.add_argument("--image", default="360x640", help="full frame HxW for the control step")
    parser.add_argument("--repeats", type=int, default=10, help="timed repetitions (median kept)")
    parser.add_argument("--batch", type=int, default=8, help="training-step batch size")
    parser.add_argument("--threads", type=int, default=0, help="torch CPU threads (0 = default)")
    parser.add_argument("--device", default="cpu", help="torch device")
    parser.add_argument("--flops-backbone", default="efficientnetv2_s", help="backbone for FLOPs")
    parser.add_argument("--ensemble", type=Path, default=None, metavar="RUN",
                        help="also time the plan of RUN's ensemble, members apart against their shared backbone")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")


def _lang(cfg: DaaConfig, b: int, device) -> LanguageEmbedding:
    lc = cfg.language
    mask = torch.zeros(b, lc.max_tokens, dtype=torch.bool, device=device)
    mask[:, :8] = True
    return LanguageEmbedding(
        torch.randn(b, lc.max_tokens, lc.dim, device=device), mask, torch.randn(b, lc.dim, device=device)
    )


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _median_time(fn, repeats: int, device: torch.device, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        _sync(device)
        t0 = time.perf_counter()
        fn()
        _sync(device)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def control_step_seconds(cfg: DaaConfig, height: int, width: int, repeats: int, device) -> float:
    """Median seconds of one gaze -> fovea -> policy step at batch 1."""
    gaze = GazePredictor(cfg.gaze, cfg.language.dim).to(device).eval()
    policy = build_policy(cfg)
    policy.set_camera(sim_calibration(StereoRig(), 320, 180))  # any camera: speed only
    policy = policy.to(device).eval()
    left = torch.randint(0, 256, (1, 3, height, width), dtype=torch.uint8, device=device)
    right = torch.randint(0, 256, (1, 3, height, width), dtype=torch.uint8, device=device)
    state, lang = torch.randn(1, 20, device=device), _lang(cfg, 1, device)
    fx, baseline = 0.9 * width, 0.063

    @torch.inference_mode()
    def step():
        small = resize_global(left, cfg.gaze.image_height, cfg.gaze.image_width)
        _, left_xy = gaze.predict(small, lang, sample=False, state=state)
        right_xy = right_gaze_from_left(
            left_xy, torch.full((1,), float("nan"), device=device), fx, baseline, width, fallback_depth=0.6
        )
        g = torch.cat([left_xy, right_xy], dim=-1)
        if cfg.policy.vision == "foveated":
            fl, fr = crop_fovea_pair(left, right, g, cfg.fovea.side_frac, cfg.fovea.size)
        else:
            fl = resize_global(left, cfg.fovea.size, cfg.fovea.size)
            fr = resize_global(right, cfg.fovea.size, cfg.fovea.size)
        return policy(fl, fr, state, g, lang, state)

    return _median_time(step, repeats, device)


def train_step_seconds(cfg: DaaConfig, batch: int, repeats: int, device) -> dict[str, float]:
    """Median seconds of one optimisation step of each network at `batch`."""
    gaze = GazePredictor(cfg.gaze, cfg.language.dim).to(device).train()
    policy = build_policy(cfg)
    policy.set_camera(sim_calibration(StereoRig(), 320, 180))  # any camera: speed only
    policy = policy.to(device).train()
    lang = _lang(cfg, batch, device)
    s, h = cfg.fovea.size, cfg.policy.horizon
    image = torch.rand(batch, 3, cfg.gaze.image_height, cfg.gaze.image_width, device=device)
    gaze_xy, valid = torch.rand(batch, 2, device=device), torch.ones(batch, dtype=torch.bool, device=device)
    fl, fr = torch.rand(batch, 3, s, s, device=device), torch.rand(batch, 3, s, s, device=device)
    state, g4 = torch.randn(batch, 20, device=device), torch.rand(batch, 4, device=device)
    targets = {
        "goal": torch.randn(batch, 20, device=device),
        "global": torch.randn(batch, h, 20, device=device),
        "global_mask": torch.rand(batch, h, device=device) > 0.3,
        "local": torch.randn(batch, 20, device=device),
        "dual_action": torch.randint(0, 2, (batch,), device=device),
    }
    if cfg.policy.local_chunk > 1:
        targets["local_chunk"] = torch.randn(batch, cfg.policy.local_chunk, 20, device=device)
    opt_g = torch.optim.AdamW(gaze.parameters(), lr=1e-4)
    opt_p = torch.optim.AdamW(policy.parameters(), lr=1e-4)

    def gaze_step():
        opt_g.zero_grad(set_to_none=True)
        gaze.loss(gaze(image, lang, state), gaze_xy, valid).backward()
        opt_g.step()

    def policy_step():
        opt_p.zero_grad(set_to_none=True)
        policy.loss(policy(fl, fr, state, g4, lang, state), targets)["total"].backward()
        opt_p.step()

    return {
        "gaze_train_step_s": _median_time(gaze_step, repeats, device),
        "policy_train_step_s": _median_time(policy_step, repeats, device),
    }


def ensemble_plan_seconds(run: Path, height: int, width: int, repeats: int, device) -> dict:
    """Median seconds of one plan of `run`'s ensemble: its members one after the other, each
    with its own backbone pass (as loaded), then as `EnsemblePolicy` (equal backbones run once)."""
    import numpy as np

    from daa.data.schema import IMAGE_LEFT, IMAGE_RIGHT, STATE
    from daa.eval.policies import DaaPolicy, EnsemblePolicy, ensemble_members

    first = DaaPolicy.from_run(run, str(device))
    members = [first, *(DaaPolicy.policy_of(r, str(device), like=first) for r in ensemble_members(run))]
    rng = np.random.default_rng(0)
    obs = {IMAGE_LEFT: rng.integers(0, 255, (height, width, 3), dtype=np.uint8),
           IMAGE_RIGHT: rng.integers(0, 255, (height, width, 3), dtype=np.uint8),
           STATE: np.r_[0.4, 0.2, 0.3, 1, 0, 0, 0, 1, 0, 1.0, 0.4, -0.2, 0.3, 1, 0, 0, 0, 1, 0, 1.0]}
    gaze = np.array([0.4, 0.5, 0.35, 0.5])
    langs = [m.encode("pick up the red block with the left gripper") for m in members]
    apart = _median_time(lambda: [m.plan(obs, gaze, code) for m, code in zip(members, langs, strict=True)],
                         repeats, device)
    ensemble = EnsemblePolicy(members)
    shared = _median_time(lambda: ensemble.plan(obs, gaze, langs), repeats, device)
    return {"members": len(members), "sharing_backbone": ensemble.shared_backbones,
            "apart_s": apart, "shared_s": shared}


def vision_flops(backbone: str, film_dim: int, fovea: int, height: int, width: int) -> dict[str, float]:
    """GFLOPs of the FiLM backbone on one fovea crop and on one whole frame (meta device)."""
    from torch.utils.flop_counter import FlopCounterMode

    out = {}
    with torch.device("meta"):
        net = build_backbone(backbone, film_dim=film_dim)
        cond = torch.empty(1, film_dim)
        for key, shape in (("fovea", (1, 3, fovea, fovea)), ("whole", (1, 3, height, width))):
            with FlopCounterMode(display=False) as counter:
                net(torch.empty(shape), cond)
            out[key] = counter.get_total_flops() / 1e9
    return out


def run(args: argparse.Namespace) -> int:
    from daa.errors import ConfigError

    if args.threads:
        torch.set_num_threads(args.threads)
    try:
        height, width = (int(v) for v in args.image.lower().split("x"))
    except ValueError as e:
        raise ConfigError(f"--image must be HxW, e.g. 360x640, got {args.image!r}") from e
    device = torch.device(args.device)
    results: dict[str, dict] = {}
    configs = {}
    for name in args.configs:
        base = config_named(name)
        configs[name] = base
        if args.ablations:
            configs |= {f"{name} {k}": base.override(list(v)) for k, v in ABLATIONS.items()}
    for name, cfg in tqdm(configs.items(), desc="configs", unit="config"):
        torch.manual_seed(0)
        row = {"control_step_s": control_step_seconds(cfg, height, width, args.repeats, device)}
        row.update(train_step_seconds(cfg, args.batch, args.repeats, device))
        results[name] = row
    paper = preset("paper")
    flops = vision_flops(args.flops_backbone, paper.language.dim, paper.fovea.size, 720, 1280)

    print(f"device {device}, torch threads {torch.get_num_threads()}, frame {height}x{width}, "
          f"training batch {args.batch}, median of {args.repeats}")
    print("| config | control step (batch 1) | gaze train step | policy train step |")
    print("|---|---|---|---|")
    for name, r in results.items():
        print(f"| {name} | {r['control_step_s'] * 1e3:.1f} ms | {r['gaze_train_step_s'] * 1e3:.0f} ms "
              f"| {r['policy_train_step_s'] * 1e3:.0f} ms |")
    print(f"\nFiLM {args.flops_backbone} per eye: fovea {paper.fovea.size}x{paper.fovea.size} "
          f"{flops['fovea']:.2f} GFLOPs vs whole 720x1280 {flops['whole']:.2f} GFLOPs "
          f"({flops['whole'] / flops['fovea']:.1f}x)")
    doc = {"presets": results, "vision_gflops": flops}
    if args.ensemble is not None:
        e = doc["ensemble"] = ensemble_plan_seconds(args.ensemble, height, width, args.repeats, device)
        print(f"\nensemble {args.ensemble} ({e['members']} members, {e['sharing_backbone']} sharing one "
              f"backbone): plan {e['apart_s'] * 1e3:.1f} ms apart, {e['shared_s'] * 1e3:.1f} ms shared "
              f"({e['apart_s'] / e['shared_s']:.2f}x)")
    if args.json:
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    return 0
