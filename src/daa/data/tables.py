"""Arrow conversions between stacked numpy frames and LeRobot's parquet column types.

Vectors are `fixed_size_list<float>[D]`, shape-(1,) features plain scalars, lossless images
and depth maps LeRobot's `{bytes, path}` struct holding a PNG (16-bit for depth; older
datasets' depth: nested fixed-size lists of uint16).
"""

from __future__ import annotations

import io
import json

import numpy as np
import pyarrow as pa
from PIL import Image

from daa.data.schema import BOOKKEEPING, Feature, Schema

IMAGE_TYPE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])


def encode_png(img: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def decode_png(data: bytes) -> np.ndarray:
    """Any image PIL reads (LeRobot writes depth as TIFF) as numpy; 16-bit gray may come as int32."""
    return np.asarray(Image.open(io.BytesIO(data)))


def _as_png(feat: Feature) -> bool:
    return feat.kind == "image" or (feat.kind == "depth" and not feat.array)


def to_arrow(feat: Feature, values: np.ndarray) -> pa.Array:
    """One feature over an episode, (T, *shape), as its parquet column."""
    t = len(values)
    if _as_png(feat):
        return pa.array([{"bytes": encode_png(v), "path": None} for v in values], type=IMAGE_TYPE)
    if feat.shape == (1,):
        return pa.array(values.reshape(t))
    flat = pa.array(values.reshape(-1))
    for size in reversed(feat.shape):
        flat = pa.FixedSizeListArray.from_arrays(flat, size)
    return flat


def arrow_type(feat: Feature) -> pa.DataType:
    """The type of a feature's parquet column as `to_arrow` makes it (read back, a list's
    item is called `element`: cast to this, a copied table is the one written)."""
    return to_arrow(feat, np.zeros((0, *feat.shape), feat.dtype)).type


def from_arrow(feat: Feature, column: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """A parquet column back to stacked numpy (T, *shape) in the feature's dtype."""
    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    t = len(column)
    if _as_png(feat):
        imgs = [decode_png(v["bytes"]).reshape(feat.shape) for v in column.to_pylist()]
        if not imgs:
            return np.zeros((0, *feat.shape), feat.dtype)
        return np.stack(imgs).astype(feat.dtype, copy=False)  # exact: PNG is lossless
    values = column
    while pa.types.is_fixed_size_list(values.type) or pa.types.is_list(values.type):
        values = values.flatten()
    arr = values.to_numpy(zero_copy_only=False)
    return arr.astype(feat.dtype, copy=False).reshape(t, *feat.shape)


def hf_type(feat_info: dict) -> dict:
    """The `datasets` feature description LeRobot leaves in a parquet's `huggingface` metadata."""
    dtype, shape = feat_info["dtype"], tuple(feat_info["shape"])
    if dtype == "image":
        return {"_type": "Image"}
    if shape == (1,):
        return {"dtype": dtype, "_type": "Value"}
    if len(shape) == 1:
        return {"feature": {"dtype": dtype, "_type": "Value"}, "length": shape[0], "_type": "List"}
    return {"shape": list(shape), "dtype": dtype, "_type": f"Array{len(shape)}D"}


def hf_metadata(schema: Schema) -> dict[bytes, bytes]:
    feats = {k: f.lerobot_info() for k, f in schema.features.items() if f.kind != "video"}
    feats.update({k: {"dtype": d, "shape": list(s)} for k, (d, s) in BOOKKEEPING.items()})
    return {
        b"huggingface": json.dumps(
            {"info": {"features": {k: hf_type(v) for k, v in feats.items()}}}
        ).encode()
    }


def tasks_table(tasks: list[str]) -> pa.Table:
    """`meta/tasks.parquet` as pandas writes it: a `task_index` column indexed by `task`."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    table = pa.table(
        {
            "task_index": pa.array(range(len(tasks)), pa.int64()),
            "task": pa.array(tasks, pa.string()),
        }
    )
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
