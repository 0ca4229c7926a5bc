"""The annotator as the controller's online mode source (`daa.eval.controller.ModeSource`).

At test time there is no episode to look at as a whole: each control step brings one new
frame, and the annotator's causal mode gives p(local) from it and the frames before.
`AnnotatorModeSource.step(frame)` crops the fovea around the gaze the controller uses this
step, exactly as the training views did, and advances an `AnnotatorStream`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from daa.annotate.predict import frames_to_sample
from daa.data.schema import GAZE, IMAGE_LEFT
from daa.errors import SchemaError
from daa.models.annotator import Annotator, AnnotatorStream


class AnnotatorModeSource:
    """`reset()` at the start of an episode; `step(frame) -> p(local)` once per control step.

    `frame` holds `observation.images.left` (H, W, 3) uint8 and `gaze` (4,); a lost gaze
    (NaN) keeps the last valid one (the image centre before any).
    """

    def __init__(self, model: Annotator):
        self.model = model.eval()
        self.stream = AnnotatorStream(self.model)
        self.last_gaze = np.full(4, 0.5, np.float32)

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str | None = "auto") -> AnnotatorModeSource:
        from daa.annotate.checkpoint import load_annotator
        from daa.train.distributed import pick_device

        model, _ = load_annotator(path, pick_device(device or "auto"))
        return cls(model)

    def reset(self) -> None:
        self.stream.reset()
        self.last_gaze = np.full(4, 0.5, np.float32)

    def step(self, frame: dict[str, np.ndarray]) -> float:
        if IMAGE_LEFT not in frame:
            raise SchemaError(None, f"annotator mode source needs {IMAGE_LEFT} in the frame")
        left = np.asarray(frame[IMAGE_LEFT])
        if left.ndim != 3 or left.shape[-1] != 3:
            raise SchemaError(None, f"{IMAGE_LEFT} has shape {left.shape}, expected (H, W, 3)")
        gaze = np.asarray(frame.get(GAZE, self.last_gaze), np.float32).reshape(4)
        if np.isfinite(gaze[:2]).all():
            self.last_gaze = gaze
        sample = frames_to_sample(self.model, left[None], self.last_gaze[None])
        dev = next(self.model.parameters()).device

        def one(key):
            x = sample.get(key)
            return None if x is None else x.to(dev)

        with torch.no_grad():
            p = self.stream.step(one("fovea"), one("global_view"), one("gaze"))
        return float(p[0])
