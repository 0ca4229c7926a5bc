"""`--out` of `daa train`, `eval`, `generate`, `teleop` (and `daa dataset sample`'s folder) that cannot be a writable folder is
one line naming the path, before any work (nothing is trained, simulated or read)."""

import os

import pytest

from daa.cli import main
from daa.errors import ConfigError
from daa.outdir import prepare_out_dir


def commands(tmp_path, out):
    return {
        "train": ["train", "all", "--data", str(tmp_path / "no-data"), "--out", str(out), "--no-progress"],
        "eval": ["eval", "--agent", "expert", "--tasks", "grasp", "--episodes", "1", "--no-progress",
                 "--out", str(out)],
        "generate": ["generate", "--tasks", "grasp", "--episodes", "0", "--out", str(out)],
        "teleop": ["teleop", "--tasks", "grasp", "--out", str(out)],
        "sample": ["dataset", "sample", str(out)],
    }


def named(command: str) -> str:
    """How a command's error names its output folder."""
    return "dataset sample" if command == "sample" else "--out"


def bad_outs(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("mine\n")
    return {
        "under a file": (f / "sub" / "dir", f"{f} is a file, not a folder"),
        "a file": (f, "is a file, not a folder"),
        "name too long": (tmp_path / ("x" * 300), "File name too long"),
    }


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("daa: error: ") and "internal" not in err, err
    return lines[0]


@pytest.mark.parametrize("case", ["under a file", "a file", "name too long"])
@pytest.mark.parametrize("command", ["train", "eval", "generate", "teleop", "sample"])
def test_an_out_that_cannot_be_a_folder_is_one_line_naming_it(command, case, tmp_path, capsys):
    out, why = bad_outs(tmp_path)[case]
    assert main(commands(tmp_path, out)[command]) == 1
    line = one_line(capsys)
    assert f"{named(command)} {out}" in line and why in line, line
    assert (tmp_path / "a-file").read_text() == "mine\n"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
@pytest.mark.parametrize("command", ["train", "eval", "generate", "teleop", "sample"])
def test_an_out_in_a_read_only_folder_is_one_line_naming_it(command, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        for out in (ro, ro / "new"):
            assert main(commands(tmp_path, out)[command]) == 1
            line = one_line(capsys)
            assert f"{named(command)} {out}" in line and "Permission denied" in line, line
    finally:
        ro.chmod(0o755)


def test_prepare_out_dir_makes_the_folder_and_leaves_it_empty(tmp_path):
    out = tmp_path / "a" / "b"
    assert prepare_out_dir(out) == out
    assert out.is_dir() and list(out.iterdir()) == []
    assert prepare_out_dir(out) == out  # an existing folder is fine


def test_prepare_out_dir_names_the_flag(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(ConfigError, match=r"^--views-dir .*f is a file, not a folder"):
        prepare_out_dir(tmp_path / "f" / "x", "--views-dir")
    with pytest.raises(ConfigError, match="empty"):
        prepare_out_dir("")
    link = tmp_path / "dangling"
    link.symlink_to(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="not a folder"):
        prepare_out_dir(link / "x")


@pytest.mark.parametrize("command", ["train", "eval", "generate", "teleop", "sample"])
def test_an_out_where_no_file_can_be_made_is_one_line_naming_it(command, tmp_path, capsys,
                                                                monkeypatch):
    """What a read-only folder does when the tests run as root (who may write anywhere)."""
    import daa.outdir

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(daa.outdir.tempfile, "TemporaryFile", refuse)
    out = tmp_path / "ro"
    assert main(commands(tmp_path, out)[command]) == 1
    line = one_line(capsys)
    assert f"{named(command)} {out}: cannot write there (Permission denied)" in line, line


def test_results_and_tensor_files_get_the_mode_the_umask_gives(tmp_path):
    """safetensors and mkstemp write 0600; what daa writes a lab's group can read."""
    import torch

    from daa.eval.results import save_results
    from daa.train.checkpoint import save_tensors

    old = os.umask(0o022)
    try:
        save_tensors({"w": torch.zeros(2)}, tmp_path / "w.safetensors")
        path = save_results(tmp_path / "eval", [], {})
    finally:
        os.umask(old)
    assert oct((tmp_path / "w.safetensors").stat().st_mode & 0o777) == oct(0o644)
    assert oct(path.stat().st_mode & 0o777) == oct(0o644)
