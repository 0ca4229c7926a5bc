"""The tables under `meta/` that index a dataset: `meta/episodes` and `meta/tasks.parquet`.

Only committed episodes count: the first `total_episodes` rows of `meta/episodes` (see
daa.data.writer). That count comes from `meta/info.json` and is checked against the rows the
files actually hold before anything is sized by it.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from daa.data import layout
from daa.data.confine import confined_file
from daa.data.schema import EPISODE_INDEX
from daa.errors import CorruptFileError, MissingFileError, SchemaError

FRAME_COUNTS = ("length", "dataset_from_index", "dataset_to_index")
"""Columns of an episode row that count frames: each must be a non-negative integer."""


def read_episode_rows(root: Path, total_episodes: int, with_stats: bool = True) -> list[dict]:
    """The first `total_episodes` rows of `meta/episodes`, ordered by episode index.

    `total_episodes` comes from info.json: it is checked against the rows the files hold
    (their parquet footers) before anything is read or sized by it. `with_stats=False` skips
    the `stats/...` columns (most of the table's bytes)."""
    folder = root / layout.EPISODES_DIR
    paths = [confined_file(root, p) for p in sorted(folder.glob("*/*.parquet"))]
    if total_episodes and not paths:
        raise MissingFileError(folder, "no episodes parquet file")
    _check_episode_count(root, paths, total_episodes)
    rows: list[dict] = []
    for path in paths:
        if len(rows) >= total_episodes:
            break
        columns = None
        if not with_stats:
            try:
                names = pq.read_schema(path).names
            except (pa.ArrowException, OSError) as e:
                raise CorruptFileError(path, f"cannot read parquet ({e})") from e
            columns = [n for n in names if not n.startswith("stats/")]
        rows += layout.read_parquet(path, columns=columns).to_pylist()
    return _committed_rows(folder, rows, total_episodes)


def _check_episode_count(root: Path, paths: list[Path], total_episodes: int) -> None:
    """Refuse a `total_episodes` larger than the rows of the episodes files (read from their
    footers, stopping once enough are found): a billion there must not size a list."""
    held = 0
    for path in paths:
        if held >= total_episodes:
            return
        try:
            held += pq.read_metadata(path).num_rows
        except (pa.ArrowException, OSError) as e:
            raise CorruptFileError(path, f"cannot read parquet ({e})") from e
    if held < total_episodes:
        raise CorruptFileError(
            root / layout.INFO_PATH,
            f"total_episodes {total_episodes} but {layout.EPISODES_DIR} holds {held} rows",
        )


def _committed_rows(folder: Path, rows: list[dict], total_episodes: int) -> list[dict]:
    """Rows of episodes 0..total_episodes-1 in order, each once, with integer frame counts.

    Rows past the count are a dead writer's uncommitted episodes and are dropped."""
    for r in rows:
        if not layout.is_count(r.get(EPISODE_INDEX)):
            raise CorruptFileError(
                folder, f"{EPISODE_INDEX} {r.get(EPISODE_INDEX)!r} is not a non-negative integer"
            )
    rows = [r for r in rows if r[EPISODE_INDEX] < total_episodes]
    rows.sort(key=lambda r: r[EPISODE_INDEX])
    if len(rows) != total_episodes or any(r[EPISODE_INDEX] != i for i, r in enumerate(rows)):
        raise CorruptFileError(
            folder, f"episodes table does not hold episodes 0..{total_episodes - 1}"
        )
    for r in rows:
        for key in FRAME_COUNTS:
            if not layout.is_count(r.get(key)):
                raise CorruptFileError(
                    folder, f"episode {r[EPISODE_INDEX]}: {key} {r.get(key)!r} is not a "
                    "non-negative integer"
                )
    return rows


def read_tasks(root: Path) -> list[str]:
    """The instructions of `meta/tasks.parquet` in task_index order ([] without the file)."""
    path = root / layout.TASKS_PATH
    if not path.exists():
        return []
    confined_file(root, path)
    table = layout.read_parquet(path)
    if "task" not in table.column_names or "task_index" not in table.column_names:
        raise SchemaError(path, "needs columns task and task_index")
    pairs = sorted(zip(table["task_index"].to_pylist(), table["task"].to_pylist(), strict=True))
    if [i for i, _ in pairs] != list(range(len(pairs))):
        raise CorruptFileError(path, "task_index is not 0..n-1")
    return [t for _, t in pairs]
