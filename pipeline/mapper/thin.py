"""Thin parts of a shape: how far the wall sits inside them and when a cell there counts as covered.

A finger or a letter's stroke a few spacings wide has room for one or two files of
particles. The field wall (:mod:`pipeline.mapper.field`) must then sit nearer the edge
than in the palm, or it squeezes the files out; and between two sparse files the SPH
colour function dips although no particle is missing, so the fill drive must not take
those dips for holes. Both read the largest inscribed half-width near each cell of the
field grid (:func:`half_width`), from the mask's signed distance in spacings.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from .fields import CELL

#: In thin parts the wall sits at most this share of the local half-width inside the edge ...
THIN = 0.35
#: ... the half-width being the deepest point within the inset plus this many spacings.
THIN_REACH = 1.5
#: A channel with a half-width nearby under this many spacings (under 2.5 spacings wide) holds one file
#: of particles: its wall sits ``MapperSettings.channel_inset`` of the half-width inside the edge.
CHANNEL = 1.25
#: Where that half-width is below ``MapperSettings.thin_cover`` spacings, a cell counts as covered from
#: this colour (or ``cover`` where lower): a channel a few spacings wide holds one or two files of
#: particles, between which the colour dips below ``cover`` although no particle is missing there.
THIN_COVER = 0.5


def half_width(phi: np.ndarray, inset: float) -> np.ndarray:
    """Per cell, the largest inscribed half-width nearby (spacings): the deepest point within
    ``inset + THIN_REACH`` spacings (``phi`` the signed distance in spacings, negative inside)."""
    depth = np.maximum(-phi, 0.0)
    r = int(np.ceil((inset + THIN_REACH) / CELL))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    # the largest depth within the disc: a grey dilation, cells beyond the grid's edge counting for nothing
    disc = ((xx**2 + yy**2) <= r * r).astype(np.uint8)
    return cv2.dilate(np.ascontiguousarray(depth, np.float64), disc, borderType=cv2.BORDER_CONSTANT,
                      borderValue=-np.inf)


def wall_inset(phi: np.ndarray, inset: float, channel: float = THIN) -> np.ndarray:
    """The wall's inset per cell: ``inset`` spacings, less where the hand is thin.

    Where the largest inscribed half-width nearby is ``w`` (:func:`half_width`), the wall sits at
    most ``THIN * w`` inside the edge, so a finger a few spacings wide keeps
    room for more than one file of particles. Inside a channel too narrow for two files
    (``w`` under :data:`CHANNEL` spacings) it sits at ``channel * w`` instead: with
    ``channel`` above ``THIN`` the walls leave the file a band round the centre line, where
    its footprint covers the channel, rather than two half-empty files along the edges.
    """
    w = half_width(phi, inset)
    if channel == THIN:
        return np.minimum(inset, THIN * w)
    return np.minimum(inset, np.where((w < CHANNEL) & (phi < 0), channel, THIN) * w)


def cover_levels(phi: np.ndarray, inset: float, cover: float, thin_width: float) -> np.ndarray | float:
    """The colour at which each cell counts as covered: ``cover``, lowered to :data:`THIN_COVER` where the
    half-width nearby (:func:`half_width`) is below ``thin_width`` spacings inside the shape; the plain
    number ``cover`` where no cell inside is that thin.

    Examples
    --------
    >>> from scipy import ndimage
    >>> inside = np.zeros((60, 40), bool); inside[8:12] = True; inside[30:] = True  # 2 and 15 spacings wide
    >>> phi = np.where(inside, -0.5 * ndimage.distance_transform_edt(inside), 1.0)  # cells of 0.5 spacings
    >>> levels = cover_levels(phi, 1.3, 0.8, 2.5)
    >>> float(levels[10, 20]), float(levels[45, 20]), float(levels[0, 0])  # channel, wide part, outside
    (0.5, 0.8, 0.8)
    >>> cover_levels(phi, 1.3, 0.8, 0.0)
    0.8
    """
    thin = (half_width(phi, inset) < thin_width) & (phi < 0)
    if not thin.any() or cover <= THIN_COVER:
        return cover
    return np.where(thin, THIN_COVER, cover)


def kernel_wall_inset(phi: np.ndarray, inset: float, channel: float = THIN, clear: float = 0.0) -> np.ndarray:
    """The inset of the wall the SPH kernel sees, per cell: :func:`wall_inset`, stepped out past the edge in
    parts too thin for a particle to keep ``clear`` spacings from it.

    The wall adds to each particle's density the kernel mass missing beyond it, as if a half-plane
    of fluid lay there. A part narrower than a spacing holds one file of particles, and the file's
    particles cannot keep their usual half spacing from both edges, nor from the rounded end of a tip:
    that missing mass then pushes them back out of the part, toward where it widens. Where the
    half-width nearby (:func:`half_width`, outside the shape that of its nearest cell inside) is
    ``w < clear``, the wall therefore sits ``clear - w`` spacings outside the edge (a negative inset),
    so that a particle on the centre line is ``clear`` from it; elsewhere it is :func:`wall_inset`'s. ``clear = 0`` gives :func:`wall_inset` itself.

    Examples
    --------
    >>> from scipy import ndimage
    >>> inside = np.zeros((60, 40), bool); inside[10] = True; inside[30:] = True  # 0.5 and 15 spacings wide
    >>> phi = np.where(inside, -0.5 * ndimage.distance_transform_edt(inside), 1.0)  # cells of 0.5 spacings
    >>> k = kernel_wall_inset(phi, 0.0, 0.6, 0.75)
    >>> float(k[10, 20]), float(k[12, 20]), float(k[28, 20])  # in the channel, beside it, beside the wide part
    (-0.25, -0.25, 0.0)
    """
    kin = wall_inset(phi, inset, channel)
    if clear <= 0:
        return kin
    inside = phi < 0
    if not inside.any():
        return kin
    # the half-width of the part: read inside the shape, and outside at the nearest cell inside (an outside
    # cell's own reach holds only the shallow rim of the part next to it)
    w = half_width(phi, inset)
    near = ndimage.distance_transform_edt(~inside, return_distances=False, return_indices=True)
    short = np.maximum(0.0, clear - w[near[0], near[1]])
    if not short.any():
        return kin
    return kin - short
