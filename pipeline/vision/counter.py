"""The finger-count network: how many fingers the hand in a detector's box holds up, read from the photo.

A small convolutional classifier (``training/train_counter.py``) looks at the same
square crop the mask network sees (:func:`.masker.crop_affine`, turned the same
quarter turns) and gives the probability of 0-5 extended fingers. It was trained
on the labelled counts themselves, so it sees what a mask loses: fingers pressed
together, a hand in front of a face, a blurred hand. Where it is sure
(:data:`COUNT_SURE`), the fingertips the geometry found are made to agree with it
(:func:`.recount.tips_for_count`); elsewhere the geometric count stands.

The network is ``data/models/finger_count.onnx``; ``data/models/MODEL_CARD_finger_count.md``
gives its data, command and metrics. It runs through :mod:`cv2.dnn`, nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .detector import OnnxNet
from .masker import crop, crop_affine, to_blob

MODEL_PATH = Path(__file__).resolve().parents[2] / "data" / "models" / "finger_count.onnx"
#: The count network's reading replaces the geometric count when its probability is at least this.
#: Chosen before looking at the pipeline's results, from the training script's held-out table
#: (the hands it was this sure of it counted right on 100 %, at 0.6 on 96.6 %).
COUNT_SURE = 0.8
#: The side of the square crop the network reads (pixels): the crop is the mask network's
#: (:func:`.masker.crop_affine`, the same place and extent), sampled at this resolution.
SIDE = 144


@dataclass(frozen=True)
class CountReading:
    """The count network's answer: the likeliest count, its probability and all six.

    Examples
    --------
    >>> r = CountReading.from_probabilities([0.05, 0.05, 0.85, 0.03, 0.01, 0.01])
    >>> r.count, r.confidence, r.sure
    (2, 0.85, True)
    """

    count: int
    confidence: float
    probabilities: tuple[float, ...]

    @classmethod
    def from_probabilities(cls, p) -> "CountReading":
        """The reading of a probability vector over 0, 1, ... fingers."""
        p = np.asarray(p, float).reshape(-1)
        if p.size == 0 or not np.isfinite(p).all():
            raise ValueError(f"CountReading: need finite probabilities, got {p!r}")
        k = int(np.argmax(p))
        return cls(k, float(p[k]), tuple(float(v) for v in p))

    @property
    def sure(self) -> bool:
        """Whether :attr:`confidence` reaches :data:`COUNT_SURE`."""
        return self.confidence >= COUNT_SURE


class Counter(OnnxNet):
    """The ONNX finger-count network (default file :data:`MODEL_PATH`) through :mod:`cv2.dnn`, loaded on first use."""

    DEFAULT_PATH = MODEL_PATH

    def forward(self, blob: np.ndarray) -> np.ndarray:
        """Probabilities ``(1, 6)`` of 0-5 fingers for a blob of :func:`.masker.to_blob`."""
        return self.run(blob, ["count"])[0]

    def read(self, rgb: np.ndarray, box: tuple[float, float, float, float], quarter_turns: int = 0,
             mirrored: bool = True) -> CountReading:
        """The count in the crop around ``box``, shown turned ``quarter_turns`` anticlockwise (as the mask network).

        With ``mirrored`` (the default) the probabilities are the mean of the crop's and its mirror
        image's: a left hand and a right hand hold up the same fingers, and the network, trained on
        both, errs differently on the two (``benchmarks/eval_counter.py``: on the true boxes of
        hands of sessions it never saw, 72.6 -> 75.8 % exact). It costs a second run of the network.
        """
        c = crop(rgb, crop_affine(box, side=SIDE), SIDE)
        if quarter_turns % 4:
            c = np.ascontiguousarray(np.rot90(c, quarter_turns))
        p = self.forward(to_blob(c))[0]
        if mirrored:
            p = 0.5 * (p + self.forward(to_blob(np.ascontiguousarray(c[:, ::-1])))[0])
        return CountReading.from_probabilities(p)


@lru_cache(maxsize=1)
def default_counter() -> Counter:
    """The bundled count network, shared by every call."""
    return Counter()
