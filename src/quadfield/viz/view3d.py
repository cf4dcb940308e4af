"""A 3D view of paths and obstacles (matplotlib's mplot3d, Agg).

Plane views project obstacles; this one shows them where they are, as one collection of
translucent faces: spheres and capsules as grids, cylinders as their side (with caps
when finite), boxes as their six faces, half-spaces as their boundary plane. The view is a box
that holds the paths, start, goal and every bounded obstacle; infinite cylinders and half-space
planes are cut at its faces (said in the title). When a path's extent dwarfs the obstacle
region (``figures.ZOOM_RATIO``), the box holds the obstacles, start and goal only and the path
is cut where it leaves it (said in the title too).

Surfaces are coarse on purpose (``AROUND`` facets around a round shape): the view must stay
cheap enough to draw beside the run's other figures. Past ``MAX_3D_FACES`` faces, only the
obstacles nearest the path are drawn, and the title says how many of how many.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from quadfield.sim.result import Result
from quadfield.viz.checks import (
    check_array,
    check_axes,
    check_kind,
    check_results,
    check_styles,
    check_title,
    plain_text,
    plain_text_context,
    shown,
)
from quadfield.viz.figures import (
    MIN_REGION_M,
    ZOOM_RATIO,
    _drawable,
    _label,
    _line_style,
    _title,
    new_figure,
    world_of,
)
from quadfield.viz.outlines import FAR_M, support_points_of, vector_at
from quadfield.viz.outlines import support_points as support_points  # re-exported
from quadfield.world.kinds import (
    BOX,
    BOX_CENTER,
    BOX_HALF,
    BOX_ROTATION,
    CAPSULE,
    CAPSULE_A,
    CAPSULE_B,
    CAPSULE_RADIUS,
    CYLINDER,
    CYLINDER_AXIS,
    CYLINDER_CENTER,
    CYLINDER_HALF_LENGTH,
    CYLINDER_RADIUS,
    HALFSPACE,
    HALFSPACE_NORMAL,
    HALFSPACE_POINT,
    ROW,
    SPHERE,
    SPHERE_CENTER,
    SPHERE_RADIUS,
)

AROUND = 24
"""Facets around a round shape (a sphere, a cylinder, a capsule)."""
MIN_SIDE_FRACTION = 0.25
"""No side of the view box is shorter than this fraction of its longest side."""
OBSTACLE_STYLE: dict[str, Any] = {
    "color": "0.55",
    "alpha": 0.35,
    "edgecolor": "0.35",
    "linewidth": 0.25,
}
_AXES = np.eye(3)


@dataclass
class Surface:
    """One drawable piece of an obstacle's surface, in m: a grid ``(X, Y, Z)`` of equal
    shapes (a parametric surface), or ``polygons``, a list of (k, 3) planar faces."""

    grid: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    polygons: list[np.ndarray] | None = None

    def points(self) -> np.ndarray:
        """(n, 3) every vertex of the piece (m)."""
        if self.grid is not None:
            return np.stack([g.ravel() for g in self.grid], axis=1)
        assert self.polygons is not None
        return np.concatenate(self.polygons)


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = _AXES[0] if abs(axis[0]) < 0.9 else _AXES[1]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _ring(e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """(AROUND + 1, 3) unit vectors around the circle of ``e1``, ``e2`` (closed)."""
    u = np.linspace(0.0, 2.0 * math.pi, AROUND + 1)
    return np.cos(u)[:, None] * e1 + np.sin(u)[:, None] * e2


def _grid(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return points[..., 0], points[..., 1], points[..., 2]


def _axis_span(
    centre: np.ndarray, axis: np.ndarray, half: float, low: np.ndarray, high: np.ndarray
) -> tuple[float, float] | None:
    """The part [t0, t1] (m) of the axis ``centre + t axis``, |t| <= ``half``, inside the box
    [low, high] (slab by slab), or None when it misses the box."""
    t0, t1 = -half, half
    for k in range(3):
        if abs(axis[k]) < 1e-12:
            if not low[k] <= centre[k] <= high[k]:
                return None
            continue
        a, b = sorted(((low[k] - centre[k]) / axis[k], (high[k] - centre[k]) / axis[k]))
        t0, t1 = max(t0, a), min(t1, b)
    return (t0, t1) if t1 > t0 else None


def _plane_in_box(
    point: np.ndarray, normal: np.ndarray, low: np.ndarray, high: np.ndarray
) -> np.ndarray | None:
    """(k, 3) the polygon where the plane through ``point`` with ``normal`` cuts the box
    [low, high] (m), its vertices in order around the normal; None if it misses the box."""
    corners = np.array([[(low, high)[(c >> k) & 1][k] for k in range(3)] for c in range(8)])
    side = (corners - point) @ normal
    cuts = []
    for a in range(8):
        for k in range(3):
            b = a | (1 << k)
            if b == a:
                continue
            if (side[a] <= 0.0 <= side[b]) or (side[b] <= 0.0 <= side[a]):
                if side[a] == side[b]:
                    continue  # the edge lies in the plane: its ends are cut at other edges
                s = side[a] / (side[a] - side[b])
                cuts.append(corners[a] + s * (corners[b] - corners[a]))
    if len(cuts) < 3:
        return None
    cuts_arr = np.unique(np.round(np.array(cuts), 12), axis=0)
    if len(cuts_arr) < 3:
        return None
    e1, e2 = _frame(normal)
    middle = cuts_arr.mean(axis=0)
    angle = np.arctan2((cuts_arr - middle) @ e2, (cuts_arr - middle) @ e1)
    return cuts_arr[np.argsort(angle)]


def obstacle_surfaces(
    kind: int, row: np.ndarray, low: np.ndarray, high: np.ndarray
) -> list[Surface]:
    """The pieces of surface (m) that draw one obstacle (``kind``, ``row`` as in
    ``quadfield.world.shapes``) in the view box [low (3,), high (3,)] (m): every vertex lies
    on the obstacle's surface. Infinite cylinders and half-spaces are cut at the box; an
    obstacle wholly outside it gives no piece."""
    where = "obstacle_surfaces"
    kind = check_kind(where, kind)
    row = check_array(where, "row", row, (ROW,))
    low = check_array(where, "low", low, (3,))
    high = check_array(where, "high", high, (3,))
    return _obstacle_surfaces(kind, row, low, high)


def _obstacle_surfaces(
    kind: int, row: np.ndarray, low: np.ndarray, high: np.ndarray
) -> list[Surface]:
    if kind == SPHERE:
        centre, radius = vector_at(row, SPHERE_CENTER), row[SPHERE_RADIUS]
        u = np.linspace(0.0, 2.0 * math.pi, AROUND + 1)
        v = np.linspace(0.0, math.pi, AROUND // 2 + 1)
        sin_v, cos_v = np.sin(v)[:, None], np.cos(v)[:, None]
        unit = np.stack(
            np.broadcast_arrays(sin_v * np.cos(u), sin_v * np.sin(u), cos_v), axis=-1
        )  # (len(v), len(u), 3) unit vectors
        return [Surface(grid=_grid(centre + radius * unit))]
    if kind == CYLINDER:
        centre, axis = vector_at(row, CYLINDER_CENTER), vector_at(row, CYLINDER_AXIS)
        radius, half = row[CYLINDER_RADIUS], row[CYLINDER_HALF_LENGTH]
        span = _axis_span(centre, axis, min(half, FAR_M), low, high)
        if span is None:
            return []
        ring = radius * _ring(*_frame(axis))
        ends = [centre + t * axis for t in span]
        side = Surface(grid=_grid(np.stack([ends[0] + ring, ends[1] + ring])))
        if math.isinf(half):
            return [side]  # cut by the view: no caps
        return [side, Surface(polygons=[end + ring[:-1] for end in ends])]
    if kind == BOX:
        centre, half = vector_at(row, BOX_CENTER), vector_at(row, BOX_HALF)
        R = row[BOX_ROTATION : BOX_ROTATION + 9].reshape(3, 3)
        faces = []
        for k in range(3):
            first, second = [m for m in range(3) if m != k]
            for sign in (-1.0, 1.0):
                square = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
                local = np.zeros((4, 3))
                local[:, k] = sign
                local[:, first] = [s[0] for s in square]
                local[:, second] = [s[1] for s in square]
                faces.append(centre + (local * half) @ R.T)
        return [Surface(polygons=faces)]
    if kind == HALFSPACE:
        polygon = _plane_in_box(
            vector_at(row, HALFSPACE_POINT), vector_at(row, HALFSPACE_NORMAL), low, high
        )
        return [] if polygon is None else [Surface(polygons=[polygon])]
    if kind == CAPSULE:
        a, b, radius = vector_at(row, CAPSULE_A), vector_at(row, CAPSULE_B), row[CAPSULE_RADIUS]
        length = float(np.linalg.norm(b - a))
        w = (b - a) / length if length > 1e-12 else _AXES[2]
        ring = _ring(*_frame(w))
        phi = np.linspace(0.0, 0.5 * math.pi, AROUND // 4 + 1)
        rows = [a + radius * (np.sin(p) * ring - np.cos(p) * w) for p in phi]
        rows += [b + radius * (np.cos(p) * ring + np.sin(p) * w) for p in phi]
        return [Surface(grid=_grid(np.stack(rows)))]
    raise ValueError(f"unknown obstacle kind {kind}")


def view_box(
    results: Result | Sequence[Result],
) -> tuple[np.ndarray, np.ndarray, bool]:
    """(low (3,), high (3,), cut) the view box (m) of ``results``: the paths, start, goal and
    every bounded obstacle (its exact extent along x, y, z), padded, no side under
    ``MIN_SIDE_FRACTION`` of the longest; a half-space plane normal to an axis is taken in
    when it lies within one box size. ``cut``: the paths dwarf the obstacle region
    (``ZOOM_RATIO``), so the box leaves them out and cuts them."""
    res = check_results("view_box", results)
    kinds, data = world_of(res[0])
    return _view_box(res, kinds, data)


def _extents(kinds: np.ndarray, data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(low (m, 3), high (m, 3)) every obstacle's exact extent along x, y, z (m)."""
    directions = np.concatenate([_AXES, -_AXES])
    low, high = np.empty((len(kinds), 3)), np.empty((len(kinds), 3))
    for kind in np.unique(kinds):
        of_kind = kinds == kind
        extent = support_points_of(int(kind), data[of_kind], directions)  # (m, 6, 3)
        high[of_kind] = extent[:, [0, 1, 2], [0, 1, 2]]
        low[of_kind] = extent[:, [3, 4, 5], [0, 1, 2]]
    return low, high


def _view_box(
    res: list[Result], kinds: np.ndarray, data: np.ndarray
) -> tuple[np.ndarray, np.ndarray, bool]:
    scenario = res[0].scenario
    r = scenario.navigation.radius_m
    ends = np.array([scenario.start.position_m, scenario.goal.position_m], dtype=float)
    low, high = ends.min(axis=0) - r, ends.max(axis=0) + r
    ob_low, ob_high = _extents(kinds, data)
    with np.errstate(all="ignore"):
        bounded = np.isfinite(ob_low) & np.isfinite(ob_high) & (ob_high - ob_low < 0.5 * FAR_M)
    for k in range(3):
        if bounded[:, k].any():
            low[k] = min(low[k], float(ob_low[bounded[:, k], k].min()))
            high[k] = max(high[k], float(ob_high[bounded[:, k], k].max()))
    paths = _drawable(np.concatenate([x.position_m for x in res]))
    paths = paths[np.all(np.isfinite(paths), axis=1)]
    cut = False
    if len(paths):
        whole = np.maximum(high, paths.max(axis=0)) - np.minimum(low, paths.min(axis=0))
        cut = bool(whole.max() > ZOOM_RATIO * (high - low).max())
        if not cut:
            low, high = np.minimum(low, paths.min(axis=0)), np.maximum(high, paths.max(axis=0))
    size = float((high - low).max())
    for row in data[kinds == HALFSPACE]:
        normal, point = vector_at(row, HALFSPACE_NORMAL), vector_at(row, HALFSPACE_POINT)
        k = int(np.argmax(np.abs(normal)))
        if abs(abs(normal[k]) - 1.0) < 1e-9 and low[k] - size <= point[k] <= high[k] + size:
            low[k], high[k] = min(low[k], point[k]), max(high[k], point[k])
    size = max(float((high - low).max()), MIN_REGION_M)
    pad = 0.05 * size
    low, high = low - pad, high + pad
    short = (high - low) < MIN_SIDE_FRACTION * (size + 2 * pad)
    middle = 0.5 * (low + high)
    half = 0.5 * MIN_SIDE_FRACTION * (size + 2 * pad)
    low = np.where(short, middle - half, low)
    high = np.where(short, middle + half, high)
    return low, high, cut


def _inside(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return np.all((points >= low) & (points <= high), axis=1)


MAX_3D_FACES = 80_000
"""Most obstacle faces one 3D view draws (a sphere has 288, a box 6): past it, only the
obstacles nearest the path are drawn, as many as fit, and the title says how many of how
many. Matplotlib sorts and draws the faces of a 3D view; 80 000 take about 1.5 s."""


def _faces(pieces: list[Surface]) -> list[np.ndarray]:
    """The faces (k, 3) (m) of an obstacle's pieces: a grid's quads, the polygons as they are."""
    faces: list[np.ndarray] = []
    for piece in pieces:
        if piece.grid is not None:
            P = np.stack(piece.grid, axis=-1)  # (a, b, 3)
            quads = np.stack([P[:-1, :-1], P[:-1, 1:], P[1:, 1:], P[1:, :-1]], axis=2)
            faces += list(quads.reshape(-1, 4, 3))
        else:
            assert piece.polygons is not None
            faces += list(piece.polygons)
    return faces


def _nearest_first(
    results: Sequence[Result],
    kinds: np.ndarray,
    data: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """Indices of the obstacles in the order they are drawn: nearest the paths first (the
    distance (m) from a sample of path points to each obstacle's box along x, y, z, cut to
    the view box [low, high])."""
    paths = _drawable(np.concatenate([r.position_m for r in results]))
    paths = paths[np.all(np.isfinite(paths), axis=1)]
    if not len(paths):
        paths = np.array([results[0].scenario.start.position_m], dtype=float)
    paths = paths[:: max(1, len(paths) // 400)]
    ob_low, ob_high = _extents(kinds, data)
    ob_low, ob_high = np.clip(ob_low, low, high), np.clip(ob_high, low, high)
    nearest = np.full(len(kinds), np.inf)
    for chunk in range(0, len(kinds), 2048):
        lo, hi = ob_low[chunk : chunk + 2048, None, :], ob_high[chunk : chunk + 2048, None, :]
        gap = np.maximum(np.maximum(lo - paths[None], paths[None] - hi), 0.0)
        nearest[chunk : chunk + 2048] = np.sqrt(np.nanmin((gap**2).sum(axis=2), axis=1))
    return np.argsort(np.nan_to_num(nearest, nan=np.inf), kind="stable")


def draw_obstacles_3d(ax: Any, results: Sequence[Result], low: np.ndarray, high: np.ndarray) -> int:
    """Draw the obstacles of ``results[0]`` in the 3D axes ``ax`` within the box [low, high]
    (m), as one collection of faces whose gid is ``"obstacles"``; at most ``MAX_3D_FACES``
    faces, the obstacles nearest the path first. Returns how many obstacles were drawn
    (those that reach into the box, within the budget)."""
    where = "draw_obstacles_3d"
    check_axes(where, ax, three_d=True)
    res = check_results(where, results)
    low = check_array(where, "low", low, (3,))
    high = check_array(where, "high", high, (3,))
    kinds, data = world_of(res[0])
    drawn, _ = _draw_obstacles_3d(ax, res, kinds, data, low, high)
    return drawn


def _draw_obstacles_3d(
    ax: Any,
    res: Sequence[Result],
    kinds: np.ndarray,
    data: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
) -> tuple[int, int]:
    """(drawn, reaching): how many obstacles were drawn, and how many reach into the box."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    order = np.arange(len(kinds))
    if len(kinds) * 288 > MAX_3D_FACES:  # more than the budget may hold: nearest first
        order = _nearest_first(res, kinds, data, low, high)
    faces: list[np.ndarray] = []
    drawn = reaching = 0
    full = False
    for n in order:
        pieces = _obstacle_surfaces(int(kinds[n]), data[n], low, high)
        if not pieces:
            continue
        reaching += 1
        if full:
            continue
        more = [f for f in _faces(pieces) if np.all(np.isfinite(f))]
        if len(faces) + len(more) > MAX_3D_FACES:
            full = True
            continue
        faces += more
        drawn += 1
    if faces:
        collection = Poly3DCollection(faces, **OBSTACLE_STYLE)
        collection.set_gid("obstacles")
        # the view box is set by the caller; matplotlib's own scaling would read the padding
        # of faces with fewer vertices than others (a cap beside quads), which is not data
        ax.add_collection3d(collection, autolim=False)
    return drawn, reaching


def draw_3d(
    ax: Any, results: Result | Sequence[Result], styles: Sequence[dict] | None = None
) -> list[str]:
    """Draw path(s) (m), their shadows on the floor of the view box, obstacles, start and goal
    into the 3D axes ``ax`` at equal scale on x, y and z; returns the notes on what was cut
    ("infinite shapes cut at the view", "path cut at the obstacle region", "nearest N of M
    obstacles drawn"), for a title. ``styles``: one dict of line properties per result."""
    where = "draw_3d"
    check_axes(where, ax, three_d=True)
    res = check_results(where, results)
    styles = check_styles(where, styles, len(res))
    with plain_text_context():
        return _draw_3d(ax, res, styles)


def _draw_3d(ax: Any, res: list[Result], styles: Sequence[dict] | None) -> list[str]:
    scenario = res[0].scenario
    kinds, data = world_of(res[0])
    low, high, cut = _view_box(res, kinds, data)
    drawn, reaching = _draw_obstacles_3d(ax, res, kinds, data, low, high)
    for k, r in enumerate(res):
        path = _drawable(r.position_m)
        path[~_inside(path, low, high)] = np.nan
        ax.plot(path[:, 0], path[:, 1], np.full(len(path), low[2]), color="0.6", lw=0.8)
        ax.plot(path[:, 0], path[:, 1], path[:, 2], **_line_style(styles, k, _label(r), 1.6))
    for spot, marker, colour, size, label in (
        (scenario.start.position_m, "o", "tab:green", 7, "start"),
        (scenario.goal.position_m, "*", "tab:orange", 12, "goal"),
    ):
        ax.plot(*([c] for c in spot), marker, color=colour, ms=size, label=label)
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_zlim(low[2], high[2])
    ax.set_box_aspect(tuple(high - low), zoom=1.1)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax.view_init(elev=28.0, azim=-60.0)
    infinite = bool(
        np.any(
            ((kinds == CYLINDER) & np.isinf(data[:, CYLINDER_HALF_LENGTH])) | (kinds == HALFSPACE)
        )
    )
    notes = [
        note
        for note, on in (
            ("infinite shapes cut at the view", infinite),
            ("path cut at the obstacle region", cut),
        )
        if on
    ]
    if drawn < reaching:
        notes.append(f"nearest {drawn} of {reaching} obstacles drawn")
    return notes


def legend_3d(ax: Any) -> None:
    """The legend of a 3D panel drawn by ``draw_3d`` (paths, start, goal, obstacle), top left."""
    check_axes("legend_3d", ax, three_d=True)
    with plain_text_context():
        handles, labels = ax.get_legend_handles_labels()
        handles.append(Patch(color=OBSTACLE_STYLE["color"], alpha=0.5))
        labels.append("obstacle")
        ax.legend(handles, labels, loc="upper left", fontsize=8)


@plain_text
def plot_3d(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """Path(s) (m) and obstacles in 3D, start and goal marked, each path's shadow on the floor
    of the view box; equal scale on x, y and z (see the module docstring for what is cut).
    ``styles``: one dict of line properties per result."""
    where = "plot_3d"
    res = check_results(where, results)
    title = check_title(where, title)
    styles = check_styles(where, styles, len(res))
    fig = new_figure(7.2, 5.6)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.0, top=0.92)
    notes = _draw_3d(ax, res, styles)
    legend_3d(ax)
    heading = _title(title, f"{shown(res[0].scenario.name)}: 3D view")
    fig.suptitle(heading + (f"\n({'; '.join(notes)})" if notes else ""), fontsize=11)
    return fig
