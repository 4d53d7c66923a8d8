"""Pictures from rendered frames: a labelled phase strip (one PNG) and an animated GIF (Pillow),
and which rows of a results table get a strip (pick_examples)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

GAP = 4  # px between panels
PAD = 6  # px around text
BACKGROUND = (255, 255, 255)
TEXT = (20, 20, 20)
GOOD, BAD = (20, 120, 40), (180, 30, 30)  # title colour of a success and of a failure


def _font(size: int):
    return ImageFont.load_default(size=size)  # Pillow's bundled scalable font (>= 10.1)


def _fitting_font(texts, size: int, width: float):
    """The largest font of at most `size` px in which every text fits in `width` px."""
    font = _font(size)
    while size > 8 and max(font.getlength(t) for t in texts) > width:
        size -= 1
        font = _font(size)
    return font


def _text_height(font) -> int:
    box = font.getbbox("Ag")
    return box[3] - box[1] + 2 * PAD


def phase_strip(frames: Sequence[np.ndarray], labels: Sequence[str], title: str = "",
                success: bool | None = None) -> Image.Image:
    """Frames (each (H, W, 3) uint8, one size) side by side, each with its label below, and
    `title` above (green for a success, red for a failure, black if success is None)."""
    if not frames or len(frames) != len(labels):
        raise ValueError(f"need one label per frame: {len(frames)} frames, {len(labels)} labels")
    h, w = frames[0].shape[:2]
    if any(f.shape != frames[0].shape for f in frames):
        raise ValueError("frames must all have one shape")
    n = len(frames)
    small = _fitting_font(labels, max(10, h // 16), w - 2 * PAD)
    big = _fitting_font([title], max(12, h // 13), n * w - 2 * PAD)
    top = _text_height(big) if title else 0
    bottom = _text_height(small)
    out = Image.new("RGB", (n * w + (n - 1) * GAP, top + h + bottom), BACKGROUND)
    draw = ImageDraw.Draw(out)
    if title:
        color = TEXT if success is None else (GOOD if success else BAD)
        draw.text((PAD, PAD), title, fill=color, font=big)
    for i, (f, label) in enumerate(zip(frames, labels)):
        x = i * (w + GAP)
        out.paste(Image.fromarray(np.asarray(f, np.uint8)), (x, top))
        tw = draw.textlength(label, font=small)
        draw.text((x + (w - tw) / 2, top + h + PAD), label, fill=TEXT, font=small)
    return out


def caption(frame: np.ndarray, text: str) -> np.ndarray:
    """The frame (H, W, 3) uint8 with `text` on a light band along its top edge."""
    img = Image.fromarray(np.asarray(frame, np.uint8))
    font = _font(max(10, img.height // 16))
    draw = ImageDraw.Draw(img)
    draw.rectangle((0, 0, img.width, _text_height(font)), fill=BACKGROUND)
    draw.text((PAD, PAD), text, fill=TEXT, font=font)
    return np.asarray(img)


def write_gif(frames: Sequence[np.ndarray], path, fps: float = 15.0) -> Path:
    """An animated GIF of frames (each (H, W, 3) uint8) at fps frames per second, looping."""
    path = Path(path)
    imgs = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames]
    # one adaptive palette for all frames keeps the colours from flickering
    pal = imgs[len(imgs) // 2].quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    imgs = [im.quantize(palette=pal, dither=Image.Dither.NONE) for im in imgs]
    imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=round(1000 / fps), loop=0,
                 optimize=False)
    return path


def pick_examples(success, group=None, order=None, prefer=None) -> list[tuple[int, bool]]:
    """Rows of a results table to draw: per group, in order of first appearance, the first row
    by `order` that succeeded and the first that failed, where there is one; among the rows
    where `prefer` holds if any of that outcome do. success (n,) bool; group (n, ...) keys
    (default one group); order (n,) (default the row order); prefer (n,) bool (default all).
    Returns [(row, succeeded)], each group's success first."""
    ok = np.asarray(success, bool)
    n = len(ok)
    keys = np.zeros((n, 1)) if group is None else np.asarray(group).reshape(n, -1)
    order = np.arange(n) if order is None else np.asarray(order)
    prefer = np.ones(n, bool) if prefer is None else np.asarray(prefer, bool)
    _, first, which = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    picks = []
    for j in np.argsort(first):
        for want in (True, False):
            sel = (which.reshape(-1) == j) & (ok == want)
            rows = np.flatnonzero(sel & prefer if (sel & prefer).any() else sel)
            if rows.size:
                picks.append((int(rows[np.argmin(order[rows])]), want))
    return picks
