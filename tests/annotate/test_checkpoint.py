"""Annotator checkpoints: what a folder holds loads back as the network that wrote it."""

from __future__ import annotations

import json

import torch

from daa.annotate.checkpoint import META, load_annotator, save_annotator
from daa.config import LEGACY_BACKBONE_KEYS, annotator_preset
from daa.models.annotator import Annotator


def _outputs(model: Annotator) -> torch.Tensor:
    cfg = model.cfg
    g = torch.Generator().manual_seed(0)
    fovea = torch.randint(0, 256, (1, 5, 3, cfg.fovea.size, cfg.fovea.size), generator=g,
                          dtype=torch.uint8)
    with torch.no_grad():
        return model(fovea=fovea, frames=torch.arange(5)[None])


def test_a_checkpoint_written_before_the_nested_backbone_still_loads(tmp_path):
    torch.manual_seed(0)
    model = Annotator(annotator_preset("tiny")).eval()
    save_annotator(tmp_path, model, {"step": 3})
    meta = json.loads((tmp_path / META).read_text())
    nested = meta["annotator"].pop("backbone")  # rewrite it as the old flat fields
    meta["annotator"] |= {old: nested[new] for old, new in LEGACY_BACKBONE_KEYS.items()}
    (tmp_path / META).write_text(json.dumps(meta))

    loaded, saved = load_annotator(tmp_path)
    assert loaded.cfg == model.cfg and saved["step"] == 3
    assert torch.equal(_outputs(loaded), _outputs(model))
