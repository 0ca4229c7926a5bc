"""Paths that come from a dataset's own metadata stay inside the dataset.

`meta/info.json` names its files with format templates (`data_path`, `video_path`) that
the reader fills with numbers from `meta/episodes`. Both files are data, possibly hostile:
`str.format` on an unchecked template follows attribute and index access
(`{chunk_index.__class__.__mro__}`), and an absolute or `../` template, or a symlink, leads
out of the dataset (`/etc/passwd`, `/dev/zero`). So a template is parsed first and may use
only the fields the reader fills, each with a plain integer format; the filled path is
checked again; and a file is opened only once it resolves, symlinks followed, to a regular
file under the dataset root. Every refusal is a DatasetError naming the file and the value.
"""

from __future__ import annotations

import re
import string
from pathlib import Path, PurePosixPath

from daa.errors import MissingFileError, SchemaError, UnsafePathError

TEMPLATE_FIELDS: dict[str, dict[str, type]] = {
    "data_path": {"chunk_index": int, "file_index": int},
    "video_path": {"video_key": str, "chunk_index": int, "file_index": int},
}
"""The fields the reader fills into each path template of info.json: LeRobot v3.0's (v2.1's
`episode_chunk` / `episode_index` belong to a codebase version this reader refuses)."""
INT_FORMAT = re.compile(r"0?([1-9][0-9]?)?d?")
"""Format specs allowed for an integer field: decimal, optionally zero-padded, at most 99
wide (`03d`, `03`, `d`, none). No fill, sign or alignment, and no width that would build a
gigabyte-long name."""


def check_template(template, name: str, where: Path) -> str:
    """`template`, the value of info.json's `name` (in file `where`), if it is safe to fill.

    Safe: a non-empty relative path without `..` whose fields are those the reader fills
    (TEMPLATE_FIELDS), integers with a plain format and strings with none. Checked when the
    metadata is loaded, so a bad template is refused before any file is looked for."""
    bad = f"{name} {template!r}"
    if not isinstance(template, str) or not template:
        raise SchemaError(where, f"{bad} is not a path template (a non-empty string)")
    if _leaves_root(template):
        raise SchemaError(where, f"{bad} leads out of the dataset (absolute or '..')")
    try:
        parsed = list(string.Formatter().parse(template))
    except ValueError as e:
        raise SchemaError(where, f"{bad} is not a valid template ({e})") from e
    fields = TEMPLATE_FIELDS[name]
    for _, field, spec, conversion in parsed:
        if field is None:
            continue
        if field not in fields:
            kind = "positional field" if field == "" or field.isdigit() else "field"
            raise SchemaError(
                where, f"{bad}: {kind} {{{field}}} is not one of {', '.join(fields)}"
            )
        plain = INT_FORMAT.fullmatch(spec) if fields[field] is int else spec == ""
        if conversion is not None or not plain:
            allowed = "a plain integer format such as :03d" if fields[field] is int else "no format"
            raise SchemaError(where, f"{bad}: {{{field}}} takes {allowed}")
    return template


def fill_template(root: Path, template: str, where: Path, **fields) -> Path:
    """`root / template` filled with `fields`, for a template check_template accepted.

    The filled path is checked again (a field value could hold a `/..`); `where` names the
    metadata file for the error. The file itself is checked when opened (confined_file)."""
    relative = template.format(**fields)
    if _leaves_root(relative):
        raise UnsafePathError(where, f"path {relative!r} from {template!r} leads out of the dataset")
    return root / relative


def confined_file(root: Path, path: Path) -> Path:
    """`path` if it is a regular file inside `root` once symlinks are followed.

    MissingFileError when it is absent; UnsafePathError when it resolves outside the root (a
    symlink out of the dataset) or is not a regular file (a folder, a FIFO that would block a
    read, a device such as /dev/zero that never ends)."""
    real = path.resolve()
    if not real.is_relative_to(root.resolve()):
        raise UnsafePathError(path, f"resolves to {real}, outside the dataset {root}")
    if not real.exists():
        raise MissingFileError(path, "file not found")
    if not real.is_file():
        raise UnsafePathError(path, "not a regular file")
    return path


def _leaves_root(relative: str) -> bool:
    """Whether a relative path names something outside the folder it is relative to."""
    path = PurePosixPath(relative)
    return path.is_absolute() or ".." in path.parts
