"""Annotator checkpoints: weights in safetensors, everything else in JSON (never pickles).

A checkpoint is a folder: `annotator.safetensors` + `annotator.json` (the config that
made the network, the training settings, which episodes were the labelled ones, the step).
`resume.safetensors` + `resume.json` hold the optimiser state for resuming. Files are
written under a temporary name and renamed, so a checkpoint is never half written.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from daa.config import AnnotatorConfig
from daa.errors import CheckpointError, ConfigError
from daa.models.annotator import Annotator
from daa.outdir import as_created

KIND = "daa-annotator"
WEIGHTS = "annotator.safetensors"
META = "annotator.json"
RESUME_WEIGHTS = "resume.safetensors"
RESUME_META = "resume.json"


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".tmp-{path.name}.{os.getpid()}")
    write(tmp)
    os.replace(tmp, path)


def save_json(path: Path, data: dict) -> None:
    _atomic(path, lambda p: p.write_text(json.dumps(data, indent=1) + "\n"))


def save_tensors(path: Path, tensors: dict[str, torch.Tensor]) -> None:
    tensors = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
    _atomic(path, lambda p: (save_file(tensors, str(p)), as_created(p)))


def read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as e:
        raise CheckpointError(f"{path}: not found") from e
    except (OSError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{path}: not readable JSON ({e})") from e


def read_tensors(path: Path) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise CheckpointError(f"{path}: not found")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError) as e:
        raise CheckpointError(f"{path}: not a readable safetensors file ({e})") from e


def config_from_dict(d: dict, where: str) -> AnnotatorConfig:
    """Strict: an unknown key is an error, so a checkpoint never half-loads."""
    from daa.config import dataclass_from_dict

    try:
        return dataclass_from_dict(AnnotatorConfig, d, "annotator")
    except ConfigError as e:
        raise CheckpointError(f"{where}: {e}") from e


def save_annotator(folder: str | Path, model: Annotator, meta: dict) -> Path:
    """Write weights and `meta` (plus the model config) into `folder`; returns the folder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    from dataclasses import asdict

    save_tensors(folder / WEIGHTS, model.state_dict())
    save_json(folder / META, {"kind": KIND, "annotator": asdict(model.cfg), **meta})
    return folder


def load_annotator(path: str | Path, device: str | torch.device = "cpu") -> tuple[Annotator, dict]:
    """(model in eval mode, its JSON metadata) from a checkpoint folder or its JSON file."""
    path = Path(path)
    folder = path.parent if path.suffix in (".json", ".safetensors") else path
    if not folder.is_dir():
        raise CheckpointError(f"{folder}: annotator checkpoint folder not found")
    meta = read_json(folder / META)
    if meta.get("kind") != KIND:
        raise CheckpointError(f"{folder / META}: not an annotator checkpoint (kind {meta.get('kind')!r})")
    cfg = config_from_dict(meta.get("annotator", {}), str(folder / META))
    model = Annotator(cfg)
    weights = read_tensors(folder / WEIGHTS)
    own = model.state_dict()
    missing = [k for k in own if k not in weights]
    extra = [k for k in weights if k not in own]
    if missing or extra:
        k = (missing or extra)[0]
        raise CheckpointError(f"{folder / WEIGHTS}: does not match the config "
                              f"({'lacks' if missing else 'has unknown'} {k})")
    wrong = [k for k in own if own[k].shape != weights[k].shape]
    if wrong:
        k = wrong[0]
        raise CheckpointError(f"{folder / WEIGHTS}: {k} has shape {tuple(weights[k].shape)}, "
                              f"the config needs {tuple(own[k].shape)}")
    model.load_state_dict(weights)
    return model.to(device).eval(), meta


def optimizer_tensors(opt: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict]:
    """An optimiser's state as flat tensors (safetensors) plus its param groups (JSON)."""
    sd = opt.state_dict()
    tensors = {}
    for idx, state in sd["state"].items():
        for name, value in state.items():
            tensors[f"{idx}.{name}"] = torch.as_tensor(value)
    return tensors, {"param_groups": sd["param_groups"]}


def load_optimizer(opt: torch.optim.Optimizer, tensors: dict[str, torch.Tensor], groups: dict) -> None:
    state: dict[int, dict] = {}
    for key, value in tensors.items():
        idx, name = key.split(".", 1)
        state.setdefault(int(idx), {})[name] = value
    opt.load_state_dict({"state": state, "param_groups": groups["param_groups"]})
