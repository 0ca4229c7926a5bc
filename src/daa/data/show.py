"""Render an episode for a human: a PNG contact sheet or an mp4, with gaze and label drawn.

Left gaze on the left image, right gaze on the right image: a circle at the gaze point and
the fovea square (side = 1/5 of the image width, the policy's crop); the frame's dual-action
label as text, GLOBAL (reaching) or LOCAL (precise interaction).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from daa.data.reader import DaaDataset
from daa.data.schema import DUAL_ACTION, GAZE, IMAGE_LEFT, IMAGE_RIGHT
from daa.data.video import VideoCodec, encode_video
from daa.errors import ConfigError
from daa.fovea import SIDE_FRAC

COLOURS = {0: (255, 255, 255), 1: (255, 60, 200)}  # GLOBAL white, LOCAL magenta


def annotate(image: np.ndarray, gaze_xy: np.ndarray, local: int, text: str = "",
             side_frac: float = SIDE_FRAC) -> Image.Image:
    """One camera frame with its gaze (x, y in [0, 1], NaN = lost), its fovea square (side
    `side_frac` of the width) and label drawn."""
    img = Image.fromarray(image).convert("RGB")
    draw = ImageDraw.Draw(img)
    h, w = image.shape[:2]
    colour = COLOURS[int(local)]
    if np.isfinite(gaze_xy).all():
        x, y = float(gaze_xy[0]) * w, float(gaze_xy[1]) * h
        half = side_frac * w / 2
        draw.rectangle(
            [x - half, y - half, x + half, y + half], outline=colour, width=max(1, w // 200)
        )
        r = max(2, w // 80)
        draw.ellipse([x - r, y - r, x + r, y + r], outline=(255, 230, 0), width=max(1, w // 200))
    label = ("LOCAL" if local else "GLOBAL") + (f"  {text}" if text else "")
    draw.rectangle([0, 0, 8 + 7 * len(label), 14], fill=(0, 0, 0))
    draw.text((4, 2), label, fill=colour)
    return img


def frame_pair(ep: dict, t: int) -> Image.Image:
    """Left and right annotated images side by side for frame t of an episode dict."""
    local = int(ep[DUAL_ACTION][t][0])
    gaze = ep[GAZE][t]
    left = annotate(ep[IMAGE_LEFT][t], gaze[0:2], local, f"t={t}")
    right = annotate(ep[IMAGE_RIGHT][t], gaze[2:4], local)
    out = Image.new("RGB", (left.width * 2, left.height))
    out.paste(left, (0, 0))
    out.paste(right, (left.width, 0))
    return out


def render_episode(
    ds: DaaDataset, episode: int, out: str | Path, max_frames: int = 24, columns: int = 4
) -> Path:
    """Write `out` (.png: contact sheet of up to `max_frames` frames; .mp4: every frame)."""
    out = Path(out)
    ep = ds.episode(episode, cameras=(IMAGE_LEFT, IMAGE_RIGHT))
    length = len(ep[DUAL_ACTION])
    suffix = out.suffix.lower()
    out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".mp4":
        frames = np.stack([np.asarray(frame_pair(ep, t)) for t in range(length)])
        h, w = frames.shape[1:3]
        frames = frames[:, : h - h % 2, : w - w % 2]
        encode_video(out, frames, ds.fps, VideoCodec(crf=20))
        return out
    if suffix != ".png":
        raise ConfigError(f"{out}: output must end in .png (contact sheet) or .mp4")
    picks = np.unique(np.round(np.linspace(0, length - 1, min(length, max_frames))).astype(int))
    tiles = [frame_pair(ep, int(t)) for t in picks]
    cols = min(columns, len(tiles))
    rows = math.ceil(len(tiles) / cols)
    tw, th = tiles[0].size
    title_h = 18
    sheet = Image.new("RGB", (cols * tw, rows * th + title_h), (20, 20, 20))
    ImageDraw.Draw(sheet).text(
        (4, 3), f"episode {episode}: {ds.episode_task(episode)}", fill=(255, 255, 255)
    )
    for i, tile in enumerate(tiles):
        sheet.paste(tile, ((i % cols) * tw, title_h + (i // cols) * th))
    sheet.save(out)
    return out
