"""Checkpoints of a run: safetensors for every tensor, JSON for everything else.

A run folder holds `config.json` (the `DaaConfig` that made it), the normaliser
(`normalizer.safetensors` + `.json`) and `checkpoint/`:
- `gaze.safetensors`, `policy.safetensors`: weights (and buffers) of the trained models;
- `optimizer.safetensors` (per-parameter AdamW moments, keyed `<param name>::<slot>`) and
  `optimizer.json` (param groups, non-tensor state);
- `rng.safetensors`: the torch generator states;
- `trainer.json`: step, epoch, position in the epoch's order, split, grad-scaler state.
Nothing is ever unpickled: reading back uses `safetensors` and `json` only. A checkpoint is
written into `checkpoint.tmp/` and swapped in whole, so the last good one survives a crash
(or a non-finite loss) at any point.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn
from torch.distributed.checkpoint.state_dict import (
    StateDictOptions,
    get_model_state_dict,
    get_optimizer_state_dict,
    set_model_state_dict,
    set_optimizer_state_dict,
)

from daa.config import DaaConfig
from daa.data.normalize import Normalizer
from daa.errors import CheckpointError

PARTS = ("gaze", "policy")
FULL = StateDictOptions(full_state_dict=True, cpu_offload=True)
SEP = "::"


def save_tensors(tensors: dict[str, torch.Tensor], path: Path) -> None:
    """safetensors file of detached, contiguous CPU copies (shared storage is fine)."""
    save_file({k: v.detach().cpu().contiguous().clone() for k, v in tensors.items()}, str(path))


def read_tensors(path: Path) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"{path}: cannot read ({e})") from e


def read_json(path: Path) -> Any:
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, OSError) as e:
        raise CheckpointError(f"{path}: cannot read ({e})") from e


def checkpoint_dir(run_dir: str | Path) -> Path | None:
    """The newest complete checkpoint of a run, or None (`checkpoint.old` after a crash
    in the middle of a swap)."""
    run = Path(run_dir)
    for name in ("checkpoint", "checkpoint.old"):
        if (run / name / "trainer.json").is_file():
            return run / name
    return None


# --- optimiser state ----------------------------------------------------------------------


def _flatten_optimizer(sd: dict) -> tuple[dict[str, torch.Tensor], dict]:
    tensors, extra = {}, {}
    for fqn, slots in sd["state"].items():
        for slot, value in slots.items():
            if isinstance(value, torch.Tensor):
                tensors[f"{fqn}{SEP}{slot}"] = value
            else:
                extra.setdefault(fqn, {})[slot] = value
    groups = [{k: list(v) if isinstance(v, tuple) else v for k, v in g.items()} for g in sd["param_groups"]]
    return tensors, {"param_groups": groups, "state_extra": extra}


def _unflatten_optimizer(tensors: dict[str, torch.Tensor], meta: dict) -> dict:
    state: dict[str, dict] = {}
    for key, value in tensors.items():
        fqn, _, slot = key.rpartition(SEP)
        state.setdefault(fqn, {})[slot] = value
    for fqn, slots in meta.get("state_extra", {}).items():
        state.setdefault(fqn, {}).update(slots)
    groups = [{k: tuple(v) if k == "betas" else v for k, v in g.items()} for g in meta["param_groups"]]
    return {"state": state, "param_groups": groups}


# --- whole checkpoints --------------------------------------------------------------------


def save_checkpoint(run_dir: str | Path, module: nn.Module, optimizer: torch.optim.Optimizer,
                    trainer_state: dict, is_main: bool = True) -> Path:
    """Write the run's checkpoint. Every process calls it (FSDP gathers the full state);
    only the main one writes."""
    model_sd = get_model_state_dict(module, options=FULL)
    optim_sd = get_optimizer_state_dict(module, optimizer, options=FULL)
    run = Path(run_dir)
    final = run / "checkpoint"
    if not is_main:
        return final
    tmp, old = run / "checkpoint.tmp", run / "checkpoint.old"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for part in PARTS:
        prefix = f"{part}."
        weights = {k[len(prefix):]: v for k, v in model_sd.items() if k.startswith(prefix)}
        if weights:
            save_tensors(weights, tmp / f"{part}.safetensors")
    tensors, meta = _flatten_optimizer(optim_sd)
    save_tensors(tensors, tmp / "optimizer.safetensors")
    (tmp / "optimizer.json").write_text(json.dumps(meta, indent=1) + "\n")
    rng = {"torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        rng |= {f"cuda{i}": s for i, s in enumerate(torch.cuda.get_rng_state_all())}
    save_tensors(rng, tmp / "rng.safetensors")
    (tmp / "trainer.json").write_text(json.dumps(trainer_state, indent=1) + "\n")
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)
    return final


def load_checkpoint(ckpt: Path, module: nn.Module, optimizer: torch.optim.Optimizer | None) -> dict:
    """Restore weights (and the optimiser) from `ckpt` into `module`; returns trainer.json."""
    state = read_json(ckpt / "trainer.json")
    model_sd: dict[str, torch.Tensor] = {}
    inner = getattr(module, "module", module)  # inside a DDP wrapper
    for part in PARTS:
        if getattr(inner, part, None) is not None:
            weights = read_tensors(ckpt / f"{part}.safetensors")
            model_sd |= {f"{part}.{k}": v for k, v in weights.items()}
    try:
        set_model_state_dict(module, model_sd, options=StateDictOptions(full_state_dict=True, strict=True))
    except (RuntimeError, KeyError) as e:
        raise CheckpointError(f"{ckpt}: weights do not match the model ({_short(e)})") from e
    if optimizer is not None:
        osd = _unflatten_optimizer(read_tensors(ckpt / "optimizer.safetensors"),
                                   read_json(ckpt / "optimizer.json"))
        try:
            set_optimizer_state_dict(module, optimizer, optim_state_dict=osd, options=FULL)
        except (RuntimeError, KeyError, ValueError) as e:
            raise CheckpointError(f"{ckpt}: optimizer state does not match ({_short(e)})") from e
    rng = read_tensors(ckpt / "rng.safetensors")
    torch.set_rng_state(rng["torch"])
    return state


def _short(e: Exception) -> str:
    return str(e).splitlines()[0][:300]


# --- for evaluation -----------------------------------------------------------------------


def load_config(run_dir: str | Path) -> DaaConfig:
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise CheckpointError(f"{path}: missing (not a training run folder?)")
    return DaaConfig.from_json(path)


def load_models(run_dir: str | Path, device: str | torch.device = "cpu"):
    """(cfg, gaze_model | None, policy_model | None, normalizer, language) of a run.

    Models come back in eval mode on `device`; a part the run did not train is None.
    `language` is the run's (cached) language encoder.
    """
    from daa.train.modules import build_models  # the models import torch-heavy code

    run = Path(run_dir)
    cfg = load_config(run)
    ckpt = checkpoint_dir(run)
    if ckpt is None:
        raise CheckpointError(f"{run}: no complete checkpoint")
    parts = tuple(p for p in PARTS if (ckpt / f"{p}.safetensors").is_file())
    language, gaze, policy = build_models(cfg, parts)
    for part, model in (("gaze", gaze), ("policy", policy)):
        if model is None:
            continue
        weights = read_tensors(ckpt / f"{part}.safetensors")
        try:
            model.load_state_dict(weights, strict=True)
        except RuntimeError as e:
            raise CheckpointError(f"{ckpt / (part + '.safetensors')}: does not match the "
                                  f"config ({_short(e)})") from e
        model.to(device).eval()
    return cfg, gaze, policy, Normalizer.load(run), language
