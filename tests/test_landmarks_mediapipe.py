"""Our cv2.dnn landmarker against MediaPipe's own runtime (``mediapipe==0.10.21`` in ``.venv-mediapipe``).

The bundled photos, each as taken, mirrored, turned by each quarter turn, at half size and
set in a larger canvas (63 photos, written losslessly so that both runtimes read the same
pixels), go through MediaPipe's hand graph in its anchor venv (``make mediapipe-venv``) and
through :class:`pipeline.vision.landmarks.Landmarker` with the same (full) networks. They must
agree on which photos hold a hand, and where both find one, the landmarks within 2 px (every
photo's mean, and 99 % of all landmarks; MediaPipe's OpenCV rounds the crop's source
coordinates to 1/32 px where ours interpolates in float, which moves a landmark of a borderline
photo by up to about 2.5 px) and the landmarks' boxes with IoU at least 0.95, on at least 50 photos.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from pipeline.vision import load_image
from pipeline.vision.landmarks import Landmarker

ROOT = Path(__file__).resolve().parents[1]
ANCHOR = ROOT / ".venv-mediapipe" / "bin" / "python"
LANDMARKER = Landmarker("full")

pytestmark = [
    pytest.mark.skipif(not ANCHOR.exists(), reason="no .venv-mediapipe (make mediapipe-venv builds MediaPipe's runtime)"),
    pytest.mark.skipif(not LANDMARKER.available, reason=f"landmark models not installed: {LANDMARKER.why}"),
]


def variants(rgb: np.ndarray) -> dict[str, np.ndarray]:
    h, w = rgb.shape[:2]
    return {"asis": rgb, "mirror": rgb[:, ::-1], "turn90": cv2.rotate(rgb, cv2.ROTATE_90_CLOCKWISE),
            "turn180": cv2.rotate(rgb, cv2.ROTATE_180), "turn270": cv2.rotate(rgb, cv2.ROTATE_90_COUNTERCLOCKWISE),
            "half": cv2.resize(rgb, (w // 2, h // 2), interpolation=cv2.INTER_AREA),
            "canvas": cv2.copyMakeBorder(rgb, h // 2, h // 2, w // 2, w // 2, cv2.BORDER_CONSTANT, value=(90, 90, 90))}


def box(points: np.ndarray) -> np.ndarray:
    return np.concatenate([points.min(0), points.max(0)])


def box_iou(a: np.ndarray, b: np.ndarray) -> float:
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


@pytest.fixture(scope="module")
def photos(tmp_path_factory) -> list[Path]:
    folder = tmp_path_factory.mktemp("mediapipe_check")
    out = []
    for src in sorted((ROOT / "data" / "hands").glob("*.jpg")):
        for name, img in variants(load_image(src)).items():
            path = folder / f"{src.stem}_{name}.png"
            cv2.imwrite(str(path), cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR))
            out.append(path)
    return out


@pytest.mark.slow
def test_landmarks_agree_with_mediapipe_runtime(photos, tmp_path):
    ref_file = tmp_path / "reference.json"
    done = subprocess.run([str(ANCHOR), str(ROOT / "benchmarks" / "mediapipe_reference.py"), str(ref_file),
                           *map(str, photos)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = json.loads(ref_file.read_text())["rows"]
    assert len(rows) == len(photos) >= 60
    agree, both, errors, ious = 0, 0, [], []
    for row, path in zip(rows, photos):
        ours = LANDMARKER.hands(load_image(path))
        theirs = row["points"]
        agree += bool(ours) == (theirs is not None)
        if ours and theirs is not None:
            both += 1
            a, b = ours[0].xy, np.array(theirs)
            err = np.hypot(*(a - b).T)
            assert err.mean() < 2.0, f"{path.name}: landmarks {err.mean():.2f} px from MediaPipe's on average"
            errors.append(err)
            ious.append(box_iou(box(a), box(b)))
    assert agree >= 0.95 * len(photos), f"found/not found agree on {agree} of {len(photos)}"
    assert both >= 50, f"only {both} photos where both runtimes find a hand"
    assert min(ious) >= 0.95, f"worst landmark box IoU {min(ious):.3f}"
    assert np.percentile(np.concatenate(errors), 99) < 2.0
