"""fluidhand: a colony of SPH fluid particles that imitates a human hand.

Stages, data flowing one way: :mod:`pipeline.vision` (image -> HandShape),
:mod:`pipeline.mapper` (HandShape -> ControlPlan), :mod:`pipeline.sph`
(the colony), :mod:`pipeline.scoring` (colony vs hand).
"""

__version__ = "0.1.0"


def __getattr__(name):  # lazy: `import pipeline.sph` alone must not load vision or OpenCV
    if name == "perceive":
        from .vision import perceive

        return perceive
    if name in ("imitate", "Imitation"):
        from . import imitation as _m

        return getattr(_m, name)
    if name == "score":
        from .scoring import score

        return score
    raise AttributeError(f"module 'pipeline' has no attribute {name!r}")


__all__ = ["imitate", "perceive", "score"]
