"""Peaks of a 1-D profile, by height, prominence and distance.

The same selection as :func:`scipy.signal.find_peaks` with ``height``,
``prominence`` and ``distance`` (and the same answer, tie for tie: the tests
compare the two on random profiles), written out because importing
``scipy.signal`` costs about 0.7 s of every cold start (it pulls in
``scipy.stats``), longer than the rest of a fast-preset imitation.

Examples
--------
>>> import numpy as np
>>> peaks, prom = find_peaks(np.array([0, 2, 1, 3, 3, 0, 1, 0.0]), height=1.5, prominence=0.5)
>>> peaks.tolist(), prom.tolist()
([1, 3], [1.0, 3.0])
"""

from __future__ import annotations

import math

import numpy as np


def local_maxima(x: np.ndarray) -> np.ndarray:
    """Indices of the local maxima of ``x``; a flat top gives its middle sample (rounded down)."""
    peaks = []
    i, last = 1, x.size - 1
    while i < last:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < last and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                peaks.append((i + ahead - 1) // 2)
                i = ahead
        i += 1
    return np.asarray(peaks, dtype=np.intp)


def prominences(x: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """How far each peak stands above the higher of the lowest points on either side before a higher sample."""
    out = np.empty(peaks.size)
    for n, p in enumerate(peaks):
        top = x[p]
        i, left = p, top
        while i >= 0 and x[i] <= top:
            left = min(left, x[i])
            i -= 1
        i, right = p, top
        while i < x.size and x[i] <= top:
            right = min(right, x[i])
            i += 1
        out[n] = top - max(left, right)
    return out


def select_by_distance(peaks: np.ndarray, priority: np.ndarray, distance: float) -> np.ndarray:
    """Mask keeping, from the highest priority down, peaks at least ``distance`` samples from a kept one."""
    d = math.ceil(distance)
    keep = np.ones(peaks.size, bool)
    order = np.argsort(priority)  # the default sort, as SciPy: equal priorities resolve the same way
    for j in order[::-1]:
        if not keep[j]:
            continue
        k = j - 1
        while k >= 0 and peaks[j] - peaks[k] < d:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < peaks.size and peaks[k] - peaks[j] < d:
            keep[k] = False
            k += 1
    return keep


def find_peaks(x: np.ndarray, height: float | None = None, prominence: float | None = None,
               distance: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Peaks of ``x`` at least ``height`` high, ``distance`` apart and ``prominence`` prominent.

    Parameters
    ----------
    x : (n,) array
        The profile.
    height, prominence : float, optional
        Lower bounds; None for none.
    distance : float, optional
        Least distance in samples between peaks (>= 1); the higher peak wins.

    Returns
    -------
    peaks : (k,) int array
        Indices into ``x``, ascending.
    prominences : (k,) float array
        The prominence of each.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    if distance is not None and distance < 1:
        raise ValueError(f"distance must be at least 1 sample, got {distance}")
    peaks = local_maxima(x)
    if height is not None:
        peaks = peaks[x[peaks] >= height]
    if distance is not None:
        peaks = peaks[select_by_distance(peaks, x[peaks], distance)]
    prom = prominences(x, peaks)
    if prominence is not None:
        keep = prom >= prominence
        peaks, prom = peaks[keep], prom[keep]
    return peaks, prom
