"""Two grid transforms the world compiler needs (`sim.khepera.compile_world`), compiled so that
building a world does not import `scipy.ndimage` (about 0.1 s of every command that simulates).

- `obstacle_distance`: the exact Euclidean distance, in pixels, from every pixel to the nearest
  obstacle pixel (0 on obstacles), as `scipy.ndimage.distance_transform_edt(bitmap == 0)`
  computes it: the square root of an exact integer squared distance, so the two agree bit for
  bit (`tests/sim/test_raster.py`).
- `label4`: the 4-connected regions of a mask, numbered 1, 2, … in the raster order of their
  first pixel, as `scipy.ndimage.label` numbers them with its default structure.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def _column_distances(bitmap: NDArray[np.uint8], big: int) -> NDArray[np.int64]:
    """Per pixel, the distance along its column to the nearest obstacle pixel (`big` if none)."""
    ny, nx = bitmap.shape
    g = np.full((ny, nx), big, dtype=np.int64)
    for x in range(nx):
        last = -1
        for y in range(ny):  # downwards: distance to the obstacle above
            if bitmap[y, x] != 0:
                last = y
            if last >= 0:
                g[y, x] = y - last
        last = -1
        for y in range(ny - 1, -1, -1):  # upwards: the one below, if nearer
            if bitmap[y, x] != 0:
                last = y
            if last >= 0 and last - y < g[y, x]:
                g[y, x] = last - y
    return g


@njit(cache=True)
def _squared_distances(bitmap: NDArray[np.uint8]) -> NDArray[np.int64]:
    """min over columns j of g[y, j]² + (x − j)²: the exact squared distance, searched outwards
    from x and stopped once (x − j)² alone is no better than the best found."""
    ny, nx = bitmap.shape
    big = ny + nx + 1
    g = _column_distances(bitmap, big)
    out = np.empty((ny, nx), dtype=np.int64)
    for y in range(ny):
        for x in range(nx):
            best = big * big * 2
            d = 0
            while d < nx and d * d < best:
                for j in (x - d, x + d):
                    if 0 <= j < nx and g[y, j] < big:
                        v = g[y, j] * g[y, j] + d * d
                        if v < best:
                            best = v
                d += 1
            out[y, x] = best
    return out


def obstacle_distance(bitmap: NDArray[np.uint8]) -> NDArray[np.float64]:
    """(ny, nx) Euclidean distance in pixels from each pixel to the nearest non-zero pixel of
    `bitmap` (which must have one)."""
    if not bitmap.any():
        raise ValueError("bitmap: no obstacle pixel to measure a distance to")
    return np.sqrt(_squared_distances(np.ascontiguousarray(bitmap, dtype=np.uint8)).astype(float))


@njit(cache=True)
def _label4(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int32], int]:
    ny, nx = mask.shape
    labels = np.zeros((ny, nx), dtype=np.int32)
    stack = np.empty(ny * nx, dtype=np.int64)
    n = 0
    for y0 in range(ny):
        for x0 in range(nx):
            if not mask[y0, x0] or labels[y0, x0] != 0:
                continue
            n += 1
            labels[y0, x0] = n
            top = 0
            stack[0] = y0 * nx + x0
            while top >= 0:
                p = stack[top]
                top -= 1
                y, x = p // nx, p % nx
                for yy, xx in ((y - 1, x), (y + 1, x), (y, x - 1), (y, x + 1)):
                    if 0 <= yy < ny and 0 <= xx < nx and mask[yy, xx] and labels[yy, xx] == 0:
                        labels[yy, xx] = n
                        top += 1
                        stack[top] = yy * nx + xx
    return labels, n


def label4(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int32], int]:
    """(labels, count): each 4-connected region of `mask` numbered from 1 in raster order of its
    first pixel, 0 outside the mask."""
    return _label4(np.ascontiguousarray(mask, dtype=np.bool_))
