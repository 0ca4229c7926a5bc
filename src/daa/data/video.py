"""Video encode and random-access decode with PyAV.

Default codec: H.264 (libx264, `tune=fastdecode`, crf 23), yuv420p, no B-frames, a keyframe
every `gop` frames. A random read seeks to the keyframe at or before the frame and decodes
forward, so it costs at most `gop` frame decodes; this decodes about twice as fast as AV1
(LeRobot's default, decoded by dav1d) for about 2.4x the bytes, see docs/benchmarks.md. Frame i has pts i in a 1/fps time base, so its timestamp is i / fps.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from daa.errors import ConfigError, CorruptFileError, MissingFileError


@dataclass(frozen=True)
class VideoCodec:
    """How camera frames are encoded."""

    name: str = "libx264"
    """FFmpeg encoder: libx264 (default), libsvtav1 / libaom-av1 (AV1), libopenh264, mpeg4."""
    gop: int = 10
    """Keyframe interval in frames: a random read decodes at most this many frames."""
    crf: int = 23
    """Constant rate factor (lower = better quality, bigger files)."""
    preset: str = "veryfast"
    """Encoder speed preset (libx264 names; a number for libsvtav1)."""
    pix_fmt: str = "yuv420p"
    """Pixel format of the stream."""
    tune: str = "fastdecode"
    """libx264 tuning: `fastdecode` (no CABAC, no deblocking) decodes about twice as fast as
    plain H.264 or AV1 here, for bigger files; "" for none."""

    def __post_init__(self):
        if self.gop < 1:
            raise ConfigError(f"video gop must be >= 1, got {self.gop}")

    def options(self) -> dict[str, str]:
        """Encoder options for PyAV's `add_stream`."""
        if self.name == "libx264":
            opts = {
                "g": str(self.gop),
                "crf": str(self.crf),
                "preset": self.preset,
                "bf": "0",
                "keyint_min": str(self.gop),
                "sc_threshold": "0",
            }
            if self.tune:
                opts["tune"] = self.tune
            return opts
        if self.name == "libsvtav1":
            return {
                "g": str(self.gop),
                "crf": str(self.crf),
                "preset": "12" if not self.preset.isdigit() else self.preset,
            }
        if self.name == "libaom-av1":
            return {"g": str(self.gop), "crf": str(self.crf), "cpu-used": "8", "row-mt": "1"}
        return {"g": str(self.gop)}

    def info(self, height: int, width: int, fps: int) -> dict:
        """The `info` block LeRobot keeps for a video feature in `meta/info.json`."""
        codec = {"libx264": "h264", "libopenh264": "h264", "libsvtav1": "av1", "libaom-av1": "av1"}
        return {
            "video.height": height,
            "video.width": width,
            "video.codec": codec.get(self.name, self.name),
            "video.pix_fmt": self.pix_fmt,
            "video.fps": fps,
            "video.channels": 3,
            "video.g": self.gop,
            "video.crf": self.crf,
            "video.tune": self.tune if self.name == "libx264" else "",
            "has_audio": False,
            "is_depth_map": False,
        }


def encode_video(path: Path, frames: np.ndarray, fps: int, codec: VideoCodec | None = None) -> None:
    """Encode uint8 frames (T, H, W, 3) to an mp4 at `path`; frame i gets pts i (1/fps base)."""
    codec = codec or VideoCodec()
    frames = np.ascontiguousarray(frames)
    t, h, w, _ = frames.shape
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = container.add_stream(codec.name, rate=fps, options=codec.options())
        stream.width, stream.height, stream.pix_fmt = w, h, codec.pix_fmt
        from fractions import Fraction

        stream.time_base = Fraction(1, fps)
        for i in range(t):
            frame = av.VideoFrame.from_ndarray(frames[i], format="rgb24")
            frame.pts = i
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


class VideoFile:
    """An open mp4 that serves frames by index, seeking only when it must."""

    def __init__(self, path: Path, fps: int, gop: int = 10, threads: bool = False):
        self.path, self.fps, self.gop = Path(path), fps, max(1, int(gop))
        if not self.path.exists():
            raise MissingFileError(self.path, "video file not found")
        try:
            self._container = av.open(str(self.path))
            self._stream = self._container.streams.video[0]
        except (av.FFmpegError, IndexError, ValueError) as e:
            raise CorruptFileError(self.path, f"cannot open video ({e})") from e
        if threads:
            self._stream.thread_type = "AUTO"
        self._iter = None
        self._next = None  # index of the frame the iterator yields next, if known

    def close(self) -> None:
        self._container.close()

    def __enter__(self) -> VideoFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _index(self, frame: av.VideoFrame) -> int:
        return int(round(float(frame.pts * self._stream.time_base) * self.fps))

    def _seek(self, index: int) -> None:
        pts = int(round(index / self.fps / self._stream.time_base))
        self._container.seek(pts, stream=self._stream, backward=True, any_frame=False)
        self._iter = self._container.decode(self._stream)
        self._next = None

    def read(self, indices: Sequence[int] | Iterable[int]) -> np.ndarray:
        """Frames at `indices` (any order) as uint8 (N, H, W, 3)."""
        indices = [int(i) for i in indices]
        out: dict[int, np.ndarray] = {}
        try:
            for want in sorted(set(indices)):
                # Decode forward when the frame is near ahead; seek otherwise.
                if (
                    self._iter is None
                    or self._next is None
                    or not (self._next <= want < self._next + self.gop)
                ):
                    self._seek(want)
                while True:
                    frame = next(self._iter, None)
                    if frame is None:
                        raise CorruptFileError(self.path, f"frame {want} not in video (truncated?)")
                    got = self._index(frame)
                    self._next = got + 1
                    if got == want:
                        out[want] = frame.to_ndarray(format="rgb24")
                        break
                    if got > want:
                        raise CorruptFileError(self.path, f"frame {want} missing (next is {got})")
        except av.FFmpegError as e:
            self._iter = None
            raise CorruptFileError(self.path, f"cannot decode video ({e})") from e
        return np.stack([out[i] for i in indices]) if indices else np.zeros((0, 0, 0, 3), np.uint8)

    def read_all(self) -> np.ndarray:
        """Every frame in order (T, H, W, 3), decoding once from the start."""
        try:
            self._container.seek(0, stream=self._stream)
            frames = [f.to_ndarray(format="rgb24") for f in self._container.decode(self._stream)]
        except av.FFmpegError as e:
            raise CorruptFileError(self.path, f"cannot decode video ({e})") from e
        self._iter = None
        return np.stack(frames) if frames else np.zeros((0, 0, 0, 3), np.uint8)

    def num_frames(self) -> int:
        return int(self._stream.frames or 0)
