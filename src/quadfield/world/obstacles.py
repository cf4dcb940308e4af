"""Worlds for the compiled loop: scenario obstacles as flat arrays, and the queries on them.

A world is ``kinds`` (n,) int64 and ``data`` (n, ROW) float64, one row per obstacle; the
shapes, their row layouts and the exact distance, gradient and ray kernels are in
``world.shapes``. This module turns scenario obstacle tables into such rows: the scenario
schema's models, or plain dicts in the scenario format (as the world generators and the
RotorPy importer make them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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
    "ObstacleError",
    "cast_ray",
    "describe",
    "distance_to",
    "empty_world",
    "nearest",
    "obstacle_row",
    "world_arrays",
]


class ObstacleError(ValueError):
    """Impossible geometry in obstacle ``index`` of a list: ``str(err)`` is
    ``"obstacle {index}: {problem}"``.

    ``index`` (int) is the obstacle's place in the list given to ``world_arrays`` and
    ``problem`` (str) what is wrong with it, so callers can name the key (``obstacles.3``)
    without reading the message. A ``ValueError``, as before it existed.
    """

    def __init__(self, index: int, problem: str) -> None:
        self.index = index
        self.problem = problem
        super().__init__(f"obstacle {index}: {problem}")

    def __reduce__(self) -> tuple[type[ObstacleError], tuple[int, str]]:
        return type(self), (self.index, self.problem)


_DEFAULTS: dict[str, Any] = {
    "axis": (0.0, 0.0, 1.0),
    "length_m": None,
    "yaw_rad": 0.0,
    "rotation_rpy_rad": None,
}
"""What a dict obstacle may leave out: the scenario schema's defaults (vertical infinite
cylinder, box turned by nothing)."""


class _Table:
    """Attribute access to a dict obstacle in the scenario format, with ``_DEFAULTS``."""

    def __init__(self, table: Mapping[str, Any]) -> None:
        self._table = table

    def __getattr__(self, key: str) -> Any:
        if key in self._table:
            return self._table[key]
        if key in _DEFAULTS:
            return _DEFAULTS[key]
        if key == "type":
            raise ValueError("no 'type'")
        raise ValueError(f"a {self._table['type']} needs '{key}'")


def obstacle_row(obs: Any) -> tuple[int, np.ndarray]:
    """One scenario obstacle as ``(kind, row (ROW,))``: a ``scenario.schema`` model, or a dict in
    the scenario format (SI units: m, rad; keys as in ``[[obstacles]]``, defaults as there).

    Raises ValueError (from the shape builders) for impossible geometry, an unknown type or a
    dict that lacks a required key.
    """
    if isinstance(obs, Mapping):
        obs = _Table(obs)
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
    if obs.type == "capsule":
        return row_for_capsule(np.array(obs.a_m), np.array(obs.b_m), obs.radius_m)
    raise ValueError(f"unknown obstacle type {obs.type!r}; known: {', '.join(KIND_NAMES.values())}")


def world_arrays(obstacles: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Scenario obstacles (models or dicts, see ``obstacle_row``) as the loop's ``(kinds (n,),
    data (n, ROW))`` arrays.

    Raises ``ObstacleError`` (a ValueError with ``.index`` and ``.problem``; message
    ``"obstacle {i}: {problem}"``) for the first obstacle with impossible geometry.
    """
    kinds = np.zeros(len(obstacles), dtype=np.int64)
    data = np.zeros((len(obstacles), ROW))
    for i, obs in enumerate(obstacles):
        try:
            kinds[i], data[i] = obstacle_row(obs)
        except ValueError as exc:
            raise ObstacleError(i, str(exc)) from None
    return kinds, data


def describe(obs: Any) -> str:
    """A short description of a scenario obstacle (model or dict) for messages (SI units)."""
    if isinstance(obs, Mapping):
        fields = {k: v for k, v in obs.items() if k != "type" and v is not None}
        kind = obs.get("type")
    else:
        fields = obs.model_dump(exclude={"type"}, exclude_none=True)
        kind = obs.type
    return f"{kind} " + ", ".join(
        f"{k} {list(v) if isinstance(v, tuple) else v}" for k, v in fields.items()
    )


def empty_world() -> tuple[np.ndarray, np.ndarray]:
    """A world with no obstacles: ``(kinds (0,), data (0, ROW))``."""
    return np.zeros(0, dtype=np.int64), np.zeros((0, ROW))
