"""Reading any image a user may hand us, or refusing it with one clear line.

JPEG, PNG, BMP, TIFF, WebP, GIF (first frame); grey, RGB, RGBA, 16-bit,
CMYK; EXIF orientation honoured. Pillow reads the header first, so an absurd
size is refused before any pixel is decoded. A photo larger than
:data:`LOAD_MAX_SIDE` on its long side is shrunk while it is read (a JPEG is
decoded at 1/2 to 1/8 scale straight away), so an 80-megapixel photo costs
what a 3-megapixel one does.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from ..errors import InvalidImage

#: Largest image accepted, in pixels (a 50-megapixel photo passes; a decompression bomb does not).
MAX_PIXELS = 80_000_000
MIN_SIDE = 16
#: Long side, in pixels, to which a larger photo file is shrunk while it is read (arrays are used as given).
LOAD_MAX_SIDE = 2048


def _check_size(w: int, h: int, what: str) -> None:
    """Raise :class:`InvalidImage` for a zero, too large or too small size (``what``: the file, for the message)."""
    if w <= 0 or h <= 0:
        raise InvalidImage(f"{what} has zero size ({w}x{h})")
    if w * h > MAX_PIXELS:
        raise InvalidImage(f"{what} is {w}x{h} = {w * h:,} pixels, over the {MAX_PIXELS:,}-pixel limit")
    if min(w, h) < MIN_SIDE:
        raise InvalidImage(f"{what} is {w}x{h}, too small to hold a hand (need at least {MIN_SIDE} px a side)")


def to_rgb8(arr: np.ndarray, what: str = "image") -> np.ndarray:
    """Convert a grey, RGB or RGBA array of any integer/float depth to ``(H, W, 3) uint8``."""
    a = np.asarray(arr)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 2, 3, 4):
        raise InvalidImage(f"{what} has shape {a.shape}; expected (H, W), (H, W, 3) or (H, W, 4)")
    _check_size(a.shape[1], a.shape[0], what)
    if a.dtype == bool:
        a = a.astype(np.uint8) * 255
    elif a.dtype == np.uint16 or (np.issubdtype(a.dtype, np.integer) and a.max(initial=0) > 255):
        a = (a.astype(np.float64) / max(1, np.iinfo(a.dtype).max if np.issubdtype(a.dtype, np.integer) else 1) * 255)
    elif np.issubdtype(a.dtype, np.floating):
        if not np.isfinite(a).all():
            raise InvalidImage(f"{what} contains NaN or infinite values")
        a = a * (255.0 if a.max(initial=0) <= 1.0 else 1.0)
    a = np.clip(a, 0, 255).astype(np.uint8)
    c = a.shape[2]
    if c == 1:
        return np.repeat(a, 3, axis=2)
    if c == 2:  # grey + alpha
        a = np.concatenate([np.repeat(a[:, :, :1], 3, axis=2), a[:, :, 1:]], axis=2)
        c = 4
    if c == 4:  # composite on white: transparent background is background
        alpha = a[:, :, 3:4].astype(np.float32) / 255.0
        return (a[:, :, :3] * alpha + 255.0 * (1 - alpha)).astype(np.uint8)
    return np.ascontiguousarray(a)


def load_image(source: str | Path | np.ndarray) -> np.ndarray:
    """Read ``source`` (a path or an array) as an ``(H, W, 3) uint8`` RGB array.

    Raises
    ------
    InvalidImage
        Missing, unreadable, truncated or non-image file; zero, tiny or absurd size.

    Examples
    --------
    >>> import numpy as np
    >>> load_image(np.zeros((20, 30), np.uint16)).shape
    (20, 30, 3)
    >>> load_image(np.zeros((0, 5)))
    Traceback (most recent call last):
    ...
    pipeline.errors.InvalidImage: image has zero size (5x0)
    """
    if isinstance(source, np.ndarray):
        return to_rgb8(source)
    path = Path(source)
    name = path.name
    if not path.exists():
        raise InvalidImage(f"{path}: no such file")
    if path.is_dir():
        raise InvalidImage(f"{path}: is a folder, not an image")
    try:
        if path.stat().st_size == 0:
            raise InvalidImage(f"{name}: empty file (0 bytes)")
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            old = Image.MAX_IMAGE_PIXELS
            Image.MAX_IMAGE_PIXELS = MAX_PIXELS
            try:
                with Image.open(path) as im:
                    _check_size(im.width, im.height, name)
                    im.seek(0)
                    scale = LOAD_MAX_SIDE / max(im.width, im.height)
                    if scale < 1:  # JPEG: decode at the smallest 1/2^k scale still above the target
                        im.draft("RGB", (max(1, int(im.width * scale)), max(1, int(im.height * scale))))
                    im = ImageOps.exif_transpose(im)
                    im.load()
                    k = max(im.width, im.height) // LOAD_MAX_SIDE
                    if k >= 2:  # other formats: an integer box reduction before any conversion
                        try:
                            im = im.reduce(k)
                        except (ValueError, NotImplementedError):  # pragma: no cover - exotic modes
                            pass
                    return _shrink(_pil_to_rgb8(im, name))
            finally:
                Image.MAX_IMAGE_PIXELS = old
    except InvalidImage:
        raise
    except UnidentifiedImageError:
        raise InvalidImage(f"{name}: not an image file (format not recognised)") from None
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise InvalidImage(f"{name}: image dimensions exceed the {MAX_PIXELS:,}-pixel limit") from None
    except PermissionError:
        raise InvalidImage(f"{name}: permission denied") from None
    except (OSError, SyntaxError, ValueError) as e:
        raise InvalidImage(f"{name}: unreadable or truncated image ({e})") from None


def _shrink(rgb: np.ndarray) -> np.ndarray:
    """Shrink an image whose long side exceeds :data:`LOAD_MAX_SIDE` (area averaging)."""
    h, w = rgb.shape[:2]
    scale = LOAD_MAX_SIDE / max(h, w)
    if scale >= 1:
        return rgb
    import cv2

    size = (max(MIN_SIDE, round(w * scale)), max(MIN_SIDE, round(h * scale)))
    return np.ascontiguousarray(cv2.resize(rgb, size, interpolation=cv2.INTER_AREA))


def _pil_to_rgb8(im: Image.Image, name: str) -> np.ndarray:
    """A Pillow image of any mode (16-bit, float, palette, alpha) as RGB uint8."""
    mode = im.mode
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        a = np.asarray(im, dtype=np.int64)
        top = 65535 if mode.startswith("I;16") or a.max(initial=0) > 255 else 255
        return to_rgb8((np.clip(a, 0, top) * (255.0 / top)).astype(np.uint8), name)
    if mode == "F":
        return to_rgb8(np.asarray(im, dtype=np.float64), name)
    if mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in im.info):
        return to_rgb8(np.asarray(im.convert("RGBA")), name)
    return to_rgb8(np.asarray(im.convert("RGB")), name)
