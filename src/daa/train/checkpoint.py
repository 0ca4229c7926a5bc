"""Checkpoints of a run: safetensors for every tensor, JSON for everything else.

A run folder holds `config.json` (the `DaaConfig` that made it), the normaliser
(`normalizer.safetensors` + `.json`) and `checkpoint/`:
- `gaze.safetensors`, `policy.safetensors`: weights (and buffers) of the trained models;
- `optimizer.safetensors` (per-parameter AdamW moments, keyed `<param name>::<slot>`) and
  `optimizer.json` (param groups, non-tensor state);
- `rng.safetensors`: the torch generator states;
- `trainer.json`: step, epoch, position in the epoch's order, split, grad-scaler state, and
  `sha256`: the SHA-256 of every `.safetensors` file above, checked whenever one is loaded
  (`load_checkpoint`, `load_models`), so a damaged file is a CheckpointError naming it rather
  than weights that load and are silently wrong. A checkpoint written before has none and
  loads unchecked.
A tensor file may store only what differs from another one (`save_tensors_sharing`): an
ensemble's members share their frozen backbone, so a shipped member keeps its trained
tensors and names the file (and its SHA-256) the others come from.
Nothing is ever unpickled: reading back uses `safetensors` and `json` only. A checkpoint is
written into `checkpoint.tmp/` and swapped in whole, so the last good one survives a crash
(or a non-finite loss) at any point.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file
from torch import nn
from torch.distributed.checkpoint.state_dict import (
    StateDictOptions,
    get_model_state_dict,
    get_optimizer_state_dict,
    set_model_state_dict,
    set_optimizer_state_dict,
)

from daa.checksum import is_sha256, sha256_file, short
from daa.config import DaaConfig, bare_backbones
from daa.data.normalize import Normalizer
from daa.errors import CheckpointError
from daa.outdir import as_created

PARTS = ("gaze", "policy")
FULL = StateDictOptions(full_state_dict=True, cpu_offload=True)
SEP = "::"
CHECKSUMS = "sha256"
"""Key of trainer.json that maps each tensor file's name to its SHA-256."""
SHARED = "daa.shared"
"""safetensors metadata key of a file that leaves out tensors equal to another file's:
JSON {"base": path relative to the file's folder, "sha256": the base's digest, "names": [...]}."""


def save_tensors(tensors: dict[str, torch.Tensor], path: Path) -> None:
    """safetensors file of detached, contiguous CPU copies (shared storage is fine)."""
    save_file({k: v.detach().cpu().contiguous().clone() for k, v in tensors.items()}, str(path))
    as_created(path)


def same_tensor(a: torch.Tensor, b: torch.Tensor) -> bool:
    """Bitwise equal: same dtype, shape and values."""
    return a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b)


def save_tensors_sharing(tensors: dict[str, torch.Tensor], path: Path, base: Path) -> list[str]:
    """Write `tensors` to `path` leaving out those bitwise equal to the same-named tensors
    of the safetensors file `base` (named, with its SHA-256, in the metadata; `read_tensors`
    takes them back from it). Returns the names left out."""
    if base.resolve() == path.resolve():
        raise CheckpointError(f"{path}: a tensor file cannot share tensors with itself")
    theirs = read_tensors(base)
    if _shared_of(base) is not None:
        raise CheckpointError(f"{base}: shares tensors with another file itself; share with that one")
    shared = sorted(k for k, v in tensors.items() if k in theirs and same_tensor(theirs[k], v.detach().cpu()))
    own = {k: v.detach().cpu().contiguous().clone() for k, v in tensors.items() if k not in shared}
    link = {"base": os.path.relpath(base, path.parent), "sha256": sha256_file(base), "names": shared}
    save_file(own, str(path), metadata={SHARED: json.dumps(link)})
    as_created(path)
    return shared


def _shared_of(path: Path) -> dict | None:
    """The SHARED metadata of a safetensors file, or None."""
    with safe_open(str(path), framework="pt") as f:
        text = (f.metadata() or {}).get(SHARED)
    if text is None:
        return None
    try:
        link = json.loads(text)
        ok = (isinstance(link, dict) and isinstance(link.get("base"), str) and is_sha256(link.get("sha256"))
              and isinstance(link.get("names"), list) and all(isinstance(n, str) for n in link["names"]))
    except json.JSONDecodeError:
        ok = False
    if not ok:
        raise CheckpointError(f"{path}: malformed {SHARED} metadata (want base, sha256, names)")
    return link


def read_tensors(path: Path, digest: str | None = None) -> dict[str, torch.Tensor]:
    """The tensors of a safetensors file; with `digest`, only if the file's SHA-256 is it.
    Tensors the file shares with another (`save_tensors_sharing`) come from that one,
    whose SHA-256 must be the one recorded with the link."""
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    if digest is not None:
        verify_file(path, digest)
    try:
        tensors = load_file(str(path))
        link = _shared_of(path)
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"{path}: cannot read ({e})") from e
    if link is None:
        return tensors
    base = path.parent / link["base"]
    if not base.is_file():
        raise CheckpointError(f"{path}: shares tensors with {base}, which is missing")
    verify_file(base, link["sha256"], f"{path}'s {SHARED} metadata")
    try:
        theirs = load_file(str(base))
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"{path}: shares tensors with {base}, which cannot be read ({e})") from e
    missing = [n for n in link["names"] if n not in theirs]
    if missing:
        raise CheckpointError(f"{path}: shares {missing[0]!r} with {base}, which has no such tensor")
    return tensors | {n: theirs[n] for n in link["names"]}


def verify_file(path: Path, digest: str, recorded_in: str = "trainer.json") -> None:
    """CheckpointError naming `path` when its SHA-256 is not `digest` (from `recorded_in`)."""
    try:
        got = sha256_file(path)
    except OSError as e:
        raise CheckpointError(f"{path}: cannot read ({e.strerror or e})") from e
    if got != digest:
        raise CheckpointError(f"{path}: SHA-256 {short(got)}... differs from the "
                              f"{short(digest)}... recorded in {recorded_in} when it was saved: "
                              "the file is damaged")


def recorded_checksums(ckpt: Path, state: dict) -> dict[str, str] | None:
    """trainer.json's file name -> SHA-256 map (None for a checkpoint saved before they
    were recorded); a malformed one is a CheckpointError naming trainer.json."""
    sums = state.get(CHECKSUMS)
    if sums is None:
        return None
    if not isinstance(sums, dict) or not all(
            isinstance(k, str) and is_sha256(v) for k, v in sums.items()):
        raise CheckpointError(f"{ckpt / 'trainer.json'}: {CHECKSUMS} must map file names to "
                              f"SHA-256 digests (64 lowercase hex digits), got {_brief(sums)}")
    return sums


def expected_digest(ckpt: Path, name: str, sums: dict[str, str] | None) -> str | None:
    """The digest a tensor file must have: None if the checkpoint records none at all; a
    checkpoint that records digests must record one for every tensor file it is read from."""
    if sums is None:
        return None
    if name not in sums:
        raise CheckpointError(f"{ckpt / name}: no SHA-256 recorded for it in trainer.json (the "
                              "checkpoint records one for every tensor file it saved)")
    return sums[name]


def read_json(path: Path) -> Any:
    """The JSON document in `path`; a missing, unreadable, non-UTF-8 or invalid (e.g.
    truncated) file is a CheckpointError naming it."""
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise CheckpointError(f"{path}: cannot read ({e.strerror or e})") from e
    except UnicodeDecodeError as e:
        raise CheckpointError(f"{path}: not UTF-8 text (byte {e.start}); damaged?") from e
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path}: not valid JSON ({e.msg}, line {e.lineno} column "
                              f"{e.colno}); truncated or damaged?") from e


def read_json_object(path: Path) -> dict:
    doc = read_json(path)
    if not isinstance(doc, dict):
        raise CheckpointError(f"{path}: not a JSON object (a {type(doc).__name__})")
    return doc


TRAINER_FIELDS = {
    "step": "count", "epoch": "count", "step_in_epoch": "count", "global_batch": "positive",
    "train_episodes": "counts", "val_episodes": "counts", "view_key": "text",
}
"""What resuming needs from trainer.json, by kind of value; `scaler` and `last_val` may be
null or an object."""


def _is_count(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def read_trainer_state(ckpt: Path) -> dict:
    """`ckpt/trainer.json`, checked for every value `daa train --resume` reads."""
    path = ckpt / "trainer.json"
    state = read_json_object(path)
    missing = [k for k in TRAINER_FIELDS if k not in state]
    if missing:
        raise CheckpointError(f"{path}: incomplete, missing {', '.join(missing)} "
                              "(not written by daa train?)")
    checks = {
        "count": (_is_count, "a non-negative integer"),
        "positive": (lambda v: _is_count(v) and v > 0, "a positive integer"),
        "counts": (lambda v: isinstance(v, list) and all(map(_is_count, v)),
                   "a list of episode indices"),
        "text": (lambda v: isinstance(v, str), "a string"),
    }
    for key, kind in TRAINER_FIELDS.items():
        ok, what = checks[kind]
        if not ok(state[key]):
            raise CheckpointError(f"{path}: {key} must be {what}, got {_brief(state[key])}")
    for key in ("scaler", "last_val"):
        if not isinstance(state.get(key), dict | None):
            raise CheckpointError(f"{path}: {key} must be null or an object, got "
                                  f"{_brief(state[key])}")
    recorded_checksums(ckpt, state)
    return state


def read_optimizer_meta(ckpt: Path) -> dict:
    """`ckpt/optimizer.json`: param groups (objects with a `params` list) and `state_extra`."""
    path = ckpt / "optimizer.json"
    meta = read_json_object(path)
    groups = meta.get("param_groups")
    if not isinstance(groups, list) or not all(
            isinstance(g, dict) and isinstance(g.get("params"), list) for g in groups):
        raise CheckpointError(f"{path}: param_groups must be a list of objects, each with a "
                              f"params list; got {_brief(groups)}")
    extra = meta.get("state_extra", {})
    if not isinstance(extra, dict) or not all(isinstance(v, dict) for v in extra.values()):
        raise CheckpointError(f"{path}: state_extra must be an object of objects, got "
                              f"{_brief(extra)}")
    return meta


def check_resumable(ckpt: Path) -> dict:
    """Read and check the checkpoint's JSON files before a resume builds anything; returns
    trainer.json."""
    state = read_trainer_state(ckpt)
    read_optimizer_meta(ckpt)
    return state


def _brief(value: Any) -> str:
    text = json.dumps(value) if value is not None else "nothing"
    return text if len(text) <= 60 else text[:57] + "..."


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
    sums = {p.name: sha256_file(p) for p in sorted(tmp.glob("*.safetensors"))}
    (tmp / "trainer.json").write_text(json.dumps(trainer_state | {CHECKSUMS: sums}, indent=1) + "\n")
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)
    return final


def load_checkpoint(ckpt: Path, module: nn.Module, optimizer: torch.optim.Optimizer | None) -> dict:
    """Restore weights (and the optimiser) from `ckpt` into `module`; returns trainer.json."""
    state = read_json_object(ckpt / "trainer.json")
    sums = recorded_checksums(ckpt, state)

    def read(name: str) -> dict[str, torch.Tensor]:
        return read_tensors(ckpt / name, expected_digest(ckpt, name, sums))

    model_sd: dict[str, torch.Tensor] = {}
    inner = getattr(module, "module", module)  # inside a DDP wrapper
    for part in PARTS:
        if getattr(inner, part, None) is not None:
            weights = read(f"{part}.safetensors")
            model_sd |= {f"{part}.{k}": v for k, v in weights.items()}
    try:
        set_model_state_dict(module, model_sd, options=StateDictOptions(full_state_dict=True, strict=True))
    except (RuntimeError, KeyError) as e:
        raise CheckpointError(f"{ckpt}: weights do not match the model ({_short(e)})") from e
    if optimizer is not None:
        osd = _unflatten_optimizer(read("optimizer.safetensors"), read_optimizer_meta(ckpt))
        try:
            set_optimizer_state_dict(module, optimizer, optim_state_dict=osd, options=FULL)
        except (RuntimeError, KeyError, ValueError) as e:
            raise CheckpointError(f"{ckpt}: optimizer state does not match ({_short(e)})") from e
    rng = read("rng.safetensors")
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


GAZE_LINK = "gaze_run.json"
"""In a policy run trained apart from its gaze predictor: where that predictor's run is."""


def link_gaze_run(run_dir: str | Path, gaze_run: str | Path) -> None:
    """Record in `run_dir` the run whose gaze predictor its policy looks with, relative to
    it, so the pair moves as one folder tree and loads without naming the gaze run."""
    rel = os.path.relpath(Path(gaze_run).resolve(), Path(run_dir).resolve())
    (Path(run_dir) / GAZE_LINK).write_text(json.dumps({"gaze_run": rel}) + "\n")


def linked_gaze_run(run_dir: str | Path) -> Path | None:
    """The gaze run `link_gaze_run` recorded in `run_dir`, or None."""
    link = Path(run_dir) / GAZE_LINK
    if not link.is_file():
        return None
    try:
        return Path(run_dir) / json.loads(link.read_text())["gaze_run"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise CheckpointError(f"{link}: unreadable ({e})") from e


def load_models(run_dir: str | Path, device: str | torch.device = "cpu",
                parts: tuple[str, ...] = PARTS, language=None):
    """(cfg, gaze_model | None, policy_model | None, normalizer, language) of a run.

    Models come back in eval mode on `device`; a part the run did not train, or one not
    in `parts`, is None (neither read nor built). `language` is the run's (cached)
    language encoder: the one given, when the caller already holds one built for the
    run's `cfg.language` (an ensemble's members share it), else a new one.
    """
    from daa.train.modules import build_models  # the models import torch-heavy code

    run = Path(run_dir)
    cfg = load_config(run)
    ckpt = checkpoint_dir(run)
    if ckpt is None:
        raise CheckpointError(f"{run}: no complete checkpoint")
    sums = recorded_checksums(ckpt, read_json_object(ckpt / "trainer.json"))
    parts = tuple(p for p in PARTS if p in parts and (ckpt / f"{p}.safetensors").is_file())
    for part in parts:  # before the models are built: a damaged file costs no build
        name = f"{part}.safetensors"
        digest = expected_digest(ckpt, name, sums)
        if digest is not None:
            verify_file(ckpt / name, digest)
    language, gaze, policy = build_models(bare_backbones(cfg), parts, language)
    for part, model in (("gaze", gaze), ("policy", policy)):
        if model is None:
            continue
        load_weights(model, read_tensors(ckpt / f"{part}.safetensors"), ckpt / f"{part}.safetensors", device)
    return cfg, gaze, policy, Normalizer.load(run), language


def init_from_run(run_dir: str | Path, models: dict[str, torch.nn.Module | None]) -> list[str]:
    """Copy a run's trained weights into freshly built `models` (part name -> model or
    None), exactly; returns the parts copied. Every file is checked against its recorded
    digest first; a part the run lacks, or an architecture that differs, is a
    CheckpointError naming the run, never a silent random init."""
    run = Path(run_dir)
    ckpt = checkpoint_dir(run)
    if ckpt is None:
        raise CheckpointError(f"{run}: no complete checkpoint to initialise from (train.init_from)")
    sums = recorded_checksums(ckpt, read_json_object(ckpt / "trainer.json"))
    copied = []
    for part, model in models.items():
        if model is None:
            continue
        name = f"{part}.safetensors"
        if not (ckpt / name).is_file():
            raise CheckpointError(f"{run}: holds no trained {part} to initialise from (train.init_from)")
        weights = read_tensors(ckpt / name, expected_digest(ckpt, name, sums))
        try:
            model.load_state_dict(weights, strict=True)
        except RuntimeError as e:
            raise CheckpointError(f"{ckpt / name}: does not match this run's {part} "
                                  f"(train.init_from needs the same architecture; {_short(e)})") from e
        copied.append(part)
    return copied


def load_weights(model: torch.nn.Module, weights: dict[str, torch.Tensor], source: Path,
                 device: str | torch.device = "cpu") -> None:
    """`weights` into `model` exactly (strict), then on `device` in eval mode; a mismatch
    is a CheckpointError naming `source`."""
    try:
        model.load_state_dict(weights, strict=True)
    except RuntimeError as e:
        raise CheckpointError(f"{source}: does not match the config ({_short(e)})") from e
    model.to(device).eval()
