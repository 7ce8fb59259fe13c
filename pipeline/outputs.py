"""The files of one imitation: target.png, colony.png, imitation.gif, scores.json, colony.npz, run.json.

Every file is written atomically; ``run.json`` is written last, so its presence
marks a complete result (the batch runner relies on that).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .render import atomic_write_bytes, draw_colony

OUTPUT_FILES = ("target.png", "colony.png", "imitation.gif", "scores.json", "colony.npz", "run.json")


def _display(image: np.ndarray, max_side: int = 360) -> tuple[np.ndarray, float]:
    h, w = image.shape[:2]
    s = max_side / max(h, w)
    return cv2.resize(image, (round(w * s), round(h * s)), interpolation=cv2.INTER_LINEAR), s


def draw_hand(image: np.ndarray, hand) -> np.ndarray:
    """The hand as perceived: outline, hull, palm, skeleton and tips over the image."""
    disp, s = _display(image)
    out = disp.copy()
    cont = (hand.contour * s).round().astype(np.int32).reshape(-1, 1, 2)
    cv2.drawContours(out, [cont], -1, (40, 200, 40), 2)
    cv2.polylines(out, [(hand.hull * s).round().astype(np.int32).reshape(-1, 1, 2)], True, (240, 200, 40), 1)
    for hole in hand.holes:
        cv2.polylines(out, [(hole * s).round().astype(np.int32).reshape(-1, 1, 2)], True, (200, 40, 200), 2)
    c = tuple(int(v) for v in (hand.palm_center * s).round())
    cv2.circle(out, c, int(hand.palm_radius * s), (40, 120, 240), 1)
    for f in hand.fingers:
        cv2.polylines(out, [(f.polyline * s).round().astype(np.int32).reshape(-1, 1, 2)], False, (230, 60, 60), 2)
        tip = tuple(int(v) for v in (f.tip * s).round())
        cv2.circle(out, tip, 4, (255, 0, 0) if f.is_thumb else (230, 60, 60), -1)
    for row in hand.defects:
        if row[3] / 256.0 > 0.3 * hand.palm_radius:
            cv2.circle(out, tuple(int(v) for v in (hand.contour[row[2]] * s).round()), 3, (240, 200, 40), -1)
    cv2.putText(out, f"{hand.preshape}  {hand.finger_count} fingers", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                (20, 20, 20), 1, cv2.LINE_AA)
    return out


def _colony_frame(image_dim: np.ndarray, positions_world: np.ndarray, dx: float, s: float, label: str):
    h, w = image_dim.shape[:2]
    box = (0.0, w / s, 0.0, h / s)  # in input pixels
    frame = draw_colony(positions_world * dx - 0.0, box, background=image_dim, radius=0.45 * dx)
    cv2.putText(frame, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    return frame


def render_files(result, image: np.ndarray) -> dict[str, bytes]:
    """The result files of an :class:`~pipeline.imitation.Imitation` as ``{name: bytes}`` (nothing written)."""
    from .render import encode_gif, encode_png, json_bytes

    hand, colony = result.hand, result.colony
    disp, s = _display(image)
    sil = (disp * 0.35 + 165).astype(np.uint8)
    m = cv2.resize(hand.mask, (disp.shape[1], disp.shape[0]), interpolation=cv2.INTER_NEAREST) > 0
    sil[m] = (sil[m] * 0.6 + np.array([90, 90, 90]) * 0.4).astype(np.uint8)
    final = _colony_frame(sil, colony.positions, colony.dx, s, f"IoU {result.scores['iou']:.3f}")
    frames = [_colony_frame(sil, pos, colony.dx, s, f"{phase}  t={t:.1f}") for t, pos, phase in result.frames]
    target = draw_hand(image, hand)
    return {
        "target.png": encode_png(target),
        "colony.png": encode_png(np.hstack([target, final])),
        "imitation.gif": encode_gif(frames, fps=12),
        "scores.json": json_bytes(result.scores),
        "colony.npz": colony.to_bytes(),
        "run.json": json_bytes(result.params),
    }


def write_files(out: Path, files: dict[str, bytes]) -> None:
    """Write result files atomically, ``run.json`` last: its presence marks the folder complete."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "run.json").unlink(missing_ok=True)  # an old run.json would mark a half-rewritten folder complete
    for name in sorted(files, key=lambda n: n == "run.json"):
        atomic_write_bytes(out / name, files[name])


def is_complete(out: Path) -> bool:
    """Whether ``out`` holds every result file (``run.json`` is written last)."""
    return all((out / f).is_file() for f in OUTPUT_FILES)


def write_imitation(result, image: np.ndarray, out: Path) -> None:
    """Write the result files of an :class:`~pipeline.imitation.Imitation` into ``out``."""
    write_files(out, render_files(result, image))
