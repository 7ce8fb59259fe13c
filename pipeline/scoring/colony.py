"""The colony as scoring sees it, and its ``colony.npz`` file."""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InvalidColony


@dataclass
class Colony:
    """Final particles in world units, plus what turns them into pixels and a footprint.

    ``frames`` optionally holds saved states: arrays ``(F, n, 2)`` of positions
    and velocities and ``(F, n)`` densities, with their times.
    """

    positions: np.ndarray  # (n, 2) world
    velocities: np.ndarray  # (n, 2)
    densities: np.ndarray  # (n,)
    masses: np.ndarray  # (n,)
    h: float
    dx: float  # pixels per world unit
    kernel: str = "gaussian"
    frames: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.positions)

    @property
    def positions_px(self) -> np.ndarray:
        return self.positions * self.dx

    @property
    def volumes(self) -> np.ndarray:
        return self.masses / np.maximum(self.densities, 1e-12)

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        extra = {f"frames_{k}": v for k, v in self.frames.items()}
        np.savez_compressed(buf, positions=self.positions, velocities=self.velocities, densities=self.densities,
                            masses=self.masses, h=self.h, dx=self.dx, kernel=np.array(self.kernel), **extra)
        return buf.getvalue()

    @classmethod
    def load(cls, path: str | Path) -> "Colony":
        """Read a ``colony.npz``; a missing, corrupt or incomplete file is an :class:`InvalidColony`."""
        p = Path(path)
        if not p.is_file():
            raise InvalidColony(f"{p}: no such colony file")
        try:
            with np.load(p, allow_pickle=False) as z:
                need = ("positions", "velocities", "densities", "masses", "h", "dx")
                missing = [k for k in need if k not in z.files]
                if missing:
                    raise InvalidColony(f"{p.name}: not a colony file (missing {', '.join(missing)})")
                frames = {k[len("frames_"):]: z[k] for k in z.files if k.startswith("frames_")}
                c = cls(z["positions"], z["velocities"], z["densities"], z["masses"], float(z["h"]), float(z["dx"]),
                        str(z["kernel"]) if "kernel" in z.files else "gaussian", frames)
        except InvalidColony:
            raise
        except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as e:
            raise InvalidColony(f"{p.name}: unreadable colony file ({e})") from None
        if c.positions.ndim != 2 or c.positions.shape[1] != 2 or len(c.masses) != len(c.positions):
            raise InvalidColony(f"{p.name}: malformed colony arrays")
        return c
