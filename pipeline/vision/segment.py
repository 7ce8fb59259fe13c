"""Hand segmentation: from an RGB photo (or a binary silhouette) to a hand mask.

No single threshold survives other people, cameras and rooms, so cues are
combined per image:

1. **skin colour** — a Gaussian model in (Cr, Cb), first generic, then refitted
   to this image's own most skin-like pixels (the person's skin tone);
2. **background** — a colour model of the image border (what is not hand),
   robust to the arm entering through one side;
3. the two log-likelihoods are combined into one score, thresholded with
   Otsu's method, cleaned by morphology;
4. **candidates** — every sizeable region is scored for hand-likeness
   (:mod:`.candidates`: a palm disc once the forearm is cut, finger-like
   protrusions, solidity, not a rectangle, one chroma) instead of taking the
   largest; nothing hand-like means :class:`~pipeline.errors.NoHandFound`;
5. **holes** — small holes are filled, a real one (the ring of an OK sign)
   is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import NoHandFound
from .candidates import MIN_SCORE, best_candidate

# Generic skin chroma (YCrCb, 8-bit): centre and covariance from common skin-detection practice.
_SKIN_MEAN = np.array([152.0, 110.0])
_SKIN_COV = np.array([[110.0, -60.0], [-60.0, 110.0]])


@dataclass(frozen=True)
class Segmentation:
    """The chosen hand mask (working resolution) and how it was found."""

    mask: np.ndarray  # uint8 0/1
    method: str  # 'binary' or 'colour'
    score: float  # hand-likeness of the chosen blob, 0..1
    candidates: int  # hand-like candidate blobs considered
    runner_up: float  # score of the second-best candidate (ambiguity), 0 if none


def is_binary(rgb: np.ndarray) -> bool:
    """Whether the image is a silhouette: grey, and nearly all pixels near black or white.

    Decided on a regular sample of about 40 000 pixels.
    """
    step = max(1, int(np.sqrt(rgb.shape[0] * rgb.shape[1] / 40_000)))
    rgb = rgb[::step, ::step]
    chroma = np.abs(rgb.astype(np.int16) - rgb.mean(axis=2, keepdims=True)).max()
    if chroma > 24:
        return False
    g = rgb[:, :, 0]
    extreme = np.count_nonzero((g < 40) | (g > 215))
    return extreme >= 0.97 * g.size


def _quad(d: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """``d^T inv d`` per pixel for a symmetric ``inv`` (written out: einsum is several times slower)."""
    k = d.shape[-1]
    out = np.zeros(d.shape[:-1], np.float32)
    for i in range(k):
        out += np.float32(inv[i, i]) * d[..., i] * d[..., i]
        for j in range(i + 1, k):
            out += np.float32(2 * inv[i, j]) * d[..., i] * d[..., j]
    return out


def _gauss_loglik(x: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    inv = np.linalg.inv(cov + 1e-6 * np.eye(2))
    d = x - mean.astype(np.float32)
    return -0.5 * _quad(d, inv) - np.float32(0.5 * np.log(np.linalg.det(cov) + 1e-12))


def skin_score(rgb: np.ndarray) -> np.ndarray:
    """Per-pixel score (higher = more hand-like than background), float32."""
    ycc = cv2.cvtColor(rgb, cv2.COLOR_RGB2YCrCb).astype(np.float32)
    crcb = ycc[:, :, 1:]
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(np.float32)
    # background: the border ring; the hand may enter through one side, so keep the
    # sides whose colour agrees with the majority of the border
    h, w = rgb.shape[:2]
    b = max(2, min(h, w) // 20)
    sides = [lab[:b].reshape(-1, 3), lab[-b:].reshape(-1, 3), lab[:, :b].reshape(-1, 3), lab[:, -b:].reshape(-1, 3)]
    med = np.median(np.vstack(sides), axis=0)
    keep = [s for s in sides if np.linalg.norm(np.median(s, axis=0) - med) < 25] or sides
    bg = np.vstack(keep)
    bg_mean = bg.mean(axis=0)
    bg_cov = np.cov(bg.T) + np.diag([900.0, 4.0, 4.0])  # tolerant of brightness (vignetting, shade)
    inv = np.linalg.inv(bg_cov)
    bg_dist = np.sqrt(_quad(lab - bg_mean.astype(np.float32), inv))
    # skin: generic model, refitted to this image's most skin-like, non-background pixels
    ll = _gauss_loglik(crcb, _SKIN_MEAN, _SKIN_COV)
    step = max(1, int(np.sqrt(ll.size / 20_000)))  # quantiles from a regular sample
    seed = (ll > np.percentile(ll[::step, ::step], 80)) & (bg_dist > np.percentile(bg_dist[::step, ::step], 60))
    if np.count_nonzero(seed) > 50:
        px = crcb[seed]
        mean = 0.5 * (px.mean(axis=0) + _SKIN_MEAN)
        cov = np.cov(px.T) + np.diag([9.0, 9.0])
        ll = _gauss_loglik(crcb, mean, cov)
    skin = np.clip(ll - ll.max(), -30, 0) / 30.0 + 1.0  # 0 .. 1
    bgs = np.clip(bg_dist / 6.0, 0, 1)
    return (0.5 * skin + 0.5 * bgs).astype(np.float32)


def segment(rgb: np.ndarray, binary: bool | None = None) -> Segmentation:
    """Segment the most hand-like region of ``rgb`` (uint8, working resolution).

    ``binary`` says whether the image is a silhouette (decided with
    :func:`is_binary` when not given).

    Raises
    ------
    NoHandFound
        When no candidate is hand-like; the message gives the best candidate's area.
    """
    h, w = rgb.shape[:2]
    if binary is None:
        binary = is_binary(rgb)
    if binary:
        g = rgb[:, :, 0]
        mask = (g > 127).astype(np.uint8)
        border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
        if border.mean() > 0.6:  # white background, dark hand
            mask = 1 - mask
        best, blob, n_like, runner_up, best_area = best_candidate(mask, None)
        method = "binary"
    else:
        score = skin_score(rgb)
        lo, hi = np.percentile(score[::2, ::2], [1, 99])
        if float(hi - lo) < 0.05:
            raise NoHandFound("no hand-like region found: the image is uniform")
        s8 = np.clip(score * 255, 0, 255).astype(np.uint8)
        s8 = cv2.GaussianBlur(s8, (5, 5), 0)
        t, _ = cv2.threshold(s8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        best, blob, n_like, runner_up, best_area = best_candidate((s8 > t).astype(np.uint8), rgb)
        method = "colour"
    if blob is None or best < MIN_SCORE:
        raise NoHandFound(f"no hand-like region found (best candidate {best_area} px, "
                          f"{100.0 * best_area / (h * w):.1f} % of the image)")
    return Segmentation(blob, method, best, n_like, runner_up)
