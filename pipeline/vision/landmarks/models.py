"""Where MediaPipe's hand networks live, how they are checked, and how OpenCV loads them.

The four ``.tflite`` files (Apache-2.0) come from the ``mediapipe==0.10.21`` wheel,
the last release that ships them; :mod:`.install` takes them out of that wheel at
install time (``make models``), checks each against :data:`FILES`' sha256 and keeps
MediaPipe's licence beside them. Nothing is downloaded at run time: where the files
are missing or altered, :func:`available` says why and the vision stage uses the
project's own networks.

The folder is ``$FLUIDHAND_MEDIAPIPE_DIR`` when set, else ``data/models/mediapipe``
beside the package (ignored by git: the files are never committed).
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path

import cv2

#: The wheel the files come from, and each file's place in it and sha256.
WHEEL = "mediapipe==0.10.21"
FILES = {
    "palm_detection_lite.tflite": ("mediapipe/modules/palm_detection/palm_detection_lite.tflite",
                                   "e9a4aaddf90dda56a87235303cf00e4c2d3fb28725f68fd88772997dac905c18"),
    "palm_detection_full.tflite": ("mediapipe/modules/palm_detection/palm_detection_full.tflite",
                                   "1b14e9422c6ad006cde6581a46c8b90dd573c07ab7f3934b5589e7cea3f89a54"),
    "hand_landmark_lite.tflite": ("mediapipe/modules/hand_landmark/hand_landmark_lite.tflite",
                                  "048edd3645c9bf7397d19a9f6e3a42957d6e414c9bea6598030a2e9b624156e6"),
    "hand_landmark_full.tflite": ("mediapipe/modules/hand_landmark/hand_landmark_full.tflite",
                                  "11c272b891e1a99ab034208e23937a8008388cf11ed2a9d776ed3d01d0ba00e3"),
}
#: MediaPipe's licence, kept beside the files.
LICENCE = ("mediapipe-0.10.21.dist-info/LICENSE", "LICENSE-mediapipe")
#: The default folder (``make models`` fills it).
DEFAULT_DIR = Path(__file__).resolve().parents[3] / "data" / "models" / "mediapipe"


def model_dir() -> Path:
    """The folder the files are looked for in: ``$FLUIDHAND_MEDIAPIPE_DIR`` or :data:`DEFAULT_DIR`."""
    env = os.environ.get("FLUIDHAND_MEDIAPIPE_DIR")
    return Path(env) if env else DEFAULT_DIR


def sha256(path: Path) -> str:
    """The hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@lru_cache(maxsize=8)
def _checked(path: str, mtime_ns: int, size: int) -> str:
    """The file's sha256, computed once per (path, mtime, size)."""
    return sha256(Path(path))


def problem(name: str, folder: Path | None = None) -> str | None:
    """Why file ``name`` of :data:`FILES` cannot be used (missing, altered), or ``None`` when it can.

    Examples
    --------
    >>> problem("hand_landmark_full.tflite", Path("/nonexistent")).startswith("missing")
    True
    >>> problem("no_such.tflite")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: unknown model file 'no_such.tflite': expected one of palm_detection_lite.tflite, ...
    """
    if name not in FILES:
        raise ValueError(f"unknown model file {name!r}: expected one of {', '.join(FILES)}")
    path = (folder or model_dir()) / name
    try:
        st = path.stat()
    except OSError:
        return f"missing {path} (run `make models`)"
    if _checked(str(path), st.st_mtime_ns, st.st_size) != FILES[name][1]:
        return f"{path} is not the file {WHEEL} ships (sha256 differs; run `make models`)"
    return None


def available(names: tuple[str, ...], folder: Path | None = None) -> str | None:
    """``None`` when every file in ``names`` is there and intact, else the first problem."""
    for name in names:
        why = problem(name, folder)
        if why:
            return why
    return None


@lru_cache(maxsize=4)
def _read(path: str) -> cv2.dnn.Net:
    """The network read once per process."""
    return cv2.dnn.readNetFromTFLite(path)


def load(name: str, folder: Path | None = None) -> cv2.dnn.Net:
    """The checked network ``name`` read by :func:`cv2.dnn.readNetFromTFLite` (``FileNotFoundError`` if unusable)."""
    why = problem(name, folder)
    if why:
        raise FileNotFoundError(why)
    return _read(str((folder or model_dir()) / name))
