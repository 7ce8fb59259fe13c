"""Named speed/accuracy presets: ``fast``, ``balanced``, ``accurate``.

Each is a :class:`~pipeline.mapper.MapperSettings` plus the early-stopping
tolerance. (Issue #4 is to re-pick them from a measured Pareto front.)
"""

from __future__ import annotations

from dataclasses import replace

from .mapper import MapperSettings

PRESETS: dict[str, MapperSettings] = {
    "fast": MapperSettings(particles=400, t_gather=1.0, t_branch=3.0, t_extend=6.0, t_end=9.0),
    "balanced": MapperSettings(particles=1000),
    "accurate": MapperSettings(particles=3000, t_gather=2.0, t_branch=6.0, t_extend=14.0, t_end=22.0),
}

#: Stop the hold phase once the mean kinetic energy per particle falls below this.
KE_TOL = 1e-3


def settings_for(preset: str, particles: int | None = None) -> MapperSettings:
    """The settings of ``preset``, with ``particles`` overriding its budget."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    s = PRESETS[preset]
    return replace(s, particles=particles) if particles else s
