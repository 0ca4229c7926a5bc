"""What a run records: a metrics JSON-lines file, TensorBoard events and a plot of the curves.

`metrics.jsonl` has one object per line: `{"kind": "train", "step", "epoch", "lr",
"samples_per_s", "loss": {name: value}}` for every optimiser step and `{"kind": "val",
...}` after every epoch. It is the record the plot and the resume test read. A kill in the
middle of a write leaves a last line without its newline: readers skip it (and a resume
drops it); a damaged line anywhere else is a CheckpointError naming the file and the line.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

from daa.errors import CheckpointError

METRICS = "metrics.jsonl"
PLOT = "curves.png"


def _records(path: Path) -> list[tuple[bytes, dict]]:
    """(line, record) of every complete record of a metrics file, in order (see the module's
    docstring)."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise CheckpointError(f"{path}: cannot read ({e.strerror or e})") from e
    lines = data.split(b"\n")
    partial = lines.pop()  # b"" when the file ends with its newline
    records = [(raw, _record(path, n, raw)) for n, raw in enumerate(lines, start=1) if raw.strip()]
    if partial.strip():
        with contextlib.suppress(CheckpointError):  # else half-written by a kill: skipped
            records.append((partial, _record(path, len(lines) + 1, partial)))
    return records


def _record(path: Path, number: int, raw: bytes) -> dict:
    try:
        r = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{path}: line {number} is damaged ({e})") from e
    step = r.get("step") if isinstance(r, dict) else None
    if not (isinstance(step, int) and not isinstance(step, bool) and isinstance(r.get("kind"), str)):
        raise CheckpointError(f"{path}: line {number} is not a record (an object with a kind "
                              "and an integer step)")
    return r


class RunLog:
    """Appends metrics to `metrics.jsonl` and TensorBoard (main process only)."""

    def __init__(self, run_dir: str | Path, enabled: bool = True, tensorboard: bool = True):
        self.run = Path(run_dir)
        self.enabled = enabled
        self.tb = None
        if enabled and tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(self.run / "tb"))

    def truncate_after(self, step: int) -> None:
        """Drop records past `step` (a run resumed from an earlier checkpoint rewrites them)."""
        path = self.run / METRICS
        if not self.enabled or not path.is_file():
            return
        keep = b"".join(raw + b"\n" for raw, r in _records(path) if r["step"] <= step)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_bytes(keep)
        os.replace(tmp, path)  # a kill now leaves the old file or the new one

    def write(self, record: dict) -> None:
        if not self.enabled:
            return
        with open(self.run / METRICS, "a") as f:
            f.write(json.dumps(record) + "\n")
        if self.tb is not None:
            kind, step = record["kind"], record["step"]
            for name, value in record.get("loss", {}).items():
                self.tb.add_scalar(f"{kind}/{name}", value, step)
            for name in ("lr", "samples_per_s"):
                if name in record:
                    self.tb.add_scalar(f"{kind}/{name}", record[name], step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.flush()
            self.tb.close()
            self.tb = None


def read_metrics(run_dir: str | Path) -> list[dict]:
    path = Path(run_dir) / METRICS
    if not path.is_file():
        return []
    return [r for _, r in _records(path)]


def smooth(values, window: int) -> list[float]:
    """Running mean over the last `window` values (the first ones over what there is)."""
    import numpy as np

    v = np.asarray(values, np.float64)
    c = np.cumsum(np.insert(v, 0, 0.0))
    n = np.minimum(np.arange(1, len(v) + 1), window)
    return list((c[1:] - c[np.arange(1, len(v) + 1) - n]) / n)


def plot_curves(run_dir: str | Path) -> Path | None:
    """`curves.png`: one panel per loss term (and validation metric), linear scale, the
    per-step training losses faint and their running mean over ~2% of the run drawn over
    them, validation values per epoch as points, each panel's range that of the running
    mean after the first 5% of the run and of the validation points; the learning rate in
    the last panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = read_metrics(run_dir)
    if not records:
        return None
    train = [r for r in records if r["kind"] == "train"]
    val = [r for r in records if r["kind"] == "val"]
    names = sorted({k for r in records for k in r.get("loss", {}) if k != "total"},
                   key=lambda k: (k.count("/"), k))
    cols = min(3, len(names) + 1)
    rows = -(-(len(names) + 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    panels = list(axes.flat)
    for ax, name in zip(panels, names, strict=False):
        train_pts = [(r["step"], r["loss"][name]) for r in train if name in r.get("loss", {})]
        if train_pts:
            steps, values = zip(*train_pts, strict=True)
            mean = smooth(values, max(1, len(values) // 50))
            ax.plot(steps, values, lw=0.5, alpha=0.3, color="tab:blue")
            ax.plot(steps, mean, lw=1.2, color="tab:blue", label="train (running mean)")
        pts = [(r["step"], r["loss"][name]) for r in val if name in r.get("loss", {})]
        if pts:
            ax.plot(*zip(*pts, strict=True), "o--", color="tab:orange", label="validation")
        shown = [v for _, v in pts] + (mean[len(mean) // 20:] if train_pts else [])
        if train_pts and shown:  # neither single-step spikes nor the first 5% may flatten the rest
            lo, hi = min(shown), max(shown)
            pad = 0.1 * (hi - lo or abs(hi) or 1.0)
            ax.set_ylim(lo - pad, hi + pad)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("step", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
    lr_ax = panels[len(names)]
    pts = [(r["step"], r["lr"]) for r in train if "lr" in r]
    if pts:
        lr_ax.plot(*zip(*pts, strict=True))
    lr_ax.set_title("learning rate", fontsize=9)
    lr_ax.set_xlabel("step", fontsize=8)
    lr_ax.tick_params(labelsize=7)
    for ax in panels[len(names) + 1:]:
        ax.axis("off")
    fig.tight_layout()
    out = Path(run_dir) / PLOT
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
