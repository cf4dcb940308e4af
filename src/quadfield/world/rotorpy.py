"""RotorPy world files: axis-aligned boxes (and optional bounds) as scenario obstacle dicts.

A RotorPy world is JSON::

    {"bounds": {"extents": [xmin, xmax, ymin, ymax, zmin, zmax]},
     "blocks": [{"extents": [xmin, xmax, ymin, ymax, zmin, zmax], "color": [r, g, b]}, ...]}

with every length in m, every coordinate within the world's limit (+-1e6 m, ``world.domain``)
and every size at least 1e-6 m. "bounds" is required, "blocks" may be absent (no obstacles), and other
keys ("color", "features", ...) are ignored. Each block becomes a box dict
``{"type": "box", "center_m": [x, y, z], "size_m": [sx, sy, sz], "yaw_rad": 0.0}``; the bounds
can become six halfspace dicts (walls, floor and ceiling). Malformed files raise an
``InputError`` (a ``ValueError``) that names the file and the JSON path, e.g.
``blocks[3].extents``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from quadfield.errors import MAX_NESTING, InputError, brief, check_nesting, read_text
from quadfield.world.domain import MIN_SIZE_M, WORLD_LIMIT_M

AXES = "xyz"
MAX_BLOCKS = 1_000_000
"""Most blocks in one RotorPy world."""


def _extents(where: str, key: str, value: Any) -> list[float]:
    """``value`` checked as [xmin, xmax, ymin, ymax, zmin, zmax] (m): six finite numbers with
    min < max on every axis."""
    if not isinstance(value, list | tuple):
        raise InputError(
            where,
            key,
            f"expected a list [xmin, xmax, ymin, ymax, zmin, zmax] (m), got {_kind(value)}",
        )
    if len(value) != 6:
        raise InputError(where, key, f"expected 6 numbers, got {len(value)}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(where, f"{key}[{i}]", f"expected a number, got {_kind(v)}")
        try:
            x = float(v)
        except OverflowError:
            raise InputError(where, f"{key}[{i}]", "too large to be a float") from None
        if not math.isfinite(x):
            raise InputError(where, f"{key}[{i}]", f"{v} is not finite")
        if abs(x) > WORLD_LIMIT_M:
            raise InputError(
                where,
                f"{key}[{i}]",
                f"{x:g} m lies beyond the world's limit (+-{WORLD_LIMIT_M:g} m)",
            )
        out.append(x)
    for axis in range(3):
        lo, hi = out[2 * axis], out[2 * axis + 1]
        if lo > hi:
            raise InputError(
                where, key, f"{AXES[axis]}min {lo} m is greater than {AXES[axis]}max {hi} m"
            )
        if lo == hi:
            raise InputError(
                where,
                key,
                f"zero size along {AXES[axis]} ({AXES[axis]}min = {AXES[axis]}max = {lo} m)",
            )
        if hi - lo < MIN_SIZE_M:
            raise InputError(
                where,
                key,
                f"size {hi - lo:g} m along {AXES[axis]} is below the smallest obstacle size "
                f"({MIN_SIZE_M:g} m)",
            )
        if hi - lo > WORLD_LIMIT_M:
            raise InputError(
                where,
                key,
                f"size {hi - lo:g} m along {AXES[axis]} exceeds the world's limit "
                f"({WORLD_LIMIT_M:g} m)",
            )
    return out


def _kind(value: Any) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "a boolean"}
    if value is None:
        return "null"
    return names.get(type(value), brief(value))


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _read(path: str | Path) -> tuple[dict[str, Any], str]:
    """The file's top-level JSON object and the label naming it in errors."""
    if not isinstance(path, str | Path):
        raise InputError(
            "RotorPy world", None, f"expected a path (str or Path), got {type(path).__name__}"
        )
    where = f"RotorPy world '{path}'"
    text = read_text(path, where, what="file")
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as exc:
        raise InputError(where, None, f"not JSON: {exc}") from None
    except RecursionError:
        raise InputError(where, None, f"nested deeper than {MAX_NESTING} levels") from None
    except ValueError as exc:  # a duplicate key, an integer of more than 4300 digits
        raise InputError(where, None, f"not a valid world: {exc}") from None
    check_nesting(data, where)
    if not isinstance(data, dict):
        raise InputError(where, None, f"expected a JSON object at the top, got {_kind(data)}")
    return data, where


_MISSING = object()


def _bounds_extents(where: str, bounds: Any, key: str = "bounds") -> list[float]:
    if bounds is _MISSING:
        raise InputError(where, key, "missing")
    if not isinstance(bounds, dict):
        raise InputError(where, key, f"expected an object with 'extents', got {_kind(bounds)}")
    if "extents" not in bounds:
        raise InputError(where, f"{key}.extents", "missing")
    return _extents(where, f"{key}.extents", bounds["extents"])


def box_from_extents(extents: list[float]) -> dict[str, Any]:
    """The box obstacle dict of an axis-aligned block [xmin, xmax, ymin, ymax, zmin, zmax] (m):
    centre the midpoint (m), full sizes (m), yaw 0 rad. ``extents`` must be checked already."""
    return {
        "type": "box",
        "center_m": [
            extents[2 * a] + 0.5 * (extents[2 * a + 1] - extents[2 * a]) for a in range(3)
        ],
        "size_m": [extents[2 * a + 1] - extents[2 * a] for a in range(3)],
        "yaw_rad": 0.0,
    }


def bounds_as_halfspaces(bounds: Any) -> list[dict[str, Any]]:
    """Six halfspace dicts (m) walling in the RotorPy ``bounds``: ``{"extents": [...]}`` or the
    list [xmin, xmax, ymin, ymax, zmin, zmax] itself (m).

    In the order xmin, xmax, ymin, ymax, zmin (floor), zmax (ceiling); each ``point_m`` is the
    centre of that face and each ``normal`` points into the free space inside the bounds, the
    solid lying beyond the face (the floor at zmin has normal [0, 0, 1]).
    """
    where = "RotorPy bounds"
    if isinstance(bounds, dict):
        e = _bounds_extents(where, bounds)
    else:
        e = _extents(where, "bounds.extents", bounds)
    center = [e[2 * a] + 0.5 * (e[2 * a + 1] - e[2 * a]) for a in range(3)]
    planes = []
    for axis in range(3):
        for side, sign in ((0, 1.0), (1, -1.0)):
            point = list(center)
            point[axis] = e[2 * axis + side]
            normal = [0.0, 0.0, 0.0]
            normal[axis] = sign
            planes.append({"type": "halfspace", "point_m": point, "normal": normal})
    return planes


def load_rotorpy_world(path: str | Path, *, include_bounds: bool = False) -> list[dict[str, Any]]:
    """The obstacles of the RotorPy world file at ``path``: one box dict per block (m, rad).

    Box centres are the blocks' midpoints (m), sizes their extents (m), yaw 0 rad. With
    ``include_bounds`` the six halfspaces of ``bounds_as_halfspaces`` follow the boxes. The
    bounds are checked either way. Malformed input raises an ``InputError`` (a ``ValueError``)
    naming the file and the JSON path (``blocks[3].extents``).
    """
    data, where = _read(path)
    extents = _bounds_extents(where, data.get("bounds", _MISSING))
    blocks = data.get("blocks", [])
    if not isinstance(blocks, list):
        raise InputError(where, "blocks", f"expected a list of blocks, got {_kind(blocks)}")
    if len(blocks) > MAX_BLOCKS:
        raise InputError(where, "blocks", f"{len(blocks)} blocks, more than {MAX_BLOCKS}")
    boxes = []
    for i, block in enumerate(blocks):
        key = f"blocks[{i}]"
        if not isinstance(block, dict):
            raise InputError(where, key, f"expected an object with 'extents', got {_kind(block)}")
        if "extents" not in block:
            raise InputError(where, f"{key}.extents", "missing")
        boxes.append(box_from_extents(_extents(where, f"{key}.extents", block["extents"])))
    if include_bounds:
        boxes += bounds_as_halfspaces(extents)
    return boxes
