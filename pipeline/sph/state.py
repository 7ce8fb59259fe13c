"""Particle state (struct of arrays) and the external inputs that steer it.

The SPH core takes exactly two inputs from a controller: a body force per
particle and a set of attractor points. Both may be fixed values or callables
``fn(state, t)`` evaluated once per step, so closed-loop control (forces that
depend on where the particles are now) needs no special support.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Union

import numpy as np


@dataclass
class ParticleState:
    """Struct-of-arrays state of ``n`` particles (all arrays length ``n``).

    ``active`` is False for particles that left an open domain (frozen, out of
    every sum). ``mobile`` is False for kinematic particles (walls, lids): they
    take part in every sum and move with their prescribed velocity, but no
    force accelerates them.
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    m: np.ndarray
    rho: np.ndarray = field(default=None)  # type: ignore[assignment]
    p: np.ndarray = field(default=None)  # type: ignore[assignment]
    active: np.ndarray = field(default=None)  # type: ignore[assignment]
    mobile: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        n = np.asarray(self.x).size
        for name in ("x", "y", "u", "v", "m"):
            arr = np.ascontiguousarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if arr.size != n:
                raise ValueError(f"state array {name!r} has {arr.size} entries, expected {n}")
            setattr(self, name, arr.copy())
        if not np.all(np.isfinite(self.x)) or not np.all(np.isfinite(self.y)):
            raise ValueError("initial particle positions must be finite")
        if np.any(self.m <= 0) or not np.all(np.isfinite(self.m)):
            raise ValueError("particle masses must be positive and finite")
        self.rho = np.zeros(n) if self.rho is None else np.asarray(self.rho, float).copy()
        self.p = np.zeros(n) if self.p is None else np.asarray(self.p, float).copy()
        self.active = np.ones(n, bool) if self.active is None else np.asarray(self.active, bool).copy()
        self.mobile = np.ones(n, bool) if self.mobile is None else np.asarray(self.mobile, bool).copy()
        for name in ("rho", "p", "active", "mobile"):
            if getattr(self, name).size != n:
                raise ValueError(f"state array {name!r} has {getattr(self, name).size} entries, expected {n}")

    @property
    def n(self) -> int:
        return self.x.size

    @property
    def positions(self) -> np.ndarray:
        """``(n, 2)`` copy of the positions."""
        return np.column_stack([self.x, self.y])

    @property
    def velocities(self) -> np.ndarray:
        return np.column_stack([self.u, self.v])

    def kinetic_energy(self) -> float:
        a = self.active
        return float(0.5 * np.sum(self.m[a] * (self.u[a] ** 2 + self.v[a] ** 2)))

    def momentum(self) -> np.ndarray:
        return np.array([np.sum(self.m * self.u), np.sum(self.m * self.v)])

    def centroid(self) -> np.ndarray:
        a = self.active
        w = self.m[a]
        return np.array([np.sum(w * self.x[a]), np.sum(w * self.y[a])]) / max(np.sum(w), 1e-300)

    @classmethod
    def from_positions(cls, pos: np.ndarray, mass: float | np.ndarray, vel: np.ndarray | None = None) -> "ParticleState":
        pos = np.asarray(pos, float).reshape(-1, 2)
        vel = np.zeros_like(pos) if vel is None else np.asarray(vel, float).reshape(-1, 2)
        m = np.broadcast_to(np.asarray(mass, float), (pos.shape[0],))
        return cls(pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1], m)


@dataclass
class Attractors:
    """Attractor points with per-point strength and capture radius.

    ``target[i]`` names the attractor that pulls particle ``i`` (``-1``: none).
    The pull on particle ``i`` is ``strength[k] * d / max(|d|, radius[k])`` with
    ``d = points[k] - x_i``: a spring inside ``radius``, constant magnitude beyond.
    """

    points: np.ndarray  # (K, 2)
    strength: np.ndarray  # (K,)
    radius: np.ndarray  # (K,)
    target: np.ndarray  # (n,) int64

    def __post_init__(self) -> None:
        self.points = np.ascontiguousarray(self.points, float).reshape(-1, 2)
        k = self.points.shape[0]
        self.strength = np.ascontiguousarray(np.broadcast_to(np.asarray(self.strength, float), (k,)))
        self.radius = np.ascontiguousarray(np.broadcast_to(np.asarray(self.radius, float), (k,)))
        self.target = np.ascontiguousarray(self.target, np.int64).reshape(-1)
        if np.any(self.radius <= 0):
            raise ValueError("attractor radius must be positive")
        if self.target.size and (self.target.max(initial=-1) >= k or self.target.min(initial=0) < -1):
            raise ValueError(f"attractor target index out of range 0..{k - 1}")


BodyForce = Union[np.ndarray, Callable[[ParticleState, float], np.ndarray]]
AttractorInput = Union[Attractors, Callable[[ParticleState, float], Attractors], None]
