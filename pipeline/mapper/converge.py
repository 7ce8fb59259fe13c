"""Where the converge phase is measured: the two branches that run round an OK/O ring, and whether their tips met.

Examples
--------
>>> import numpy as np
>>> from types import SimpleNamespace
>>> th = np.linspace(0, 2 * np.pi, 60, endpoint=False)
>>> ring = np.column_stack([10 + 3 * np.cos(th), 10 + 3 * np.sin(th)])  # a hole of radius 3
>>> plan = SimpleNamespace(ring=ring, contact=np.array([10.0, 7.0]))  # contact at the top
>>> wall = np.column_stack([10 + 4 * np.cos(th), 10 + 4 * np.sin(th)])  # fluid all round it
>>> round(branch_tips(plan, wall)[2], 2)  # the tips met: neighbours across the contact
0.42
>>> opened = wall[np.hypot(*(wall - [10, 6]).T) > 2.5]  # a gap at the contact
>>> branch_tips(plan, opened)[2] > 3
True
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

#: Particles within this many spacings of the ring's outline belong to its two branches.
BAND = 3.0


def branch_tips(plan, positions: np.ndarray, band: float = BAND) -> tuple[np.ndarray, np.ndarray, float]:
    """The tips of the two branches round the ring of ``plan`` and the gap between them (world units).

    The fluid within ``band`` of the ring's outline, on the contact's half of
    the ring, is split by the line from the ring's centre through the contact
    point into the two branches; their tips are the closest pair across that
    line, and ``gap`` their distance (``inf`` when a side is empty).
    """
    if plan.ring is None or plan.contact is None:
        raise ValueError("this plan has no ring: branch tips exist only for the OK/O shapes")
    pos = np.asarray(positions, float).reshape(-1, 2)
    ring = np.asarray(plan.ring, float)
    centre = ring.mean(axis=0)
    d, _ = cKDTree(ring).query(pos)
    ref = np.asarray(plan.contact, float) - centre
    v = pos - centre
    cross = ref[0] * v[:, 1] - ref[1] * v[:, 0]
    near = (d < band) & (v @ ref > 0)
    a, b = pos[near & (cross > 0)], pos[near & (cross <= 0)]
    if not len(a) or not len(b):
        nan = np.full(2, np.nan)
        return nan, nan, float("inf")
    gap, j = cKDTree(b).query(a)
    i = int(np.argmin(gap))
    return a[i], b[j[i]], float(gap[i])
