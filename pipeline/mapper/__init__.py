"""Mapper stage: a :class:`~pipeline.vision.HandShape` -> what the SPH core consumes."""

from .build import MapperSettings, build_plan
from .controller import Controller
from .plan import BudgetError, ControlPlan, Phase, ideal_lattice, signed_distance

__all__ = ["BudgetError", "ControlPlan", "Controller", "MapperSettings", "Phase", "build_plan", "ideal_lattice",
           "signed_distance"]
