"""Vision stage: a hand photo or silhouette -> :class:`HandShape`."""

from .io import load_image
from .perceive import perceive
from .shape import PRESHAPES, Finger, HandShape

__all__ = ["Finger", "HandShape", "PRESHAPES", "load_image", "perceive"]
