"""The policy server's wire format: msgpack maps over websocket binary messages.

Arrays travel as `{"__nd__": True, "dtype", "shape", "data"}` with their raw bytes, so a
target or an image arrives bit for bit (a remote policy must act as the in-process one);
images may instead travel as JPEG (`{"__jpeg__": ...}`), smaller and lossy. Every
message is a map with a `type`:

    client -> server                               server -> client
    reset  {instruction, calibration, seed,        ready  {agent, controller}
            controller (ControllerConfig fields)}
    step   {id, obs: {key: array}}                 step   {id, target, gaze, mode,
                                                           replanned, latency_s, p_local}
                                                   error  {message}
"""

from __future__ import annotations

import io
from typing import Any

import msgpack
import numpy as np

from daa.errors import DaaError

VERSION = 1
"""Sent in `ready`; a client refuses a server that speaks another."""

IMAGE_KEYS = ("observation.images.left", "observation.images.right")


class ProtocolError(DaaError):
    """A message that does not follow this module's format."""


def _encode_array(a: np.ndarray) -> dict:
    a = np.ascontiguousarray(a)
    return {"__nd__": True, "dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


def _encode_jpeg(a: np.ndarray, quality: int) -> dict:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(a)).save(buf, format="JPEG", quality=quality)
    return {"__jpeg__": buf.getvalue()}


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return _encode_array(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot send a {type(obj).__name__}")


def _decode_object(obj: dict) -> Any:
    if obj.get("__nd__") is True:
        try:
            dtype = np.dtype(obj["dtype"])
            if dtype.hasobject:
                raise ProtocolError("object arrays are not accepted")
            shape = tuple(int(n) for n in obj["shape"])
            return np.frombuffer(obj["data"], dtype=dtype).reshape(shape).copy()
        except (KeyError, TypeError, ValueError) as e:
            raise ProtocolError(f"malformed array: {e}") from e
    if "__jpeg__" in obj:
        from PIL import Image

        try:
            return np.array(Image.open(io.BytesIO(obj["__jpeg__"])).convert("RGB"))
        except Exception as e:  # PIL raises several kinds on bad bytes
            raise ProtocolError(f"malformed JPEG image: {e}") from e
    return obj


def pack(message: dict, jpeg_quality: int | None = None) -> bytes:
    """Bytes of a message; with `jpeg_quality`, the observation's images go as JPEG."""
    if jpeg_quality is not None and isinstance(message.get("obs"), dict):
        obs = dict(message["obs"])
        for k in IMAGE_KEYS:
            if k in obs:
                obs[k] = _encode_jpeg(obs[k], jpeg_quality)
        message = {**message, "obs": obs}
    return msgpack.packb(message, default=_default, use_bin_type=True)


def unpack(data: bytes) -> dict:
    """The message in `data`; ProtocolError when it is not one."""
    if not isinstance(data, bytes | bytearray):
        raise ProtocolError("messages are binary msgpack maps, got text")
    try:
        message = msgpack.unpackb(data, object_hook=_decode_object, raw=False,
                                  max_bin_len=64 << 20, strict_map_key=True)
    except ProtocolError:
        raise
    except Exception as e:  # msgpack's errors have no common base
        raise ProtocolError(f"not a msgpack message: {e}") from e
    if not isinstance(message, dict) or not isinstance(message.get("type"), str):
        raise ProtocolError("a message must be a map with a string `type`")
    return message
