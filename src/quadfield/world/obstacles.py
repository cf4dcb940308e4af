"""Obstacles as flat arrays for the compiled loop: exact signed distance and gradient.

A world is ``kinds`` (n,) int64 and ``data`` (n, 8) float64, one row per obstacle:

- ``SPHERE``: data[0:3] centre (m), data[3] radius (m).
- ``VERTICAL_CYLINDER`` (infinite, axis along world z): data[0:2] axis (x, y) (m), data[3] radius.
"""

import math

import numpy as np
from numba import njit

SPHERE = 0
VERTICAL_CYLINDER = 1
ROW = 8
KIND_NAMES = {SPHERE: "sphere", VERTICAL_CYLINDER: "cylinder"}


@njit(cache=True, error_model="numpy", inline="always")
def distance_to(
    kinds: np.ndarray, data: np.ndarray, i: int, px: float, py: float, pz: float
) -> tuple:
    """Signed distance (m) from point p to the surface of obstacle ``i`` (negative inside) and
    the unit gradient ``(nx, ny, nz)``: the direction from the closest surface point to p.

    At the exact centre (axis) the gradient is undefined; +x is returned. Takes the whole
    world and an index so the compiled loop makes no array views.
    """
    if kinds[i] == SPHERE:
        dx, dy, dz = px - data[i, 0], py - data[i, 1], pz - data[i, 2]
    else:
        dx, dy, dz = px - data[i, 0], py - data[i, 1], 0.0
    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
    if norm == 0.0:
        return -data[i, 3], 1.0, 0.0, 0.0
    return norm - data[i, 3], dx / norm, dy / norm, dz / norm


@njit(cache=True, error_model="numpy")
def signed_distance(kind: int, row: np.ndarray, px: float, py: float, pz: float) -> tuple:
    """Signed distance (m) from p to one obstacle given as ``kind`` and its data ``row`` (8,),
    and the unit gradient (nx, ny, nz) pointing from the closest surface point to p."""
    kinds = np.array([kind])
    return distance_to(kinds, row.reshape(1, -1), 0, px, py, pz)


@njit(cache=True, error_model="numpy", inline="always")
def nearest_obstacle(kinds: np.ndarray, data: np.ndarray, px: float, py: float, pz: float) -> tuple:
    """Nearest obstacle to p: (index, signed distance (m), nx, ny, nz). Index -1 if none.

    ``rho`` is a min over obstacles (erratum E7), not an argmin.
    """
    best, best_d, bx, by, bz = -1, np.inf, 0.0, 0.0, 0.0
    for i in range(kinds.shape[0]):
        d, nx, ny, nz = distance_to(kinds, data, i, px, py, pz)
        if d < best_d:
            best, best_d, bx, by, bz = i, d, nx, ny, nz
    return best, best_d, bx, by, bz


def empty_world() -> tuple[np.ndarray, np.ndarray]:
    """A world with no obstacles: ``(kinds (0,), data (0, 8))``."""
    return np.zeros(0, dtype=np.int64), np.zeros((0, ROW))
