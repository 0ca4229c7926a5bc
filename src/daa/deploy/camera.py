"""Stereo frames for a real robot: a side-by-side stereo camera (a ZED mini shows up as one
V4L2 device whose frames hold the left eye, then the right), or a video file of such
frames for tests and replays. Read with PyAV, the project's video library."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from daa.errors import ConfigError, DaaError


class CameraError(DaaError):
    """The camera gave no frame."""


class SideBySideCamera:
    """Frames of `source` (a `/dev/video*` device or a video file), split into the left and
    right eyes and resized to `width` x `height` each. A file starts over at its end."""

    def __init__(self, source: str | Path, width: int, height: int):
        import av

        self.source, self.width, self.height = str(source), width, height
        device = self.source.startswith("/dev/")
        if not device and not Path(self.source).is_file():
            raise ConfigError(f"camera {self.source}: no such device or video file")
        try:
            self.container = av.open(self.source, format="v4l2" if device else None)
        except av.FFmpegError as e:
            raise ConfigError(f"camera {self.source}: cannot open it ({e})") from e
        self.loop = not device
        self._frames = self.container.decode(video=0)

    def _next(self):
        try:
            return next(self._frames)
        except StopIteration:
            if not self.loop:
                raise CameraError(f"camera {self.source}: the stream ended") from None
            self.container.seek(0)
            self._frames = self.container.decode(video=0)
            try:
                return next(self._frames)
            except StopIteration:
                raise CameraError(f"camera {self.source}: no frame in it") from None

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right), each height x width x 3 uint8."""
        frame = self._next().to_ndarray(format="rgb24")
        half = frame.shape[1] // 2
        out = []
        for eye in (frame[:, :half], frame[:, half : 2 * half]):
            if eye.shape[:2] != (self.height, self.width):
                from daa.fovea import resize_frames

                eye = resize_frames(eye[None], self.height, self.width)[0]
            out.append(np.ascontiguousarray(eye))
        return out[0], out[1]

    def close(self) -> None:
        self.container.close()
