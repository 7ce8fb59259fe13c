"""Vision stage: a hand photo or silhouette -> :class:`HandShape`."""

from .io import load_image
from .perceive import perceive
from .shape import PRESHAPES, Finger, HandShape, Preshape

__all__ = ["Finger", "HandShape", "PRESHAPES", "Preshape", "load_image", "perceive"]
