import os
import subprocess
import sys

import numpy as np
import pytest
from safetensors.numpy import load_file

from daa.train import train
from daa.train.metrics import read_metrics

BUFFERS = ("running_mean", "running_var", "num_batches_tracked")


def train_losses(run):
    return [r["loss"] for r in read_metrics(run) if r["kind"] == "train"]


def test_two_gloo_processes_match_one_process_accumulating_two_micro_batches(
    make_config, small_overrides, dataset, tmp_path
):
    """DDP averages the gradients of 2 micro-batches; one process accumulating the same 2
    micro-batches must give the same losses and weights (BatchNorm running statistics
    aside: DDP keeps rank 0's)."""
    one = train(make_config("train.val_frac=0.0", "train.grad_accum=2"), dataset,
                tmp_path / "one", "all", max_steps=3, progress=False, tensorboard=False)
    args = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
            "-m", "daa.cli", "train", "all", "--data", str(dataset), "--out", str(tmp_path / "two"),
            "--device", "cpu", "--no-progress", "--train-steps", "3"]
    for item in small_overrides + ["train.val_frac=0.0", "train.batch_size=2"]:
        args += ["--set", item]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = train_losses(tmp_path / "one"), train_losses(tmp_path / "two")
    assert len(a) == len(b) == one.steps == 3
    for la, lb in zip(a, b, strict=True):
        assert la.keys() == lb.keys()
        assert np.allclose([la[k] for k in la], [lb[k] for k in la], rtol=1e-4, atol=1e-6), (la, lb)
    for part in ("gaze", "policy"):
        wa = load_file(str(tmp_path / "one" / "checkpoint" / f"{part}.safetensors"))
        wb = load_file(str(tmp_path / "two" / "checkpoint" / f"{part}.safetensors"))
        assert wa.keys() == wb.keys()
        for k in wa:
            if not k.endswith(BUFFERS):
                assert np.allclose(wa[k], wb[k], rtol=1e-4, atol=1e-5), k


def test_pick_device_takes_cuda_where_there_is_one_and_names_a_bad_flag():
    import torch

    from daa.errors import ConfigError
    from daa.train.distributed import pick_device

    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert pick_device().type == pick_device("auto").type == expected
    assert pick_device("cpu") == torch.device("cpu")
    with pytest.raises(ConfigError, match="--device 'bogus'"):
        pick_device("bogus")
