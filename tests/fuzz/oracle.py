"""Independent truth for the fuzz suite: signed distances to scenario obstacles, output checks.

The signed distance of each obstacle kind is computed here from the scenario's obstacle table
alone (not from ``quadfield.world.shapes``), in decimal arithmetic with 1 600 significant
digits and exponents far past float64's: the difference of any two float64 values is then
exact, so huge sizes (1e308) and tiny ones (5e-324) are decided without overflow or rounding.
Only a turned box uses floating-point sines and cosines; its decision carries the matching
uncertainty and is left undecided (None) inside it.

Obstacle tables are dicts in the scenario format (lengths in m, angles in rad)::

    sphere     center_m, radius_m
    cylinder   center_m (2: infinite vertical; 3: along axis), radius_m, axis, length_m
    box        center_m, size_m (full sizes), yaw_rad or rotation_rpy_rad (roll, pitch, yaw)
    halfspace  point_m, normal (the solid lies opposite the normal)
    capsule    a_m, b_m, radius_m
"""

from __future__ import annotations

import decimal
import json
import math
import re
from collections.abc import Sequence
from decimal import Decimal
from typing import Any

import numpy as np

CONTEXT = decimal.Context(prec=1600, Emax=10**7, Emin=-(10**7), traps=[decimal.InvalidOperation])
"""1 600 digits: every sum or difference of two float64 values is exact."""
APPROX = decimal.Context(prec=700, Emax=10**7, Emin=-(10**7), traps=[decimal.InvalidOperation])
"""Square roots and quotients: 700 digits (float64 magnitudes span 632 orders), their error carried in the uncertainty."""
APPROX_RELATIVE = Decimal("1e-650")
"""Uncertainty (relative to the largest magnitude involved) that the 700-digit square roots and
quotients leave (none of them follows a cancelling difference)."""
ZERO = Decimal(0)
MESSAGE_MAX = 1000
"""Longest acceptable error message (characters)."""
ROTATION_ULP = 4e-16
"""Bound on the error of a float64 rotation matrix entry (dimensionless)."""


def D(value: float) -> Decimal:
    """The exact decimal value of a float (or int)."""
    return Decimal(float(value)) if not isinstance(value, Decimal) else value


def _vec(values: Sequence[float]) -> list[Decimal]:
    return [D(v) for v in values]


def _sub(a: list[Decimal], b: list[Decimal]) -> list[Decimal]:
    return [CONTEXT.subtract(x, y) for x, y in zip(a, b, strict=True)]


def _dot(a: list[Decimal], b: list[Decimal]) -> Decimal:
    total = ZERO
    for x, y in zip(a, b, strict=True):
        total = CONTEXT.add(total, CONTEXT.multiply(x, y))
    return total


def _norm(a: list[Decimal]) -> Decimal:
    return APPROX.sqrt(_dot(a, a))


def rotation(roll: float, pitch: float, yaw: float) -> list[list[float]]:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (3x3, body to world; angles in rad), in float64."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def signed_distance(obs: dict[str, Any], point: Sequence[float]) -> tuple[Decimal, Decimal] | None:
    """(signed distance (m) from ``point`` (3,) to the surface of ``obs``, negative inside;
    its uncertainty (m)), exact but for a turned box; None when the table is degenerate
    (zero normal or axis) or of an unknown kind."""
    p = _vec(point)
    kind = obs.get("type")
    if kind == "sphere":
        return CONTEXT.subtract(_norm(_sub(p, _vec(obs["center_m"]))), D(obs["radius_m"])), ZERO
    if kind == "capsule":
        a, b = _vec(obs["a_m"]), _vec(obs["b_m"])
        ab, ap = _sub(b, a), _sub(p, a)
        length2 = _dot(ab, ab)
        t = (
            ZERO
            if length2 == 0
            else min(max(APPROX.divide(_dot(ap, ab), length2), ZERO), Decimal(1))
        )
        closest = [CONTEXT.add(ai, CONTEXT.multiply(t, di)) for ai, di in zip(a, ab, strict=True)]
        return CONTEXT.subtract(_norm(_sub(p, closest)), D(obs["radius_m"])), ZERO
    if kind == "halfspace":
        n = _vec(obs["normal"])
        size = _norm(n)
        if size == 0:
            return None
        return APPROX.divide(_dot(_sub(p, _vec(obs["point_m"])), n), size), ZERO
    if kind == "cylinder":
        centre = list(obs["center_m"])
        if len(centre) == 2:
            centre, axis, half = [*centre, 0.0], [0.0, 0.0, 1.0], None
        else:
            axis = list(obs.get("axis") or (0.0, 0.0, 1.0))
            length = obs.get("length_m")
            half = None if length is None else CONTEXT.multiply(D(length), Decimal("0.5"))
        u = _vec(axis)
        size = _norm(u)
        if size == 0:
            return None
        w = _sub(p, _vec(centre))
        ratio = APPROX.divide(_dot(w, u), _dot(u, u))
        perp = [
            CONTEXT.subtract(wi, CONTEXT.multiply(ratio, ui)) for wi, ui in zip(w, u, strict=True)
        ]
        radial = _norm(perp)
        along = CONTEXT.multiply(ratio, size)
        dr = CONTEXT.subtract(radial, D(obs["radius_m"]))
        if half is None:
            return dr, ZERO
        da = CONTEXT.subtract(abs(along), half)
        return _rounded_box_distance([dr, da]), ZERO
    if kind == "box":
        rpy = obs.get("rotation_rpy_rad")
        if rpy is None:
            rpy = (0.0, 0.0, float(obs.get("yaw_rad", 0.0) or 0.0))
        w = _sub(p, _vec(obs["center_m"]))
        turned = any(float(v) != 0.0 for v in rpy)
        if turned:
            r = rotation(*(float(v) for v in rpy))
            local = [_dot(w, _vec([r[0][i], r[1][i], r[2][i]])) for i in range(3)]
            spread = CONTEXT.multiply(Decimal(ROTATION_ULP * 3), sum((abs(x) for x in w), ZERO))
        else:
            local, spread = w, ZERO
        q = [
            CONTEXT.subtract(abs(x), CONTEXT.multiply(D(s), Decimal("0.5")))
            for x, s in zip(local, obs["size_m"], strict=True)
        ]
        return _rounded_box_distance(q), spread
    return None


def _rounded_box_distance(q: list[Decimal]) -> Decimal:
    """Signed distance from per-axis excesses ``q`` (|local| - half size): the length of the
    positive parts outside, the largest (negative) one inside."""
    outside = [x for x in q if x > 0]
    if outside:
        return APPROX.sqrt(sum((CONTEXT.multiply(x, x) for x in outside), ZERO))
    return max(q)


def closer_than(obs: dict[str, Any], point: Sequence[float], limit: float) -> bool | None:
    """Whether the signed distance from ``point`` to ``obs`` is certainly below ``limit``
    (m): True or False when decided, None when the uncertainty straddles it or the table is
    degenerate."""
    found = signed_distance(obs, point)
    if found is None:
        return None
    distance, spread = found
    spread = CONTEXT.add(spread, CONTEXT.multiply(APPROX_RELATIVE, _scale(obs, point)))
    bound = D(limit)
    if CONTEXT.add(distance, spread) < bound:
        return True
    if CONTEXT.subtract(distance, spread) >= bound:
        return False
    return None


def _scale(obs: dict[str, Any], point: Sequence[float]) -> Decimal:
    """1 + the largest magnitude among the point's and the table's numbers (m)."""
    values = [abs(float(v)) for v in point]
    for value in obs.values():
        if isinstance(value, int | float) and not isinstance(value, bool):
            values.append(abs(float(value)))
        elif isinstance(value, list | tuple):
            values += [abs(float(v)) for v in value if isinstance(v, int | float)]
    return CONTEXT.add(Decimal(1), D(max(values)))


def _plain(obs: Any) -> dict[str, Any]:
    if isinstance(obs, dict):
        return obs
    return obs.model_dump(mode="python")


def integrity_violations(
    obstacles: Sequence[Any],
    positions: np.ndarray,
    metrics: dict[str, Any],
    vehicle_radius_m: float,
    *,
    tolerance_m: float = 0.0,
    relative: float = 0.0,
    limit: int = 3,
) -> list[str]:
    """What a run's stored positions (n, 3) (m) say that its metrics deny: a position inside
    an obstacle (or its bounding sphere of ``vehicle_radius_m`` touching one) in a run whose
    ``collided`` is false (so whose status is not "collided"), and a ``min_clearance_m`` larger
    than a stored position's clearance. ``tolerance_m + relative * |p|`` absorbs the rounding of
    stored values (trajectory.csv keeps 10 digits). The last row of a run stopped by a
    singularity or a divergence is left out (the loop does not judge that step). Returns up to
    ``limit`` lines."""
    found: list[str] = []
    rows = np.asarray(positions, dtype=float)
    if rows.ndim != 2 or rows.shape[0] == 0 or not obstacles:
        return found
    if metrics.get("status") in ("singular", "diverged"):
        rows = rows[:-1]
    collided = bool(metrics.get("collided"))
    clearance = metrics.get("min_clearance_m")
    tables = [_plain(o) for o in obstacles]
    step = max(1, rows.shape[0] // 400)  # at most about 400 rows per obstacle
    picked = list(range(0, rows.shape[0], step))
    if rows.shape[0] - 1 not in picked:
        picked.append(rows.shape[0] - 1)
    picked_rows = rows[picked]
    finite = np.all(np.isfinite(picked_rows), axis=1)
    slacks = tolerance_m + relative * np.max(
        np.abs(np.where(np.isfinite(picked_rows), picked_rows, 0.0)), axis=1
    )
    highest = (
        vehicle_radius_m
        if clearance is None
        else max(vehicle_radius_m, float(clearance) + vehicle_radius_m)
    )
    # rows that float64 already shows far from an obstacle need no exact decision
    undecided = [
        screen_rows(obs, picked_rows, highest + 1e-6)
        if collided is False or clearance is not None
        else None
        for obs in tables
    ]
    for k, i in enumerate(picked):
        p = rows[i]
        if not finite[k]:
            continue
        slack = float(slacks[k])
        for j, obs in enumerate(tables):
            screened = undecided[j]
            if screened is not None and not screened[k]:
                continue
            if not collided and closer_than(obs, p, vehicle_radius_m - slack):
                inside = closer_than(obs, p, -slack)
                what = "inside" if inside else f"within the vehicle radius {vehicle_radius_m} m of"
                found.append(
                    f"row {i} position {p.tolist()} is {what} obstacle {j} ({_brief(obs)}) "
                    f"but collided is false, status {metrics.get('status')!r}"
                )
            elif clearance is not None and closer_than(
                obs, p, float(clearance) + vehicle_radius_m - slack - 1e-9
            ):
                found.append(
                    f"row {i} position {p.tolist()} is closer to obstacle {j} ({_brief(obs)}) "
                    f"than min_clearance_m {clearance} allows"
                )
            if len(found) >= limit:
                return found
    if clearance is None and not collided:
        # obstacles present: the clearance is a finite number unless every one is out of reach
        reach = [j for j, obs in enumerate(tables) if closer_than(obs, rows[0], 1e300) is True]
        if reach and all(np.all(np.isfinite(r)) for r in rows[:1]):
            found.append(
                f"min_clearance_m is missing although obstacle {reach[0]} ({_brief(tables[reach[0]])}) is within reach"
            )
    return found


SCREEN_MAGNITUDE = 1e100
"""float64 screening only where every number is below this (m): squares cannot overflow."""


def screen_rows(obs: dict[str, Any], rows: np.ndarray, limit: float) -> np.ndarray | None:
    """For each row (n, 3) (m): False when float64 shows its signed distance to ``obs`` well
    above ``limit`` (m), True when it may not be; None when float64 cannot be trusted (huge
    numbers, degenerate or unknown tables) and every row needs the exact decision."""
    try:
        values = [float(v) for v in _numbers(obs)]
    except (TypeError, ValueError, OverflowError):
        return None
    scale = max([1.0, *map(abs, values), float(np.max(np.abs(rows))) if rows.size else 0.0])
    if not all(math.isfinite(v) for v in values) or scale > SCREEN_MAGNITUDE:
        return None
    margin = 1e-9 * scale
    kind = obs.get("type")
    p = np.asarray(rows, dtype=float)
    if kind == "sphere":
        d = np.linalg.norm(p - np.asarray(obs["center_m"], float), axis=1) - float(obs["radius_m"])
    elif kind == "capsule":
        a, b = np.asarray(obs["a_m"], float), np.asarray(obs["b_m"], float)
        ab = b - a
        den = float(ab @ ab)
        t = np.zeros(len(p)) if den == 0 else np.clip((p - a) @ ab / den, 0.0, 1.0)
        d = np.linalg.norm(p - (a + t[:, None] * ab), axis=1) - float(obs["radius_m"])
    elif kind == "halfspace":
        n = np.asarray(obs["normal"], float)
        size = float(np.linalg.norm(n))
        if size < 1e-100:
            return None
        d = (p - np.asarray(obs["point_m"], float)) @ (n / size)
    elif kind == "box":
        rpy = obs.get("rotation_rpy_rad") or (0.0, 0.0, float(obs.get("yaw_rad", 0.0) or 0.0))
        r = np.asarray(rotation(*(float(v) for v in rpy)))
        q = np.abs((p - np.asarray(obs["center_m"], float)) @ r) - 0.5 * np.asarray(
            obs["size_m"], float
        )
        d = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    elif kind == "cylinder":
        centre = list(obs["center_m"])
        if len(centre) == 2:
            centre, axis, length = [*centre, 0.0], [0.0, 0.0, 1.0], None
        else:
            axis, length = list(obs.get("axis") or (0.0, 0.0, 1.0)), obs.get("length_m")
        u = np.asarray(axis, float)
        size = float(np.linalg.norm(u))
        if size < 1e-100:
            return None
        u = u / size
        w = p - np.asarray(centre, float)
        along = w @ u
        dr = np.linalg.norm(w - along[:, None] * u, axis=1) - float(obs["radius_m"])
        if length is None:
            d = dr
        else:
            q = np.column_stack([dr, np.abs(along) - 0.5 * float(length)])
            d = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    else:
        return None
    return ~(d > limit + margin)


def _numbers(obs: dict[str, Any]) -> list[Any]:
    out: list[Any] = []
    for key, value in obs.items():
        if key == "type" or value is None:
            continue
        out += list(value) if isinstance(value, list | tuple) else [value]
    return out


def _brief(obs: dict[str, Any]) -> str:
    text = json.dumps({k: v for k, v in obs.items() if v is not None}, default=str)
    return text if len(text) <= 160 else text[:157] + "..."


# --- outputs and messages ---------------------------------------------------------------------


def message_problem(message: str) -> str | None:
    """Why ``message`` is not a good one-line error (None when it is): several lines, longer
    than ``MESSAGE_MAX`` characters, or raw control characters (terminal escapes)."""
    if "\n" in message or "\r" in message:
        return f"{message.count(chr(10)) + 1} lines"
    if len(message) > MESSAGE_MAX:
        return f"{len(message)} characters"
    bad = [c for c in message if not c.isprintable()]
    if bad:
        return f"raw control characters {sorted(set(map(repr, bad)))[:5]}"
    unfilled = PLACEHOLDER.search(message)
    if unfilled:
        return f"an unfilled placeholder {unfilled.group(0)}"
    return None


PLACEHOLDER = re.compile(r"\{[a-z_]+:[.\d]*[a-z]\}")
"""A format field left in a message (``{norm:.3g}``, ``{low:g}``): the text was never filled in."""


def _no_constant(name: str) -> Any:
    raise ValueError(f"non-finite token {name}")


def nonfinite_json(text: str) -> str | None:
    """Why JSON ``text`` is not finite, strict JSON (None when it is): NaN, Infinity tokens or
    numbers that overflow."""
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except ValueError as exc:
        return str(exc)[:200]

    def walk(value: Any, where: str) -> str | None:
        if isinstance(value, float) and not math.isfinite(value):
            return f"{where} = {value}"
        if isinstance(value, dict):
            for k, v in value.items():
                bad = walk(v, f"{where}.{k}")
                if bad:
                    return bad
        if isinstance(value, list):
            for k, v in enumerate(value):
                bad = walk(v, f"{where}[{k}]")
                if bad:
                    return bad
        return None

    return walk(data, "metrics")


def allowed_infinite(has_obstacles: bool, laser: bool) -> set[str]:
    """Columns that may hold +inf: ``rho`` (distance to the nearest obstacle) when there is
    none, ``rho_est`` (the sensed distance) then too, or with the laser when it sees nothing.
    Everything else, and NaN anywhere, must be finite."""
    allowed = set()
    if not has_obstacles:
        allowed |= {"rho", "rho_est"}
    if laser:
        allowed.add("rho_est")
    return allowed


def nonfinite_rows(header: Sequence[str], rows: np.ndarray, allowed: set[str]) -> str | None:
    """Why ``rows`` (n, len(header)) are not all finite (None when they are), +inf allowed in
    the ``allowed`` columns."""
    rows = np.asarray(rows, dtype=float)
    for j, name in enumerate(header):
        column = rows[:, j]
        ok = np.isfinite(column) | ((column == np.inf) if name in allowed else False)
        if not np.all(ok):
            i = int(np.argmin(ok))
            return f"row {i} of {rows.shape[0]} column {name} = {column[i]}"
    return None


def nonfinite_csv(text: str, allowed: set[str]) -> str | None:
    """Why CSV ``text`` (a header, then numbers) is not all finite numbers (None when it is),
    +inf allowed in the ``allowed`` columns."""
    lines = text.splitlines()
    if not lines:
        return "empty file"
    header = lines[0].split(",")
    rows = []
    for i, line in enumerate(lines[1:], start=1):
        cells = line.split(",")
        if len(cells) != len(header):
            return f"row {i} has {len(cells)} cells, the header {len(header)}"
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            return f"row {i}: a cell is not a number: {line[:120]!r}"
    if not rows:
        return None
    return nonfinite_rows(header, np.array(rows), allowed)


def csv_positions(text: str) -> np.ndarray:
    """The x, y, z columns (n, 3) (m) of trajectory.csv ``text``."""
    lines = text.splitlines()
    header = lines[0].split(",")
    cols = [header.index(c) for c in ("x", "y", "z")]
    rows = [[float(line.split(",")[c]) for c in cols] for line in lines[1:] if line]
    return np.array(rows, dtype=float).reshape(-1, 3)
