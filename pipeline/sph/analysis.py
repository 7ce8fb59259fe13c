"""Generic colony measurements: connected branches, spread."""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def clusters(points: np.ndarray, radius: float, min_size: int = 1) -> list[np.ndarray]:
    """Groups of points connected by links shorter than ``radius``, largest first.

    Groups smaller than ``min_size`` (stray particles) are dropped.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0, 0], [1, 0], [10, 0], [11, 0], [11, 1]])
    >>> [len(c) for c in clusters(pts, radius=1.5)]
    [3, 2]
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    if len(pts) == 0:
        return []
    pairs = cKDTree(pts).query_pairs(radius, output_type="ndarray")
    from scipy.sparse import coo_matrix

    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(pts), len(pts)))
    _, labels = connected_components(g, directed=False)
    groups = [np.flatnonzero(labels == k) for k in np.unique(labels)]
    groups = [g for g in groups if len(g) >= min_size]
    return sorted(groups, key=len, reverse=True)
