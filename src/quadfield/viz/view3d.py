"""A 3D view of paths and obstacles (matplotlib's mplot3d, Agg).

Plane views project obstacles; this one shows them where they are. Each obstacle is drawn as
its own surface, translucent: spheres and capsules as grids, cylinders as their side (with caps
when finite), boxes as their six faces, half-spaces as their boundary plane. The view is a box
that holds the paths, start, goal and every bounded obstacle; infinite cylinders and half-space
planes are cut at its faces (said in the title). When a path's extent dwarfs the obstacle
region (``figures.ZOOM_RATIO``), the box holds the obstacles, start and goal only and the path
is cut where it leaves it (said in the title too).

Surfaces are coarse on purpose (``AROUND`` facets around a round shape): the view must stay
cheap enough to draw beside the run's other figures.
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
from quadfield.viz.figures import (
    ZOOM_RATIO,
    _as_list,
    _label,
    _style,
    new_figure,
    world_of,
)
from quadfield.viz.outlines import FAR_M, support_points, vector_at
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
    res = _as_list(results)
    scenario = res[0].scenario
    kinds, data = world_of(res[0])
    r = scenario.navigation.radius_m
    ends = np.array([scenario.start.position_m, scenario.goal.position_m], dtype=float)
    low, high = ends.min(axis=0) - r, ends.max(axis=0) + r
    directions = np.concatenate([_AXES, -_AXES])
    for kind, row in zip(kinds, data, strict=True):
        extent = support_points(kind, row, directions)
        for k in range(3):
            top, bottom = extent[k, k], extent[k + 3, k]
            if abs(top) < 0.5 * FAR_M and abs(bottom) < 0.5 * FAR_M:
                low[k], high[k] = min(low[k], bottom), max(high[k], top)
    paths = np.concatenate([x.position_m for x in res])
    paths = paths[np.all(np.isfinite(paths), axis=1)]
    whole = np.maximum(high, paths.max(axis=0)) - np.minimum(low, paths.min(axis=0))
    cut = bool(whole.max() > ZOOM_RATIO * (high - low).max())
    if not cut:
        low, high = np.minimum(low, paths.min(axis=0)), np.maximum(high, paths.max(axis=0))
    size = float((high - low).max())
    for kind, row in zip(kinds, data, strict=True):
        if kind != HALFSPACE:
            continue
        normal, point = vector_at(row, HALFSPACE_NORMAL), vector_at(row, HALFSPACE_POINT)
        k = int(np.argmax(np.abs(normal)))
        if abs(abs(normal[k]) - 1.0) < 1e-9 and low[k] - size <= point[k] <= high[k] + size:
            low[k], high[k] = min(low[k], point[k]), max(high[k], point[k])
    size = float((high - low).max())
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


def draw_obstacles_3d(ax: Any, results: Sequence[Result], low: np.ndarray, high: np.ndarray) -> int:
    """Draw every obstacle of ``results[0]`` in the 3D axes ``ax`` within the box [low, high]
    (m); each artist carries the gid ``"obstacle <n>"`` (n its index in the world). Returns
    how many obstacles were drawn (those that reach into the box)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    kinds, data = world_of(results[0])
    drawn = 0
    for n, (kind, row) in enumerate(zip(kinds, data, strict=True)):
        pieces = obstacle_surfaces(int(kind), row, low, high)
        for piece in pieces:
            if piece.grid is not None:
                artist = ax.plot_surface(*piece.grid, shade=False, **OBSTACLE_STYLE)
            else:
                artist = Poly3DCollection(piece.polygons, **OBSTACLE_STYLE)
                ax.add_collection3d(artist)
            artist.set_gid(f"obstacle {n}")
        drawn += bool(pieces)
    return drawn


def draw_3d(
    ax: Any, results: Result | Sequence[Result], styles: Sequence[dict] | None = None
) -> list[str]:
    """Draw path(s) (m), their shadows on the floor of the view box, obstacles, start and goal
    into the 3D axes ``ax`` at equal scale on x, y and z; returns the notes on what was cut
    ("infinite shapes cut at the view", "path cut at the obstacle region"), for a title."""
    res = _as_list(results)
    scenario = res[0].scenario
    low, high, cut = view_box(res)
    draw_obstacles_3d(ax, res, low, high)
    for k, r in enumerate(res):
        path = np.array(r.position_m, dtype=float)
        path[~_inside(path, low, high)] = np.nan
        ax.plot(path[:, 0], path[:, 1], np.full(len(path), low[2]), color="0.6", lw=0.8)
        ax.plot(path[:, 0], path[:, 1], path[:, 2], label=_label(r), lw=1.6, **_style(styles, k))
    for where, marker, colour, size, label in (
        (scenario.start.position_m, "o", "tab:green", 7, "start"),
        (scenario.goal.position_m, "*", "tab:orange", 12, "goal"),
    ):
        ax.plot(*([c] for c in where), marker, color=colour, ms=size, label=label)
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_zlim(low[2], high[2])
    ax.set_box_aspect(tuple(high - low), zoom=1.1)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax.view_init(elev=28.0, azim=-60.0)
    kinds, data = world_of(res[0])
    infinite = any(
        (k == CYLINDER and math.isinf(row[CYLINDER_HALF_LENGTH])) or k == HALFSPACE
        for k, row in zip(kinds, data, strict=True)
    )
    notes = (
        ("infinite shapes cut at the view", infinite),
        ("path cut at the obstacle region", cut),
    )
    return [note for note, on in notes if on]


def legend_3d(ax: Any) -> None:
    """The legend of a 3D panel drawn by ``draw_3d`` (paths, start, goal, obstacle), top left."""
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Patch(color=OBSTACLE_STYLE["color"], alpha=0.5))
    labels.append("obstacle")
    ax.legend(handles, labels, loc="upper left", fontsize=8)


def plot_3d(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """Path(s) (m) and obstacles in 3D, start and goal marked, each path's shadow on the floor
    of the view box; equal scale on x, y and z (see the module docstring for what is cut)."""
    res = _as_list(results)
    fig = new_figure(7.2, 5.6)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.0, top=0.92)
    notes = draw_3d(ax, res, styles)
    legend_3d(ax)
    heading = title or f"{res[0].scenario.name}: 3D view"
    fig.suptitle(heading + (f"\n({'; '.join(notes)})" if notes else ""), fontsize=11)
    return fig
