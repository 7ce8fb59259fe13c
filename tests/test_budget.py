"""The budget asked for is the budget used: the ideal lattice holds about ``n`` points in any shape."""

import cv2
import numpy as np
import pytest

from pipeline.geometry import ideal_lattice


def star(width: int, arms: int = 6, size: int = 300) -> np.ndarray:
    """A snowflake of ``arms`` straight arms ``width`` pixels wide."""
    m = np.zeros((size, size), np.uint8)
    c = size // 2
    for k in range(arms):
        a = 2 * np.pi * k / arms
        cv2.line(m, (c, c), (int(c + 0.45 * size * np.cos(a)), int(c + 0.45 * size * np.sin(a))), 1, width)
    return m


def letter(ch: str = "R") -> np.ndarray:
    m = np.zeros((300, 300), np.uint8)
    cv2.putText(m, ch, (40, 260), cv2.FONT_HERSHEY_SIMPLEX, 9, 1, 25)
    return m


def annulus() -> np.ndarray:
    m = np.zeros((300, 300), np.uint8)
    cv2.circle(m, (150, 150), 120, 1, -1)
    cv2.circle(m, (150, 150), 100, 0, -1)
    return m


@pytest.mark.parametrize("shape", ["star6", "star3", "R", "annulus"])
@pytest.mark.parametrize("n", [50, 200, 2000])
@pytest.mark.parametrize("inset", [0.0, 0.5])
def test_the_lattice_holds_the_budget_asked_for(shape, n, inset):
    mask = {"star6": star(6), "star3": star(3), "R": letter(), "annulus": annulus()}[shape]
    pts, dx = ideal_lattice(mask, n, inset=inset)
    assert abs(len(pts) - n) <= max(3, 0.06 * n), (shape, n, inset, len(pts), dx)
    # every point lies inside the mask (to the pixel the interpolated signed distance may reach past its edge)
    near = cv2.dilate(mask, np.ones((3, 3), np.uint8))
    assert near[np.rint(pts[:, 1]).astype(int), np.rint(pts[:, 0]).astype(int)].all()
