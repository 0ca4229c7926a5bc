"""The results directory of an evaluation: `results.json`, `videos/`, `figures/`, `report.md`.

`results.json` holds every episode (so any table can be recomputed) and the summary the
runner computed from them (so a reader needs no code). It is written atomically, so an
interrupted evaluation never leaves half a file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from daa.errors import DatasetError
from daa.eval.metrics import EpisodeResult, summarize
from daa.outdir import as_created

RESULTS_FILE = "results.json"
FORMAT = 1


def save_results(out_dir: str | Path, episodes: list[EpisodeResult], meta: dict,
                 stages: dict | None = None) -> Path:
    """Write `out_dir/results.json` (episodes, meta, summary, failure stages); returns its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "format": FORMAT,
        "meta": meta,
        "summary": summarize(episodes),
        "stages": stages or {},
        "episodes": [e.to_dict() for e in episodes],
    }
    fd, tmp = tempfile.mkstemp(prefix=".results-", suffix=".json", dir=out)
    as_created(tmp)
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, indent=1, allow_nan=False, default=_jsonable)
        f.write("\n")
    path = out / RESULTS_FILE
    os.replace(tmp, path)
    return path


def load_results(out_dir: str | Path) -> tuple[list[EpisodeResult], dict]:
    """(episodes, meta) from `out_dir/results.json`; DatasetError naming the file if unreadable."""
    path = Path(out_dir) / RESULTS_FILE
    if not path.is_file():
        raise DatasetError(path, "no evaluation results here (run `daa eval ... --out DIR` first)")
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise DatasetError(path, f"cannot read results: {e}") from e
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or "episodes" not in doc:
        raise DatasetError(path, f"not a results file of format {FORMAT}")
    try:
        episodes = [EpisodeResult.from_dict(e) for e in doc["episodes"]]
    except (TypeError, ValueError) as e:
        raise DatasetError(path, f"bad episode entry: {e}") from e
    return episodes, dict(doc.get("meta", {}))


def _jsonable(x):
    """numpy scalars and paths into plain JSON values."""
    if hasattr(x, "item"):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")
