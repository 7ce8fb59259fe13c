"""The frames of a moving hand: a video OpenCV reads, an animated GIF, or a folder of images in name order.

:func:`read_frames` returns every ``every``-th frame, resized to the first frame's
size; an unreadable source is a one-line :class:`~pipeline.errors.FluidhandError`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .errors import FluidhandError
from .vision import load_image

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


class _quiet_stderr:
    """Silence file descriptor 2 (native libraries' messages) for the block."""

    def __enter__(self):
        try:
            self._saved = os.dup(2)
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 2)
            os.close(null)
        except OSError:
            self._saved = None
        return self

    def __exit__(self, *exc):
        if self._saved is not None:
            os.dup2(self._saved, 2)
            os.close(self._saved)
        return False


def read_frames(source, every: int = 1) -> tuple[list[tuple[int, str, np.ndarray]], float | None]:
    """``([(source index, name, RGB image)], fps or None)`` of every ``every``-th frame of ``source``."""
    if every < 1:
        raise FluidhandError(f"--every must be at least 1, got {every}")
    path = Path(source)
    if not path.exists():
        raise FluidhandError(f"{path}: no such file or folder")
    fps = None
    frames: list[tuple[int, str, np.ndarray]] = []
    if path.is_dir():
        names = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
        if not names:
            raise FluidhandError(f"{path}: no image files ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        for i, p in enumerate(names):
            if i % every == 0:
                frames.append((i, p.name, load_image(p)))
    elif path.suffix.lower() == ".gif":
        from PIL import Image, ImageSequence, UnidentifiedImageError

        try:
            with Image.open(path) as im:
                shown = [(np.asarray(fr.convert("RGB")), fr.info.get("duration", 0) or 0)
                         for fr in ImageSequence.Iterator(im)]
        except (UnidentifiedImageError, OSError, ValueError) as e:
            raise FluidhandError(f"{path.name}: not a readable GIF ({str(e).splitlines()[0] if str(e) else e})") \
                from None
        # a GIF shows a frame for its duration (encoders merge repeated frames): one frame per shortest duration
        base = min((d for _, d in shown if d > 0), default=0)
        fps = 1000.0 / base if base > 0 else None
        i = 0
        for image, d in shown:
            for _ in range(max(1, round(d / base)) if base > 0 else 1):
                if i % every == 0:
                    frames.append((i, f"{path.name}#{i}", image))
                i += 1
    else:
        import cv2

        with _quiet_stderr():  # FFmpeg's own complaints ("moov atom not found") would break the one-line error
            cap = cv2.VideoCapture(str(path))
        try:
            if not cap.isOpened():
                raise FluidhandError(f"{path.name}: not a video OpenCV can read")
            f = cap.get(cv2.CAP_PROP_FPS)
            fps = float(f) if f and math.isfinite(f) and 0 < f < 1000 else None
            i = 0
            while True:
                ok, bgr = cap.read()
                if not ok:
                    break
                if i % every == 0 and bgr is not None and bgr.size:
                    frames.append((i, f"{path.name}#{i}", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)))
                i += 1
        finally:
            cap.release()
        if not frames:
            raise FluidhandError(f"{path.name}: not a video OpenCV can read (no frame decoded)")
    return same_size(frames), fps


def same_size(frames: list[tuple[int, str, np.ndarray]]) -> list[tuple[int, str, np.ndarray]]:
    """Every frame at the first frame's size (the colony's world and walls are the first frame's)."""
    if not frames:
        return frames
    import cv2

    h, w = frames[0][2].shape[:2]
    return [(i, n, im if im.shape[:2] == (h, w) else cv2.resize(im, (w, h), interpolation=cv2.INTER_AREA))
            for i, n, im in frames]
