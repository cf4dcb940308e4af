"""Outlines of obstacles in a plane view (xy, xz, yz): every shape here is convex, so its
view is the convex hull of its projected surface points; inflating by a distance (the
C-obstacle, the influence radius) adds a circle of that radius to every point first."""

from __future__ import annotations

import math

import numpy as np

from quadfield.world.shapes import BOX, CAPSULE, CYLINDER, HALFSPACE, SPHERE

FAR_M = 1000.0
"""Infinite shapes are cut this far out (m); their outline does not set the view's limits."""
PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def _sphere_points(centre: np.ndarray, radius: float, n: int = 240) -> np.ndarray:
    k = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * k / n)
    azimuth = math.pi * (1 + 5**0.5) * k
    unit = np.stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)], -1
    )
    return centre + radius * unit


def _perpendicular_pair(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def surface_points(kind: int, row: np.ndarray) -> np.ndarray:
    """(m, 3) points (m) whose convex hull is the obstacle (infinite parts cut at FAR_M)."""
    if kind == SPHERE:
        return _sphere_points(row[:3], row[3])
    if kind == CYLINDER:
        centre, axis, radius = row[:3], row[3:6], row[6]
        half = min(row[7], FAR_M)
        e1, e2 = _perpendicular_pair(axis)
        theta = np.linspace(0, 2 * math.pi, 96, endpoint=False)
        ring = radius * (np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2)
        return np.concatenate([centre + ring + s * axis for s in (-half, half)])
    if kind == BOX:
        centre, half, R = row[:3], row[3:6], row[6:15].reshape(3, 3)
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        return centre + (signs * half) @ R.T
    if kind == CAPSULE:
        return np.concatenate([_sphere_points(row[:3], row[6]), _sphere_points(row[3:6], row[6])])
    if kind == HALFSPACE:
        point, normal = row[:3], row[3:6]
        e1, e2 = _perpendicular_pair(normal)
        corners = [point + FAR_M * (a * e1 + b * e2) for a in (-1, 1) for b in (-1, 1)]
        return np.array(corners + [c - FAR_M * normal for c in corners])
    raise ValueError(f"unknown obstacle kind {kind}")


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(h, 2) convex hull of (m, 2) points, counter-clockwise (Andrew's monotone chain)."""
    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-1] - out[-2], p - out[-2]) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def outline(
    kind: int, row: np.ndarray, plane: str, inflate_m: float = 0.0
) -> tuple[np.ndarray, bool]:
    """The obstacle's outline in ``plane`` grown by ``inflate_m`` (m): (h, 2) polygon (m) and
    whether it is bounded (an infinite shape's outline should not set the view's limits)."""
    i, j = PLANES[plane]
    flat = surface_points(kind, row)[:, [i, j]]
    bounded = bool(np.all(np.abs(flat) < 0.5 * FAR_M))
    if inflate_m > 0:
        theta = np.linspace(0, 2 * math.pi, 48, endpoint=False)
        ring = inflate_m * np.stack([np.cos(theta), np.sin(theta)], -1)
        flat = (flat[:, None, :] + ring[None, :, :]).reshape(-1, 2)
    return convex_hull(flat), bounded
