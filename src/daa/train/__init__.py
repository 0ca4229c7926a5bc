"""Training: the paper's recipe for the gaze predictor and the policy, checkpoints that
resume exactly, and DDP/FSDP scale-out. `train(...)` is the entry point; the evaluation
side loads a run with `daa.train.checkpoint.load_models(run_dir)`."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the trainer imports torch and the models; import it only when used
    from daa.train.trainer import RunResult, train

__all__ = ["RunResult", "train"]


def __getattr__(name: str):
    if name in __all__:
        from daa.train import trainer

        return getattr(trainer, name)
    raise AttributeError(name)
