"""Which fingers a 21-point hand holds out: joint angles in, one probability per finger out.

Each finger is read from measurements that do not change when the hand is turned,
moved or scaled (:func:`features`): how much its chain of bones bends at each joint
(3-D angles, radians), how straight it is (tip-to-base distance over the bones'
length), how far its tip reaches from the wrist compared with its middle joint, and
how near its tip is to the thumb's (a finger closing a ring with the thumb is not
held out). The thumb gets its own measurements: its two outer joints' bend, and
its tip's distance from the index finger's and the little finger's bases.

A finger is held out with probability ``sigmoid(w . f + b)`` (:class:`FingerModel`):
one weight vector for the four fingers (each with its own bias) and one for the
thumb. The model is fitted to finger counts alone (the count is a sum of five such
coin flips: a Poisson-binomial likelihood) by ``training/fit_landmark_count.py``
on the shared datasets, judged leave-one-dataset-out; ``data/models/landmark_count.json``
holds it and ``data/models/MODEL_CARD_landmark_count.md`` what it scores.

Examples
--------
>>> pts = np.zeros((21, 3))
>>> pts[:, 1] = -np.arange(21.0)          # a degenerate straight "hand": every chain a line
>>> f = features(pts)
>>> f.shape, bool(np.allclose(f[1:, 0], 0.0))
((5, 7), True)
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

#: Landmark indices of each finger, base to tip (thumb: CMC, MCP, IP, tip; others MCP, PIP, DIP, tip).
CHAINS = ((1, 2, 3, 4), (5, 6, 7, 8), (9, 10, 11, 12), (13, 14, 15, 16), (17, 18, 19, 20))
NAMES = ("thumb", "index", "middle", "ring", "little")
TIPS = tuple(c[-1] for c in CHAINS)
#: The features' names, one row of :func:`features` per finger (the thumb's mean other things, see there).
FEATURES = ("bend_base", "bend_mid", "bend_end", "straightness", "reach", "thumb_gap", "spread")
MODEL_PATH = Path(__file__).resolve().parents[3] / "data" / "models" / "landmark_count.json"


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    """The angle between two vectors, radians (0 for a zero vector)."""
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < 1e-9 or nv < 1e-9:
        return 0.0
    return float(np.arccos(np.clip(np.dot(u, v) / (nu * nv), -1.0, 1.0)))


def palm_size(p: np.ndarray) -> float:
    """A length that grows with the hand and not with its turn: the larger of wrist-middle base and index-little base."""
    return float(max(np.linalg.norm(p[9] - p[0]), np.linalg.norm(p[17] - p[5]), 1e-6))


def features(points: np.ndarray) -> np.ndarray:
    """``(5, 7)`` rotation-, scale- and shift-free measurements per finger (thumb first) of ``(21, 3)`` landmarks.

    Columns (:data:`FEATURES`), fingers: bend at the base (wrist->MCP against MCP->PIP), the
    middle (PIP) and the end (DIP) joint; straightness |tip - MCP| / bones' length; reach
    |tip - wrist| / |PIP - wrist|; the tip's distance from the thumb tip in palm sizes;
    ``spread``, the tip's distance from the nearest other fingertip (thumb's excluded) in palm sizes.
    Thumb: bend at the CMC, MCP and IP joints; straightness; reach |tip - little base| /
    |IP - little base|; its tip's distance from the index base in palm sizes; its distance from
    the nearest fingertip in palm sizes.
    """
    p = np.asarray(points, np.float64).reshape(21, 3)
    size = palm_size(p)
    out = np.zeros((5, len(FEATURES)))
    tips = p[list(TIPS)]
    for i, chain in enumerate(CHAINS):
        a, b, c, d = (p[j] for j in chain)
        base_from = p[0]
        out[i, 0] = _angle(a - base_from, b - a)
        out[i, 1] = _angle(b - a, c - b)
        out[i, 2] = _angle(c - b, d - c)
        bones = np.linalg.norm(b - a) + np.linalg.norm(c - b) + np.linalg.norm(d - c)
        out[i, 3] = np.linalg.norm(d - a) / max(bones, 1e-9)
        others = np.delete(tips, [0, i] if i else [0], axis=0)
        if i == 0:
            anchor = p[17]
            out[i, 4] = np.linalg.norm(d - anchor) / max(np.linalg.norm(c - anchor), 1e-9)
            out[i, 5] = np.linalg.norm(d - p[5]) / size
            out[i, 6] = np.min(np.linalg.norm(tips[1:] - d, axis=1)) / size
        else:
            out[i, 4] = np.linalg.norm(d - p[0]) / max(np.linalg.norm(b - p[0]), 1e-9)
            out[i, 5] = np.linalg.norm(d - tips[0]) / size
            out[i, 6] = np.min(np.linalg.norm(others - d, axis=1)) / size
    return out


def design(f: np.ndarray) -> np.ndarray:
    """The model's inputs for one finger's features: the features and a few of their nonlinear views."""
    f = np.asarray(f, np.float64)
    bend = f[..., 0:3].sum(-1, keepdims=True)
    gap = np.log(np.maximum(f[..., 5:6], 1e-3))
    return np.concatenate([f, bend, gap], axis=-1)


@dataclass(frozen=True)
class FingerModel:
    """Per-finger logistic model: ``p = sigmoid(x . w + b)`` on :func:`design` inputs standardised by ``mean, scale``."""

    thumb_w: np.ndarray
    finger_w: np.ndarray
    bias: np.ndarray  # (5,) one per finger
    mean: np.ndarray  # (2, k): thumb's and fingers' input means
    scale: np.ndarray  # (2, k)

    def probabilities(self, feats: np.ndarray) -> np.ndarray:
        """``(..., 5)`` probability that each finger is held out, for ``(..., 5, 7)`` features."""
        x = design(feats)
        zt = ((x[..., 0, :] - self.mean[0]) / self.scale[0]) @ self.thumb_w + self.bias[0]
        zf = ((x[..., 1:, :] - self.mean[1]) / self.scale[1]) @ self.finger_w + self.bias[1:]
        z = np.concatenate([zt[..., None], zf], axis=-1)
        return 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))

    def to_json(self) -> dict:
        """The model as plain lists."""
        return {k: np.asarray(getattr(self, k)).tolist() for k in ("thumb_w", "finger_w", "bias", "mean", "scale")}

    @classmethod
    def from_json(cls, d: dict) -> "FingerModel":
        """A model from :meth:`to_json`'s dict."""
        return cls(*(np.asarray(d[k], np.float64) for k in ("thumb_w", "finger_w", "bias", "mean", "scale")))


def model_path() -> Path:
    """Where :func:`default_model` reads the finger model: ``$FLUIDHAND_FINGER_MODEL`` or :data:`MODEL_PATH`."""
    return Path(os.environ.get("FLUIDHAND_FINGER_MODEL") or MODEL_PATH)


def model_problem() -> str | None:
    """Why the finger model cannot be read (its file missing), or None."""
    path = model_path()
    return None if path.is_file() else f"missing the finger model {path}"


def default_model() -> FingerModel:
    """The fitted model: ``$FLUIDHAND_FINGER_MODEL`` when set (a model fitted without the data it is judged
    on, ``training/fit_landmark_count.py --without``), else ``data/models/landmark_count.json``."""
    return _model_at(str(model_path()))


@lru_cache(maxsize=4)
def _model_at(path: str) -> FingerModel:
    with open(path, encoding="utf-8") as f:
        return FingerModel.from_json(json.load(f)["model"])
