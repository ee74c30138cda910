"""Periodic cell lists (numba) for short-range sphere contacts.

A grid of ``n[d] = max(1, floor(L[d] / cutoff))`` cells per side covers the periodic box; every cell
is at least ``cutoff`` wide unless the box itself is narrower than the cutoff, in which case the
neighbour reach ``k[d] = ceil(cutoff / cell_width[d])`` grows.  Neighbour cells are visited as
(wrapped cell, integer period shift) pairs, so each periodic image of a neighbour is visited exactly
once even on grids with fewer than three cells per side; no minimum-image convention is needed.

The list is a counting sort: ``order[cell_start[c]:cell_start[c + 1]]`` are the particles in cell c.
All arrays are preallocated by :func:`allocate` and refilled in place by :func:`build`.
"""
from __future__ import annotations

import numpy as np
from numba import njit


def grid_shape(box: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Cells per side ``n`` (3,) and neighbour reach ``k`` (3,) for a contact ``cutoff`` [m]."""
    box = np.asarray(box, dtype=np.float64)
    if cutoff <= 0.0 or not np.all(box > 0.0):
        raise ValueError("cell list needs a positive cutoff and a positive box")
    n = np.maximum(1, np.floor(box / cutoff)).astype(np.int64)
    # cap the grid so that empty-cell overhead stays bounded (about 2 million cells)
    while np.prod(n) > 2_000_000:
        n = np.maximum(1, n // 2)
    width = box / n
    k = np.ceil(cutoff / width - 1e-12).astype(np.int64)
    k = np.maximum(k, 1)
    return n, k


def allocate(n_particles: int, n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Preallocate ``cell_start`` (ncell + 1,), ``order`` (P,) and ``cell_of`` (P,) int64 arrays."""
    ncell = int(np.prod(n))
    return (np.zeros(ncell + 1, dtype=np.int64), np.zeros(n_particles, dtype=np.int64),
            np.zeros(n_particles, dtype=np.int64))


@njit(cache=True, inline="always")
def cell_coord(x: float, inv_width: float, n: int) -> int:
    """Cell coordinate of a wrapped coordinate ``x`` in [0, L) (``inv_width`` = n / L); guards the
    rounding at x -> L."""
    c = int(x * inv_width)
    if c >= n:
        c = n - 1
    elif c < 0:
        c = 0
    return c


@njit(cache=True)
def build(pos, box, n, cell_start, order, cell_of):
    """Fill the cell list for wrapped positions ``pos`` (P,3) in place (counting sort, O(P + ncell))."""
    nx, ny, nz = n[0], n[1], n[2]
    wx, wy, wz = nx / box[0], ny / box[1], nz / box[2]
    ncell = nx * ny * nz
    for c in range(ncell + 1):
        cell_start[c] = 0
    P = pos.shape[0]
    for i in range(P):
        cx = cell_coord(pos[i, 0], wx, nx)
        cy = cell_coord(pos[i, 1], wy, ny)
        cz = cell_coord(pos[i, 2], wz, nz)
        c = (cx * ny + cy) * nz + cz
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
    # place particles; use cell_of as scratch-free cursor via a second pass
    for i in range(P):
        c = cell_of[i]
        # cell_start[c] is the running cursor; restored below
        order[cell_start[c]] = i
        cell_start[c] += 1
    for c in range(ncell, 0, -1):
        cell_start[c] = cell_start[c - 1]
    cell_start[0] = 0


@njit(cache=True, inline="always")
def wrap_index(c: int, n: int) -> tuple[int, int]:
    """Wrapped cell coordinate and the integer period shift of an unwrapped coordinate ``c``
    (floor division by n, done with additions: c is within a few periods of [0, n))."""
    s = 0
    while c < 0:
        c += n
        s -= 1
    while c >= n:
        c -= n
        s += 1
    return c, s


@njit(cache=True)
def neighbour_pairs_bruteforce(pos, box, cutoff):
    """Reference O(P^2 * images) list of (i, j, sx, sy, sz) with |pos_j + s*box - pos_i| < cutoff, i < j.

    Only for tests of the cell list; images up to one period away are scanned, so it requires
    ``cutoff <= min(box)``.
    """
    P = pos.shape[0]
    out = []
    for i in range(P):
        for j in range(i + 1, P):
            for sx in range(-1, 2):
                for sy in range(-1, 2):
                    for sz in range(-1, 2):
                        dx = pos[j, 0] + sx * box[0] - pos[i, 0]
                        dy = pos[j, 1] + sy * box[1] - pos[i, 1]
                        dz = pos[j, 2] + sz * box[2] - pos[i, 2]
                        if dx * dx + dy * dy + dz * dz < cutoff * cutoff:
                            out.append((i, j, sx, sy, sz))
    return out


@njit(cache=True)
def neighbour_pairs(pos, box, n, k, cell_start, order, cell_of, cutoff):
    """All (i, j, sx, sy, sz) with i < j within ``cutoff`` found through the cell list (for tests)."""
    nx, ny, nz = n[0], n[1], n[2]
    out = []
    P = pos.shape[0]
    for i in range(P):
        c = cell_of[i]
        cz = c % nz
        cy = (c // nz) % ny
        cx = c // (ny * nz)
        for ox in range(-k[0], k[0] + 1):
            wx, sx = wrap_index(cx + ox, nx)
            for oy in range(-k[1], k[1] + 1):
                wy, sy = wrap_index(cy + oy, ny)
                for oz in range(-k[2], k[2] + 1):
                    wz, sz = wrap_index(cz + oz, nz)
                    cc = (wx * ny + wy) * nz + wz
                    for a in range(cell_start[cc], cell_start[cc + 1]):
                        j = order[a]
                        if j <= i:
                            continue
                        dx = pos[j, 0] + sx * box[0] - pos[i, 0]
                        dy = pos[j, 1] + sy * box[1] - pos[i, 1]
                        dz = pos[j, 2] + sz * box[2] - pos[i, 2]
                        if dx * dx + dy * dy + dz * dz < cutoff * cutoff:
                            out.append((i, j, sx, sy, sz))
    return out
