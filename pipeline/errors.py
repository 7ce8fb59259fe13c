"""Every error fluidhand raises on purpose, in one place.

Each is a :class:`FluidhandError`, so a caller (the CLI above all) can catch
the whole family and print its one-line message instead of a traceback.
"""

from __future__ import annotations


class FluidhandError(Exception):
    """Base class: an expected failure with a one-line, user-facing message."""


class SceneError(FluidhandError, ValueError):
    """A scene (physics set-up) is invalid: bad field, value or combination."""


class SimulationDiverged(FluidhandError, ArithmeticError):
    """The SPH run produced a non-finite or runaway quantity.

    Attributes
    ----------
    step : int
        Step at which the problem was detected.
    quantity : str
        Name of the offending quantity (``'velocity'``, ``'density'`` ...).
    cause : str
        Most likely cause, e.g. the time step against its stability bound.
    """

    def __init__(self, step: int, quantity: str, cause: str):
        self.step = step
        self.quantity = quantity
        self.cause = cause
        super().__init__(f"simulation diverged at step {step}: {quantity} {cause}")


class NeighbourOverflow(FluidhandError, MemoryError):
    """Particles collapsed so densely that the neighbour lists would not fit."""


class InvalidImage(FluidhandError, ValueError):
    """The input is not a readable, sensible image."""


class NoHandFound(FluidhandError):
    """No hand-like region was found in an otherwise valid image."""


class InvalidColony(FluidhandError, ValueError):
    """A saved colony file is missing, unreadable or malformed."""


class SettingsError(FluidhandError, ValueError):
    """A mapper setting is out of its range (named in the message)."""


class BudgetError(FluidhandError, ValueError):
    """The particle budget cannot resolve the hand (fingers narrower than the particles, an empty mask)."""


class ModelMissing(FluidhandError, FileNotFoundError):
    """A model file a chosen route needs is not installed or not the file it should be (``make models``)."""
