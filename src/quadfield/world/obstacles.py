"""Worlds for the compiled loop: scenario obstacles as flat arrays, and the queries on them.

A world is ``kinds`` (n,) int64 and ``data`` (n, ROW) float64, one row per obstacle; the
shapes, their row layouts and the exact distance, gradient and ray kernels are in
``world.shapes``. This module turns scenario obstacle tables into such rows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadfield.model.frames import rotation_WB
from quadfield.world.shapes import (
    BOX,
    CAPSULE,
    CYLINDER,
    HALFSPACE,
    KIND_NAMES,
    ROW,
    SPHERE,
    cast_ray,
    distance_to,
    nearest,
    row_for_box,
    row_for_capsule,
    row_for_cylinder,
    row_for_halfspace,
    row_for_sphere,
)

__all__ = [
    "BOX",
    "CAPSULE",
    "CYLINDER",
    "HALFSPACE",
    "KIND_NAMES",
    "ROW",
    "SPHERE",
    "cast_ray",
    "describe",
    "distance_to",
    "empty_world",
    "nearest",
    "obstacle_row",
    "world_arrays",
]


def obstacle_row(obs: Any) -> tuple[int, np.ndarray]:
    """One scenario obstacle table (``scenario.schema`` model) as ``(kind, row (ROW,))``.

    Raises ValueError (from the shape builders) for impossible geometry.
    """
    if obs.type == "sphere":
        return row_for_sphere(np.array(obs.center_m), obs.radius_m)
    if obs.type == "cylinder":
        centre = (
            np.array([*obs.center_m, 0.0][:3]) if len(obs.center_m) == 2 else np.array(obs.center_m)
        )
        half = np.inf if obs.length_m is None else 0.5 * obs.length_m
        if len(obs.center_m) == 2 and obs.length_m is not None:
            raise ValueError("a finite cylinder (length_m) needs a 3D center_m")
        return row_for_cylinder(centre, np.array(obs.axis), obs.radius_m, half)
    if obs.type == "box":
        rpy = obs.rotation_rpy_rad if obs.rotation_rpy_rad is not None else (0.0, 0.0, obs.yaw_rad)
        if obs.rotation_rpy_rad is not None and obs.yaw_rad != 0.0:
            raise ValueError("give yaw_rad or rotation_rpy_rad, not both")
        rotation = np.asarray(rotation_WB(*rpy))
        return row_for_box(np.array(obs.center_m), 0.5 * np.array(obs.size_m), rotation)
    if obs.type == "halfspace":
        return row_for_halfspace(np.array(obs.point_m), np.array(obs.normal))
    return row_for_capsule(np.array(obs.a_m), np.array(obs.b_m), obs.radius_m)


def world_arrays(obstacles: list[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Scenario obstacles as the loop's ``(kinds (n,), data (n, ROW))`` arrays.

    Raises ValueError naming the obstacle index for impossible geometry.
    """
    kinds = np.zeros(len(obstacles), dtype=np.int64)
    data = np.zeros((len(obstacles), ROW))
    for i, obs in enumerate(obstacles):
        try:
            kinds[i], data[i] = obstacle_row(obs)
        except ValueError as exc:
            raise ValueError(f"obstacle {i}: {exc}") from None
    return kinds, data


def describe(obs: Any) -> str:
    """A short description of a scenario obstacle for messages (SI units)."""
    fields = obs.model_dump(exclude={"type"}, exclude_none=True)
    return f"{obs.type} " + ", ".join(
        f"{k} {list(v) if isinstance(v, tuple) else v}" for k, v in fields.items()
    )


def empty_world() -> tuple[np.ndarray, np.ndarray]:
    """A world with no obstacles: ``(kinds (0,), data (0, ROW))``."""
    return np.zeros(0, dtype=np.int64), np.zeros((0, ROW))
