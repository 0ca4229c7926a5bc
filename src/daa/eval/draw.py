"""Rollout frames with what the controller was thinking: gaze, fovea window, mode.

Each frame is the left global view with the predicted left gaze (a cross), the fovea
window around it (a square of side_frac x width pixels) and, enlarged in the top-right
corner, what that window holds, both end effectors' projections (dots) and a banner with the step, the mode (G global / L local, in its colour) and
whether the policy re-planned. Videos are H.264 mp4 through the dataset's encoder; a
strip of a few frames is saved beside each as a PNG thumbnail for the report.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from daa.data.video import VideoCodec, encode_video

MODE_COLOURS = {0: (60, 140, 255), 1: (255, 140, 0)}
MODE_LETTERS = {0: "G", 1: "L"}
VIDEO_CODEC = VideoCodec(crf=26, gop=30)


def draw_overlay(
    image: np.ndarray,
    gaze: np.ndarray,
    mode: int,
    side_frac: float,
    step: int = 0,
    replanned: bool = False,
    eef_xy: np.ndarray | None = None,
    success: bool | None = None,
    scale: float = 1.0,
    inset: float = 0.4,
) -> np.ndarray:
    """The frame (H, W, 3) uint8 with the overlay drawn, resized by `scale`.

    gaze: (>=2,) normalised left gaze (NaN = none drawn); eef_xy: (n, 2) normalised
    end-effector projections or None; success: shown in the banner when not None;
    inset: side of the fovea inset (the window around the gaze, enlarged, in the top-right
    corner: what the policy sees) as a fraction of the frame height, 0 for none.
    """
    img = Image.fromarray(np.ascontiguousarray(image))
    if scale != 1.0:
        img = img.resize((max(2, int(img.width * scale) // 2 * 2), max(2, int(img.height * scale) // 2 * 2)))
    w, h = img.size
    d = ImageDraw.Draw(img)
    colour = MODE_COLOURS.get(int(mode), (255, 255, 255))
    g = np.asarray(gaze, np.float64)
    if g.size >= 2 and np.all(np.isfinite(g[:2])):
        x, y = g[0] * w, g[1] * h
        half = side_frac * w / 2
        if inset > 0:
            _paste_inset(img, img.crop((round(x - half), round(y - half), round(x + half), round(y + half))),
                         max(8, int(inset * h)), colour)
        d.rectangle([x - half, y - half, x + half, y + half], outline=colour, width=2)
        r = max(3, w // 80)
        d.line([x - r, y, x + r, y], fill=(255, 0, 0), width=2)
        d.line([x, y - r, x, y + r], fill=(255, 0, 0), width=2)
    if eef_xy is not None:
        for ex, ey in np.asarray(eef_xy, np.float64).reshape(-1, 2):
            if np.isfinite(ex) and np.isfinite(ey):
                d.ellipse([ex * w - 3, ey * h - 3, ex * w + 3, ey * h + 3], fill=(255, 255, 0))
    banner = f"t={step} {MODE_LETTERS.get(int(mode), '?')}{' *' if replanned else ''}"
    if success is not None:
        banner += "  success" if success else ""
    d.rectangle([0, 0, 8 + 7 * len(banner), 14], fill=(0, 0, 0))
    d.text((3, 1), banner, fill=colour)
    return np.asarray(img)


def _paste_inset(img: Image.Image, crop: Image.Image, side: int, colour) -> None:
    """`crop` (outside the image: black) enlarged to `side` pixels in img's top-right corner."""
    x0 = img.width - side - 2
    img.paste(crop.resize((side, side), Image.BILINEAR), (x0, 2))
    ImageDraw.Draw(img).rectangle([x0 - 1, 1, x0 + side, side + 2], outline=colour, width=1)


def write_video(path: str | Path, frames: list[np.ndarray], fps: int = 10, thumbnails: int = 4) -> Path:
    """Encode overlay frames to `path` (mp4) and a strip of `thumbnails` frames to `path`.png."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stack = np.stack(frames)
    encode_video(path, stack, fps, VIDEO_CODEC)
    if thumbnails > 0:
        idx = np.linspace(0, len(stack) - 1, min(thumbnails, len(stack))).round().astype(int)
        strip = np.concatenate([stack[i] for i in idx], axis=1)
        Image.fromarray(strip).save(path.with_suffix(".png"))
    return path
