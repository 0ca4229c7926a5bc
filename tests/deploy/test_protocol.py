"""Arrays cross the wire bit for bit; what is not a message is a ProtocolError."""

import msgpack
import numpy as np
import pytest

from daa.data.schema import DEPTH_LEFT
from daa.deploy.protocol import ProtocolError, pack, unpack


def test_arrays_and_scalars_round_trip_exactly():
    rng = np.random.default_rng(0)
    obs = {"observation.images.left": rng.integers(0, 255, (36, 64, 3), dtype=np.uint8),
           DEPTH_LEFT: rng.integers(0, 4000, (36, 64), dtype=np.uint16),
           "observation.state": rng.normal(size=20).astype(np.float32)}
    back = unpack(pack({"type": "step", "id": 3, "obs": obs, "x": np.float64(0.1)}))
    assert back["id"] == 3 and back["x"] == 0.1
    for k, v in obs.items():
        assert back["obs"][k].dtype == v.dtype and np.array_equal(back["obs"][k], v), k


def test_images_may_travel_as_jpeg_and_come_back_close():
    image = np.full((36, 64, 3), 120, np.uint8)
    image[10:20, 10:30] = 200
    data = pack({"type": "step", "obs": {"observation.images.left": image}}, jpeg_quality=90)
    back = unpack(data)["obs"]["observation.images.left"]
    assert back.shape == image.shape and np.abs(back.astype(int) - image).mean() < 3
    assert len(data) < image.nbytes


@pytest.mark.parametrize("data", [b"\xc1garbage", msgpack.packb([1, 2]), msgpack.packb({"x": 1}),
                                  msgpack.packb({"type": "step", "a": {"__nd__": True, "dtype": "<f4",
                                                                       "shape": [3], "data": b"12"}}),
                                  msgpack.packb({"type": "s", "a": {"__nd__": True, "dtype": "|O",
                                                                    "shape": [1], "data": b"\0" * 8}}),
                                  "text"])
def test_anything_else_is_a_protocol_error(data):
    with pytest.raises(ProtocolError):
        unpack(data)
