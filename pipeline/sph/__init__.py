"""The SPH colony core (paper Eqs. 3-10). It knows nothing about hands.

A :class:`Scene` says what to model; a :class:`Simulation` marches a
:class:`ParticleState` in time, steered only by a body force and
:class:`Attractors`.
"""

from ..errors import NeighbourOverflow, SceneError, SimulationDiverged
from .kernels import KERNELS, kernel_alpha, kernel_integral, kernel_value
from .scene import TERMS, Scene, load_scene, scene_from_dict
from .setup import lattice, random_in_box
from .simulation import Simulation
from .state import Attractors, ParticleState

__all__ = [
    "KERNELS", "TERMS", "Attractors", "NeighbourOverflow", "ParticleState", "Scene", "SceneError",
    "Simulation", "SimulationDiverged", "kernel_alpha", "kernel_integral", "kernel_value", "lattice",
    "load_scene", "random_in_box", "scene_from_dict",
]
