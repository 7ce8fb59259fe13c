"""Hand segmentation: from an RGB photo (or a binary silhouette) to a hand mask.

No single threshold survives other people, cameras and rooms, so cues are
combined per image:

1. **skin colour** — a Gaussian model in (Cr, Cb), first generic, then refitted
   to this image's own most skin-like pixels (the person's skin tone);
2. **background** — a colour model of the image border (what is not hand),
   robust to the arm entering through one side;
3. the two log-likelihoods are combined into one score, thresholded with
   Otsu's method, cleaned by morphology;
4. **candidates** — every connected blob is scored for hand-likeness (a palm
   disc, protrusions, a plausible size, skin agreement) instead of taking the
   largest; nothing hand-like means :class:`~pipeline.errors.NoHandFound`;
5. **holes** — small holes are filled, a real one (the ring of an OK sign)
   is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import NoHandFound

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
    """Whether the image is a silhouette: grey, and nearly all pixels near black or white."""
    chroma = np.abs(rgb.astype(np.int16) - rgb.mean(axis=2, keepdims=True)).max()
    if chroma > 24:
        return False
    g = rgb[:, :, 0]
    extreme = np.count_nonzero((g < 40) | (g > 215))
    return extreme >= 0.97 * g.size


def _gauss_loglik(x: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    inv = np.linalg.inv(cov + 1e-6 * np.eye(2))
    d = x - mean
    return -0.5 * np.einsum("...i,ij,...j->...", d, inv, d) - 0.5 * np.log(np.linalg.det(cov) + 1e-12)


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
    d = lab - bg_mean
    bg_dist = np.sqrt(np.einsum("...i,ij,...j->...", d, inv, d))
    # skin: generic model, refitted to this image's most skin-like, non-background pixels
    ll = _gauss_loglik(crcb, _SKIN_MEAN, _SKIN_COV)
    seed = (ll > np.percentile(ll, 80)) & (bg_dist > np.percentile(bg_dist, 60))
    if np.count_nonzero(seed) > 50:
        px = crcb[seed]
        mean = 0.5 * (px.mean(axis=0) + _SKIN_MEAN)
        cov = np.cov(px.T) + np.diag([9.0, 9.0])
        ll = _gauss_loglik(crcb, mean, cov)
    skin = np.clip(ll - ll.max(), -30, 0) / 30.0 + 1.0  # 0 .. 1
    bgs = np.clip(bg_dist / 6.0, 0, 1)
    return (0.5 * skin + 0.5 * bgs).astype(np.float32)


def _fill_small_holes(mask: np.ndarray, max_area: float) -> np.ndarray:
    cnts, hier = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    out = mask.copy()
    if hier is None:
        return out
    for c, hh in zip(cnts, hier.reshape(-1, 4)):
        if hh[3] >= 0 and cv2.contourArea(c) < max_area:
            cv2.drawContours(out, [c], -1, 1, -1)
    return out


def hand_likeness(blob: np.ndarray, image_area: int) -> float:
    """Score 0..1 of how hand-like a binary blob is (size, palm disc, protrusions, solidity)."""
    area = float(np.count_nonzero(blob))
    if area < 0.005 * image_area:
        return 0.0
    sides = int(blob[0].any()) + int(blob[-1].any()) + int(blob[:, 0].any()) + int(blob[:, -1].any())
    if sides >= 3 and area > 0.6 * image_area:  # a wall, a table: the scene, not a hand in it
        return 0.0
    dt = cv2.distanceTransform(blob, cv2.DIST_L2, 5)
    r = float(dt.max())
    if r < 2:
        return 0.0
    palm_fraction = np.pi * r * r / area  # a palm disc covers 20..70 % of a hand
    cnts, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(cnts, key=cv2.contourArea)
    hull_area = cv2.contourArea(cv2.convexHull(c))
    solidity = cv2.contourArea(c) / max(hull_area, 1.0)
    size = min(1.0, area / (0.03 * image_area))
    s_palm = np.exp(-((palm_fraction - 0.4) / 0.3) ** 2)
    s_sol = np.exp(-((solidity - 0.8) / 0.25) ** 2)
    return float(size * (0.55 * s_palm + 0.45 * s_sol))


def segment(rgb: np.ndarray) -> Segmentation:
    """Segment the most hand-like region of ``rgb`` (uint8, working resolution).

    Raises
    ------
    NoHandFound
        When no candidate is hand-like; the message gives the best candidate's area.
    """
    h, w = rgb.shape[:2]
    if is_binary(rgb):
        g = rgb[:, :, 0]
        mask = (g > 127).astype(np.uint8)
        border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
        if border.mean() > 0.6:  # white background, dark hand
            mask = 1 - mask
        method = "binary"
    else:
        score = skin_score(rgb)
        if float(np.percentile(score, 99) - np.percentile(score, 1)) < 0.05:
            raise NoHandFound("no hand-like region found: the image is uniform")
        s8 = np.clip(score * 255, 0, 255).astype(np.uint8)
        s8 = cv2.GaussianBlur(s8, (5, 5), 0)
        t, _ = cv2.threshold(s8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        mask = (s8 > t).astype(np.uint8)
        method = "colour"
    k = max(3, (min(h, w) // 80) | 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    order = np.argsort(-stats[1:, cv2.CC_STAT_AREA])[:6] + 1
    scored = []
    for lab in order:
        blob = (labels == lab).astype(np.uint8)
        scored.append((hand_likeness(blob, h * w), lab))
    scored.sort(reverse=True)
    if not scored or scored[0][0] < 0.15:
        best_area = int(stats[1:, cv2.CC_STAT_AREA].max()) if n > 1 else 0
        raise NoHandFound(f"no hand-like region found (best candidate {best_area} px, "
                          f"{100.0 * best_area / (h * w):.1f} % of the image)")
    best, lab = scored[0]
    blob = (labels == lab).astype(np.uint8)
    blob = _fill_small_holes(blob, max_area=0.02 * np.count_nonzero(blob))
    hand_like = [s for s, _ in scored if s >= 0.15]
    return Segmentation(blob, method, best, len(hand_like), scored[1][0] if len(scored) > 1 else 0.0)
