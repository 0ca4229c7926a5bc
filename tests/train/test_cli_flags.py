"""Bad `daa train` / `daa views` flags are one line naming the flag, before anything is built:
the dataset path does not exist, so an error about anything else shows the flag was checked
first."""

import pytest
import torch

from daa.cli import main
from daa.errors import ConfigError
from daa.train import train
from daa.train.distributed import check_device


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("daa: error: ") and "internal" not in err, err
    return lines[0]


def train_args(tmp_path, *extra):
    return ["train", "all", "--data", str(tmp_path / "no-data"), "--out", str(tmp_path / "run"),
            "--no-progress", *extra]


@pytest.mark.parametrize("value", ["-1", "-8"])
def test_train_refuses_negative_workers(value, tmp_path, capsys):
    assert main(train_args(tmp_path, "--workers", value)) == 1
    line = one_line(capsys)
    assert "--workers" in line and value in line
    assert not (tmp_path / "run").exists()


def test_views_refuses_negative_workers(tmp_path, capsys):
    assert main(["views", "--data", str(tmp_path / "no-data"), "--workers", "-1"]) == 1
    assert "--workers" in one_line(capsys)


@pytest.mark.parametrize("device", ["bogus", "cuda:x", "gpu", "cpu:-1", "meta", ""])
def test_train_refuses_a_device_that_is_none(device, tmp_path, capsys):
    assert main(train_args(tmp_path, "--device", device)) == 1
    line = one_line(capsys)
    assert "--device" in line and repr(device) in line and "cpu, cuda or cuda:N" in line
    assert not (tmp_path / "run").exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_train_refuses_cuda_without_cuda(tmp_path, capsys):
    assert main(train_args(tmp_path, "--device", "cuda")) == 1
    assert "--device 'cuda'" in (line := one_line(capsys)) and "CUDA is not available" in line


def test_a_gpu_index_beyond_the_gpus_is_refused():
    with pytest.raises(ConfigError, match="cuda:99"):
        check_device("cuda:99")


def test_good_devices_pass():
    assert check_device("cpu") == torch.device("cpu")
    assert check_device(None) is None


def test_the_library_refuses_negative_workers_and_bad_devices(make_config, tmp_path):
    with pytest.raises(ConfigError, match="num_workers"):
        train(make_config(), tmp_path / "no-data", tmp_path / "run", num_workers=-1)
    with pytest.raises(ConfigError, match="bogus"):
        train(make_config(), tmp_path / "no-data", tmp_path / "run", device="bogus")
    assert not (tmp_path / "run").exists()


def test_a_failed_run_leaves_no_empty_out_folder(tmp_path, capsys):
    assert main(train_args(tmp_path)) == 1  # the dataset does not exist
    assert "no-data" in one_line(capsys)
    assert not (tmp_path / "run").exists()


def test_resume_refuses_a_set_that_differs_from_the_run_instead_of_ignoring_it(tmp_path, capsys):
    from daa.config import preset

    run = tmp_path / "run"
    run.mkdir()
    preset("tiny").override(["train.batch_size=4"]).to_json(run / "config.json")
    assert main(train_args(tmp_path, "--resume", "--set", "train.batch_size=2")) == 1
    line = one_line(capsys)
    assert "train.batch_size = 4" in line and "--set train.batch_size=2 would be ignored" in line
    # the same value again (the same command line with --resume) passes on to the resume itself
    assert main(train_args(tmp_path, "--resume", "--set", "train.batch_size=4")) == 1
    assert "nothing to resume" in one_line(capsys)


def test_train_refuses_an_init_from_that_is_no_run(tmp_path, capsys):
    (tmp_path / "not-a-run").mkdir()
    assert main(train_args(tmp_path, "--init-from", str(tmp_path / "not-a-run"))) == 1
    line = one_line(capsys)
    assert "--init-from" in line and "not-a-run" in line
    assert not (tmp_path / "run").exists()


def test_a_resume_holds_the_run_to_its_ablation(tmp_path, capsys):
    """`--ablation no-dual` is `--set policy.dual_action=false`: resuming a DAA run with it
    is refused like any --set that differs from the run."""
    from daa.config import preset

    run = tmp_path / "run"
    run.mkdir()
    preset("tiny").to_json(run / "config.json")
    assert main(train_args(tmp_path, "--resume", "--ablation", "no-dual")) == 1
    assert "policy.dual_action = True" in one_line(capsys)
