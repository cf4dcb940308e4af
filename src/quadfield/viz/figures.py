"""Figures of results: xy, xz/yz, signals over time, laser scans (matplotlib, Agg).

Every function takes Results (compute and present are separate) and returns a Figure; obstacles
are drawn with their inflated C-obstacle (radius + r, dashed) and the influence radius
(radius + r + rho_max, dotted); start and goal are marked.

Plane views show each obstacle's projection along the view's depth axis. Where that is not also
its section at every depth (anything but a vertical prism seen from above), the panel says so:
a path drawn across a projected obstacle may pass in front of it or behind it. When a path's
extent dwarfs the obstacle region (``ZOOM_RATIO``), a plane figure gets a second row or column
of panels zoomed on the obstacles. Time-series panels span at least ``MIN_SPAN`` per unit, so
numerical noise is drawn flat. Every figure is written by ``save``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.ticker import ScalarFormatter

from quadfield.errors import InputError
from quadfield.sim.result import Result, atomic_write
from quadfield.viz.checks import (
    SHOWN_CHARS,
    check_array,
    check_axes,
    check_bool,
    check_choice,
    check_int,
    check_path,
    check_plane,
    check_real,
    check_result,
    check_results,
    check_scenario,
    check_styles,
    check_time,
    check_times,
    check_title,
    check_world,
    plain_text,
    plain_text_context,
    shown,
)
from quadfield.viz.outlines import (
    FAR_M,
    N_DIRECTIONS,
    PLANES,
    dedupe,
    flat_outlines,
    plane_directions,
)
from quadfield.world.kinds import (
    CYLINDER,
    CYLINDER_AXIS,
    CYLINDER_HALF_LENGTH,
    HALFSPACE,
    HALFSPACE_NORMAL,
    SPHERE,
)

STYLES = ({"color": "tab:blue", "ls": "-"}, {"color": "tab:red", "ls": "--"})
MIN_SPAN = {"m": 0.05, "rad": 0.005}
"""Smallest vertical span of a time-series panel, per unit of its signal (5 cm, 5 mrad): a
signal that varies less than this (numerical noise, 1e-12 m) is drawn flat in the middle."""
ZOOM_RATIO = 4.0
"""A plane figure adds panels zoomed on the obstacle region when the path's extent (m) is more
than this many times the region's (start, goal and every bounded influence region), as in the
violent Sim 3 run with the `figures` gains (design §5.1), which flies hundreds of metres."""
SCAN_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:cyan", "tab:olive", "0.35")
"""One colour per drawn laser scan, none of them a path, start or goal colour."""
AXIS_NAMES = "xyz"
DEPTH_AXIS = {"xy": 2, "xz": 1, "yz": 0}
"""The world axis each plane view looks along (the axis its obstacles are projected along)."""
MAX_FIGURE_IN = 200.0
"""Largest side of a figure (inches)."""


def new_figure(width_in: float, height_in: float) -> Figure:
    """A Figure (inches) drawn without pyplot: no GUI backend, nothing global to close."""
    width = check_real("new_figure", "width_in", width_in, positive=True)
    height = check_real("new_figure", "height_in", height_in, positive=True)
    if max(width, height) > MAX_FIGURE_IN:
        raise InputError("new_figure", None, f"a figure side must be at most {MAX_FIGURE_IN:g} in")
    return Figure(figsize=(width, height))


def save(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Save a figure to ``path`` (PNG or anything matplotlib writes; ``dpi`` dots per inch)
    atomically; returns the path. The only way figures are written: a temporary file in the
    same folder, renamed into place, removed whatever fails (drawing, encoding, the rename).
    In a figure worker whose run has ended (``background.parent_gone``), nothing is renamed
    into place.

    PNGs are compressed lightly (zlib level 1): about a fifth larger than the default and
    several times faster to encode."""
    if not isinstance(fig, Figure):
        raise InputError("save", "fig", f"expected a matplotlib Figure, got {type(fig).__name__}")
    path = check_path("save", "path", path)
    dpi = check_int("save", "dpi", dpi, 1, 2400)
    fmt = path.suffix.lstrip(".").lower() or "png"
    options: dict[str, Any] = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
    from quadfield.viz.background import check_parent

    def write(f: Any) -> None:
        with warnings.catch_warnings():
            warnings.filterwarnings(
                "ignore", message=r".*[Gg]lyph .* missing", category=UserWarning
            )
            fig.savefig(f, format=fmt, dpi=dpi, **options)
        check_parent()  # a worker whose run has ended renames nothing into place

    return atomic_write(path, write, binary=True)


def leftover_temporaries(folder: str | Path, names: Sequence[str]) -> list[Path]:
    """The temporary files that ``save`` (through ``atomic_write``: ``.<name>.<random>.tmp``)
    may have left in ``folder`` for the figures ``names`` when its process was killed while
    writing (no unit: paths)."""
    folder = check_path("leftover_temporaries", "folder", folder)
    if isinstance(names, str | bytes) or not isinstance(names, Sequence):
        raise InputError("leftover_temporaries", "names", "expected a list of file names")
    for n, name in enumerate(names):
        if not isinstance(name, str) or not name or "/" in name or "\0" in name:
            raise InputError("leftover_temporaries", f"names[{n}]", "expected a file name")
    return [p for name in names for p in folder.glob(f".{glob_escape(name)}.*.tmp")]


def glob_escape(name: str) -> str:
    """``name`` with the characters ``glob`` reads as patterns (``*?[``) matched literally."""
    import glob

    return glob.escape(name)


def _as_list(results: Result | Sequence[Result]) -> list[Result]:
    return [results] if isinstance(results, Result) else list(results)


def _label(result: Result) -> str:
    return f"{shown(result.scenario.name)} ({shown(str(result.plant), 20)})"


def _style(styles: Sequence[dict] | None, k: int) -> dict:
    chosen = styles or STYLES
    return dict(chosen[k % len(chosen)])


def world_of(result: Result) -> tuple[np.ndarray, np.ndarray]:
    """The obstacles of ``result`` as ``(kinds (n,), data (n, 16))``: ``Result.world`` or,
    when unknown, built from its scenario (m)."""
    result = check_result("world_of", result)
    if result.world is not None:
        return check_world("world_of", result.world, "result.world")
    from quadfield.world.obstacles import world_arrays

    return world_arrays(result.scenario.obstacles)


# --- time series ----------------------------------------------------------------------------


def keep_min_span(ax: Any, min_span: float) -> None:
    """Widen the y limits of ``ax`` to at least ``min_span`` (in the signal's unit: m, rad)
    around the middle of what it plots, and turn off the offset notation of its tick labels,
    so that a signal varying by 1e-12 m is drawn flat and labelled plainly."""
    check_axes("keep_min_span", ax)
    min_span = check_real("keep_min_span", "min_span", min_span, positive=True)
    values = [np.asarray(line.get_ydata(), dtype=float).ravel() for line in ax.get_lines()]
    data = np.concatenate(values) if values else np.empty(0)
    data = data[np.isfinite(data)]
    if len(data) and float(data.max() - data.min()) < min_span:
        middle = 0.5 * float(data.max() + data.min())
        ax.set_ylim(middle - 0.5 * min_span, middle + 0.5 * min_span)
    _plain_ticks(ax)


def _plain_ticks(ax: Any) -> None:
    """Tick labels as plain numbers: no offset ("1e-13+7") on either axis."""
    for axis in (ax.xaxis, ax.yaxis):
        formatter = axis.get_major_formatter()
        if isinstance(formatter, ScalarFormatter):
            formatter.set_useOffset(False)


# --- plane views ----------------------------------------------------------------------------


@dataclass
class PlaneObstacles:
    """The obstacles of one scenario seen in one plane: those drawn (``kinds`` (m,), ``data``
    (m, 16), as ``quadfield.world.shapes`` rows), the distances their outlines are grown by
    (``grows``: 0, r and r + rho_max, in m) and each grown outline's extent in the plane
    (``low``, ``high``: (3, m, 2), m; exact, from the support points along the plane's axes)."""

    plane: str
    kinds: np.ndarray
    data: np.ndarray
    grows: tuple[float, float, float]
    low: np.ndarray
    high: np.ndarray
    note: str | None
    """``"obstacles projected along y"`` where a projection is not also a section, else None."""

    def bounded(self) -> np.ndarray:
        """(3, m, 2) whether each grown outline is finite and under ``FAR_M / 2`` along each
        axis of the plane (see ``outlines.bounded_axes``): only those set a view's limits."""
        with np.errstate(all="ignore"):
            span = self.high - self.low
            return np.isfinite(self.low) & np.isfinite(self.high) & (span < 0.5 * FAR_M)


def projection_note(world: tuple[np.ndarray, np.ndarray], plane: str) -> str | None:
    """``"obstacles projected along <axis>"`` when some obstacle of ``world`` (kinds (n,),
    data (n, 16)) changes along the depth axis of ``plane``, so that its drawn outline is a
    projection and not its section at the path's depth; None when every obstacle is a prism
    along that axis (an infinite cylinder parallel to it, a half-space whose boundary contains
    it), or there are none."""
    kinds, data = check_world("projection_note", world)
    depth = DEPTH_AXIS[check_plane("projection_note", plane)]
    return _projection_note(kinds, data, depth)


def _projection_note(kinds: np.ndarray, data: np.ndarray, depth: int) -> str | None:
    along_axis = np.abs(np.abs(data[:, CYLINDER_AXIS + depth]) - 1.0) < 1e-9
    prism = (kinds == CYLINDER) & np.isinf(data[:, CYLINDER_HALF_LENGTH]) & along_axis
    prism |= (kinds == HALFSPACE) & (np.abs(data[:, HALFSPACE_NORMAL + depth]) < 1e-9)
    if np.all(prism):
        return None
    return f"obstacles projected along {AXIS_NAMES[depth]}"


def plane_obstacles(
    scenario: Any, plane: str, world: tuple[np.ndarray, np.ndarray] | None = None
) -> PlaneObstacles:
    """The obstacles of ``scenario`` in ``plane`` ("xy", "xz" or "yz"), to be drawn grown by
    0, r and r + rho_max (m). A half-space whose boundary is parallel to the view (a floor
    seen from above) is left out: it would cover the whole view. ``world``: the scenario's
    (kinds (n,), data (n, 16)) if already built (``Result.world``)."""
    scenario = check_scenario("plane_obstacles", scenario)
    plane = check_plane("plane_obstacles", plane)
    if world is None:
        from quadfield.world.obstacles import world_arrays

        world = world_arrays(scenario.obstacles)
    kinds, data = check_world("plane_obstacles", world)
    return _plane_obstacles(scenario, plane, kinds, data)


def _plane_obstacles(
    scenario: Any, plane: str, kinds: np.ndarray, data: np.ndarray
) -> PlaneObstacles:
    r = float(scenario.navigation.radius_m)
    with np.errstate(over="ignore"):
        grows = (0.0, r, float(r + scenario.navigation.rho_max_m))
    depth = DEPTH_AXIS[plane]
    flat_floor = (kinds == HALFSPACE) & (
        np.abs(np.abs(data[:, HALFSPACE_NORMAL + depth]) - 1.0) < 1e-12
    )
    kept_kinds, kept = kinds[~flat_floor], data[~flat_floor]
    axes = flat_outlines(kept_kinds, kept, plane, 4)  # (m, 4, 2) along +i, +j, -i, -j
    high0 = np.stack([axes[:, 0, 0], axes[:, 1, 1]], axis=-1)
    low0 = np.stack([axes[:, 2, 0], axes[:, 3, 1]], axis=-1)
    with np.errstate(all="ignore"):
        low = np.stack([low0 - g for g in grows])
        high = np.stack([high0 + g for g in grows])
    note = _projection_note(kinds, data, depth)
    return PlaneObstacles(plane, kept_kinds, kept, grows, low, high, note)


_OBSTACLE_STYLES: tuple[dict[str, Any], ...] = (
    {"facecolors": "0.55", "edgecolors": "0.55", "alpha": 0.6, "linewidths": 0},
    {"facecolors": "none", "edgecolors": "0.3", "linestyles": "--", "linewidths": 0.9},
    {"facecolors": "none", "edgecolors": "0.3", "linestyles": ":", "linewidths": 0.9},
)
_OBSTACLE_LABELS = ("obstacle", "C-obstacle (+ r)", "influence (+ r + ρ_max)")
VERTEX_BUDGET = 300_000
"""Most outline vertices one plane panel draws at full resolution (``N_DIRECTIONS`` per
outline, three outlines per obstacle: about 390 obstacles). Past it, each outline gets as few
of its vertices as keep its chords within ``CHORD_TOLERANCE_PX`` of the true outline (at least
``MIN_DIRECTIONS``): a world of 10 000 spheres draws in about a second a panel."""
MIN_DIRECTIONS = 32
"""Fewest vertices of a round outline drawn in a panel past ``VERTEX_BUDGET``."""
CHORD_TOLERANCE_PX = 0.05
"""Largest gap (pixels at ``ASSUMED_DPI``) between a chord of a thinned outline and the true
outline."""
ASSUMED_DPI = 200.0
"""Dots per inch the thinning is judged at (figures are written at 110)."""


def clip_convex(polygon: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The convex ``polygon`` (h, 2) (m) cut to the rectangle [low (2,), high (2,)] (m)
    (Sutherland-Hodgman, one side at a time); (0, 2) when nothing is left."""
    where = "clip_convex"
    points = check_array(where, "polygon", polygon, (None, 2))
    low = check_array(where, "low", low, (2,))
    high = check_array(where, "high", high, (2,))
    if not len(points):
        return points.reshape(0, 2)
    clipped, count = clip_convex_many(points[None], low, high)
    return clipped[0, : count[0]]


def clip_convex_many(
    polygons: np.ndarray, low: np.ndarray, high: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each of the convex ``polygons`` (m, h, 2) (m) cut to the rectangle [low (2,), high
    (2,)] (m): (m, h', 2) vertices and (m,) how many of them each polygon keeps (the rest
    repeat its last one). Sutherland-Hodgman for every polygon at once; an intersection is a
    convex combination of its edge's ends, so coordinates near the float limit stay finite."""
    points = np.asarray(polygons, dtype=float)
    m, h = points.shape[:2]
    count = np.full(m, h)
    for k in range(2):
        for bound, sign in ((low[k], 1.0), (high[k], -1.0)):
            if points.shape[1] == 0:
                break
            valid = np.arange(points.shape[1])[None, :] < count[:, None]
            following = np.roll(points, -1, axis=1)
            # the edge from the last kept vertex wraps to the first
            last = np.maximum(count - 1, 0)
            following[np.arange(m), last] = points[:, 0]
            with np.errstate(all="ignore"):
                inside = sign * (points[:, :, k] - bound) >= 0.0
                next_inside = sign * (following[:, :, k] - bound) >= 0.0
                half_p, half_q = 0.5 * points[:, :, k], 0.5 * following[:, :, k]
                s = (0.5 * bound - half_p) / (half_q - half_p)
                s = np.clip(np.nan_to_num(s, nan=0.0), 0.0, 1.0)[:, :, None]
                cut = (1.0 - s) * points + s * following
                cut[:, :, k] = bound  # exactly on the side, however far the ends lie
            keep_p = valid & inside
            keep_cut = valid & (inside != next_inside)
            out = np.stack([points, cut], axis=2).reshape(m, -1, 2)
            keep = np.stack([keep_p, keep_cut], axis=2).reshape(m, -1)
            count = keep.sum(axis=1)
            order = np.argsort(~keep, axis=1, kind="stable")
            points = np.take_along_axis(out, order[:, :, None], axis=1)[:, : max(count.max(), 1)]
            if not count.max():
                return points[:, :0], count
            pad = np.arange(points.shape[1])[None, :] >= count[:, None]
            lastv = points[np.arange(m), np.maximum(count - 1, 0)]
            points = np.where(pad[:, :, None], lastv[:, None, :], points)
    return points, count


def _directions_needed(radius_px: np.ndarray) -> np.ndarray:
    """(m,) the number of outline directions (a power of two, ``MIN_DIRECTIONS`` to
    ``N_DIRECTIONS``) whose chords stay within ``CHORD_TOLERANCE_PX`` of a round outline of
    ``radius_px`` (pixels): the sagitta r (1 - cos(pi / n)) <= tolerance."""
    with np.errstate(all="ignore"):
        wanted = math.pi * np.sqrt(np.maximum(radius_px, 0.0) / (2.0 * CHORD_TOLERANCE_PX))
    wanted = np.nan_to_num(wanted, nan=N_DIRECTIONS, posinf=N_DIRECTIONS)
    n = np.full(len(radius_px), MIN_DIRECTIONS)
    while np.any((n < wanted) & (n < N_DIRECTIONS)):
        n = np.where((n < wanted) & (n < N_DIRECTIONS), 2 * n, n)
    return n


def _grown_polygons(view: PlaneObstacles, which: np.ndarray, grow: float, n: int) -> np.ndarray:
    """(len(which), n, 2) outlines (m) of the obstacles at ``which`` grown by ``grow``."""
    flat = flat_outlines(view.kinds[which], view.data[which], view.plane, n)
    _, u = plane_directions(view.plane, n)
    with np.errstate(all="ignore"):
        return flat + grow * u


def _draw_outlines(
    ax: Any,
    view: PlaneObstacles,
    near: tuple[np.ndarray, np.ndarray] | None = None,
    px_per_m: float | None = None,
) -> None:
    """Draw ``view``'s outlines as one collection per style (obstacle, C-obstacle, influence).
    Bounded outlines set the view's limits; the others (infinite, or bigger than ``FAR_M /
    2``) are cut to the rectangle ``near`` (m) when given and do not. Outlines wholly outside
    ``near`` are left out. ``px_per_m``: the panel's scale, for thinning outlines past
    ``VERTEX_BUDGET``."""
    from matplotlib.collections import PolyCollection

    m = len(view.kinds)
    if not m:
        return
    bounded_axes_ = view.bounded()
    thin = px_per_m is not None and 3 * m * N_DIRECTIONS > VERTEX_BUDGET
    for g, (grow, style, label) in enumerate(
        zip(view.grows, _OBSTACLE_STYLES, _OBSTACLE_LABELS, strict=True)
    ):
        low, high = view.low[g], view.high[g]
        labelled = False
        drawable = np.all(np.isfinite(low) & np.isfinite(high), axis=1)
        if near is not None:
            drawable &= np.all((high >= near[0]) & (low <= near[1]), axis=1)
        bounded = np.all(bounded_axes_[g], axis=1)
        if thin:
            assert px_per_m is not None
            with np.errstate(all="ignore"):
                radius = 0.5 * np.max(high - low, axis=1) * px_per_m
            counts = _directions_needed(radius)
        else:
            counts = np.full(m, N_DIRECTIONS)
        for is_bounded in (True, False):
            polygons: list[np.ndarray] = []
            for n in np.unique(counts):
                which = np.flatnonzero(drawable & (bounded == is_bounded) & (counts == n))
                if not len(which):
                    continue
                grown = _grown_polygons(view, which, grow, int(n))
                if not is_bounded:
                    if near is None:
                        continue
                    grown, kept = clip_convex_many(grown, *near)
                    polygons += [dedupe(p[:c]) for p, c in zip(grown, kept, strict=True) if c >= 3]
                    continue
                round_ = view.kinds[which] == SPHERE
                polygons += list(grown[round_])  # a sphere's vertices never repeat
                polygons += [dedupe(p) for p in grown[~round_]]
            polygons = [p for p in polygons if len(p) >= 2 and np.all(np.isfinite(p))]
            if not polygons:
                continue
            collection = PolyCollection(polygons, closed=True, **style)
            collection.set_label("_nolegend_" if labelled else label)
            labelled = True
            # an infinite shape, cut far out, must not set the view's limits
            ax.add_collection(collection, autolim=is_bounded)


def obstacle_sections(
    ax: Any, scenario: Any, plane: str, world: tuple[np.ndarray, np.ndarray] | None = None
) -> None:
    """Draw each obstacle as seen in ``plane`` ("xy", "xz" or "yz"), with its C-obstacle (grown
    by the vehicle radius r (m), dashed) and its influence region (grown by r + rho_max (m),
    dotted). ``world``: the scenario's (kinds (n,), data (n, 16)) if already built."""
    where = "obstacle_sections"
    check_axes(where, ax)
    scenario = check_scenario(where, scenario)
    plane = check_plane(where, plane)
    if world is None:
        from quadfield.world.obstacles import world_arrays

        world = world_arrays(scenario.obstacles)
    kinds, data = check_world(where, world)
    with plain_text_context():
        view = _plane_obstacles(scenario, plane, kinds, data)
        low, high = _obstacle_region(scenario, view)
        reach = 2.0 * float((high - low).max())
        _draw_outlines(ax, view, (low - reach, high + reach))


MIN_REGION_M = 1e-3
"""Smallest side (m) of an obstacle region: a point-like one (start = goal, r = 0, no
obstacle) is widened to it, so that a view never has zero extent."""


def obstacle_region(scenario: Any, view: PlaneObstacles) -> tuple[np.ndarray, np.ndarray]:
    """(low (2,), high (2,)) corners (m) of the box in ``view``'s plane that holds the start,
    the goal (grown by the vehicle radius) and every influence outline, along each axis where
    that outline is bounded (an infinite cylinder seen from the side bounds one axis)."""
    scenario = check_scenario("obstacle_region", scenario)
    if not isinstance(view, PlaneObstacles):
        raise InputError("obstacle_region", "view", "expected PlaneObstacles (plane_obstacles)")
    return _obstacle_region(scenario, view)


def _obstacle_region(scenario: Any, view: PlaneObstacles) -> tuple[np.ndarray, np.ndarray]:
    i, j = PLANES[view.plane]
    r = float(scenario.navigation.radius_m)
    ends = np.array([scenario.start.position_m, scenario.goal.position_m], dtype=float)[:, [i, j]]
    low, high = ends.min(axis=0) - r, ends.max(axis=0) + r
    bounded = view.bounded()[2]  # the influence outlines, (m, 2)
    for k in range(2):
        if np.any(bounded[:, k]):
            low[k] = min(low[k], float(view.low[2][bounded[:, k], k].min()))
            high[k] = max(high[k], float(view.high[2][bounded[:, k], k].max()))
    return _at_least(low, high, MIN_REGION_M)


def _at_least(low: np.ndarray, high: np.ndarray, side: float) -> tuple[np.ndarray, np.ndarray]:
    """The box [low, high] (m) widened about its middle to at least ``side`` (m) per axis."""
    middle = 0.5 * (low + high)
    short = (high - low) < side
    return np.where(short, middle - 0.5 * side, low), np.where(short, middle + 0.5 * side, high)


DRAWN_LIMIT_M = 1e15
"""Path points farther than this from the origin (m) are not drawn (nor are NaN or inf
ones): beyond it a view's extent, its margins and its tick steps are no longer numbers that
can be drawn. The world's domain is far smaller (``quadfield.world.domain``)."""


def _drawable(points: np.ndarray) -> np.ndarray:
    """``points`` (float array, m) with every value that cannot be drawn (not finite, or past
    ``DRAWN_LIMIT_M``) set to NaN: a gap in a line."""
    points = np.array(points, dtype=float)
    with np.errstate(invalid="ignore"):
        points[~(np.abs(points) <= DRAWN_LIMIT_M)] = np.nan
    return points


def _path_box(results: list[Result], plane: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(low (2,), high (2,)) of every drawable path point in ``plane`` (m); None if none."""
    i, j = PLANES[plane]
    points = _drawable(np.concatenate([r.position_m[:, [i, j]] for r in results]))
    points = points[np.all(np.isfinite(points), axis=1)]
    if not len(points):
        return None
    return points.min(axis=0), points.max(axis=0)


def _union(
    box: tuple[np.ndarray, np.ndarray], other: tuple[np.ndarray, np.ndarray] | None
) -> tuple[np.ndarray, np.ndarray]:
    if other is None:
        return box
    return np.minimum(box[0], other[0]), np.maximum(box[1], other[1])


def needs_zoom(results: Result | Sequence[Result], plane: str) -> bool:
    """Whether the paths of ``results`` in ``plane`` span more than ``ZOOM_RATIO`` times the
    obstacle region (both in m, the larger side of each box)."""
    res = check_results("needs_zoom", results)
    plane = check_plane("needs_zoom", plane)
    kinds, data = world_of(res[0])
    return _dwarfed(res, _plane_obstacles(res[0].scenario, plane, kinds, data))


def _dwarfed(results: list[Result], view: PlaneObstacles) -> bool:
    low, high = _obstacle_region(results[0].scenario, view)
    path = _path_box(results, view.plane)
    if path is None:
        return False
    whole_low, whole_high = _union((low, high), path)
    return bool((whole_high - whole_low).max() > ZOOM_RATIO * (high - low).max())


def _line_style(styles: Sequence[dict] | None, k: int, label: str, lw: float) -> dict:
    """Keywords of path ``k``'s line: its label and width ``lw`` (points), then its style
    (which may set the width, or the label, too)."""
    style = _style(styles, k)
    base: dict[str, Any] = {"label": label}
    if not {"lw", "linewidth"} & set(style):
        base["lw"] = lw
    return {**base, **style}


def _panel_px_per_m(ax: Any, low: np.ndarray, high: np.ndarray) -> float:
    """Pixels (at ``ASSUMED_DPI``) per metre of a panel at equal scale that shows [low, high]."""
    width_in, height_in = ax.get_position().size * ax.get_figure().get_size_inches()
    with np.errstate(all="ignore"):
        scale = min(width_in / (high[0] - low[0]), height_in / (high[1] - low[1]))
    return float(scale * ASSUMED_DPI) if math.isfinite(scale) else 1.0


def _plane(
    ax: Any,
    results: list[Result],
    view: PlaneObstacles,
    styles: Sequence[dict] | None,
    limits: tuple[np.ndarray, np.ndarray] | None = None,
) -> None:
    """Obstacles, paths, start and goal of one plane panel, at equal scale; ``limits``
    (low (2,), high (2,)) (m) fixes the view, else it fits what is drawn."""
    i, j = PLANES[view.plane]
    scenario = results[0].scenario
    if limits is None:
        low, high = _union(_obstacle_region(scenario, view), _path_box(results, view.plane))
    else:
        low, high = limits
    if (
        limits is not None
    ):  # widen the short side to the panel's shape, so that equal scale fills it
        width_in, height_in = ax.get_position().size * ax.get_figure().get_size_inches()
        middle, half = 0.5 * (low + high), 0.5 * (high - low)
        scale = max(half[0] / width_in, half[1] / height_in)
        half = scale * np.array([width_in, height_in])
        low, high = middle - half, middle + half
    reach = 2.0 * float((high - low).max())
    near = (low - reach, high + reach)
    _draw_outlines(ax, view, near, _panel_px_per_m(ax, low, high))
    for k, res in enumerate(results):
        path = _drawable(res.position_m)
        ax.plot(path[:, i], path[:, j], **_line_style(styles, k, _label(res), 1.6))
    start, goal = scenario.start.position_m, scenario.goal.position_m
    ax.plot(start[i], start[j], "o", color="tab:green", ms=7, label="start", zorder=6)
    ax.plot(goal[i], goal[j], "*", color="tab:orange", ms=12, label="goal", zorder=6)
    ax.set_xlabel(f"{AXIS_NAMES[i]} [m]")
    ax.set_ylabel(f"{AXIS_NAMES[j]} [m]")
    ax.grid(True, alpha=0.3)
    _plain_ticks(ax)
    if limits is None:
        ax.set_aspect("equal", adjustable="datalim")
    else:
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.set_aspect("equal", adjustable="box")


def _panel_title(ax: Any, what: str | None, note: str | None) -> None:
    text = "; ".join(part for part in (what, note) if part)
    if text:
        ax.set_title(text, fontsize=9)


LEGEND_WIDTH_IN = 2.6
"""Width (inches) added to a figure whose legend sits outside its axes, on the right."""


def _plane_figure(
    results: list[Result],
    planes: Sequence[str],
    title: str,
    styles: Sequence[dict] | None,
    legend: str,
) -> Figure:
    """One panel per plane, side by side; with a zoom, the zoomed panels beside them (one
    plane) or below them (several). Legend "best" (inside) or "outside" (right of the axes)."""
    scenario = results[0].scenario
    kinds, data = world_of(results[0])
    views = [_plane_obstacles(scenario, plane, kinds, data) for plane in planes]
    zoom = any(_dwarfed(results, view) for view in views)
    cols = len(planes) * (2 if zoom and len(planes) == 1 else 1)
    rows = 2 if zoom and len(planes) > 1 else 1
    panel_w, panel_h = (5.8, 5.4) if len(planes) == 1 else (5.4, 4.3)
    extra = LEGEND_WIDTH_IN if legend == "outside" else 0.0
    titled = zoom or any(view.note for view in views)
    top_in = 0.75 if titled else 0.5
    width, height = cols * panel_w + 0.6 + extra, rows * panel_h + 0.45 + top_in
    fig = new_figure(width, height)
    axes = np.asarray(fig.subplots(rows, cols, squeeze=False))
    fig.subplots_adjust(
        left=0.7 / width,
        right=1.0 - (0.15 + extra) / width,
        bottom=0.5 / height,
        top=1.0 - top_in / height,
        wspace=0.22,
        hspace=0.3,
    )
    panels = list(axes.ravel())
    whole, zoomed = (panels[: len(planes)], panels[len(planes) :]) if zoom else (panels, [])
    for ax, view in zip(whole, views, strict=True):
        _plane(ax, results, view, styles)
        _panel_title(ax, "whole path" if zoom else None, view.note)
    for ax, view, whole_ax in zip(
        zoomed, views if zoom else [], whole if zoom else [], strict=True
    ):
        low, high = _obstacle_region(scenario, view)
        pad = 0.06 * (high - low).max()
        low, high = low - pad, high + pad
        _plane(ax, results, view, styles, (low, high))
        whole_ax.add_patch(
            Rectangle(tuple(low), *(high - low), fill=False, ls="-.", lw=1.0, color="tab:purple")
        )
        where = "left" if rows == 1 else "above"
        _panel_title(ax, f"obstacle region (framed {where})", view.note)
    legend_ax = (zoomed or whole)[0] if legend == "best" else panels[cols - 1]
    if legend == "outside":
        legend_ax.legend(loc="upper left", bbox_to_anchor=(1.03, 1.0), fontsize=8)
    else:
        legend_ax.legend(loc=_legend_place(legend_ax), fontsize=8)
    fig.suptitle(title)
    return fig


BEST_PLACE_PATHS = 300
"""Past this many outlines in a panel, a legend asked to sit where it hides least goes to the
corner of the panel that holds the fewest drawn points (``_emptiest_corner``): matplotlib's
own search ("best") costs about 0.3 ms an outline, 9 s for 10 000 obstacles."""


def _legend_place(ax: Any) -> str:
    """ "best" for a panel of at most ``BEST_PLACE_PATHS`` outlines, else the emptiest corner."""
    outlines = sum(len(c.get_paths()) for c in ax.collections)
    return "best" if outlines <= BEST_PLACE_PATHS else _emptiest_corner(ax)


def _emptiest_corner(ax: Any) -> str:
    """The corner of ``ax`` ("upper right", "upper left", "lower left", "lower right", in
    matplotlib's order of preference) whose legend-sized box holds the fewest vertices of the
    lines and outlines drawn (data coordinates, within the data limits)."""
    parts = [np.asarray(line.get_xydata(), dtype=float).reshape(-1, 2) for line in ax.get_lines()]
    for collection in ax.collections:
        parts += [path.vertices for path in collection.get_paths()]
    points = np.concatenate(parts) if parts else np.empty((0, 2))
    points = points[np.all(np.isfinite(points), axis=1)]
    (x0, y0), (x1, y1) = ax.dataLim.get_points()
    entries = len(ax.get_legend_handles_labels()[1])
    fx, fy = 0.45, min(0.6, 0.05 + 0.055 * entries)
    corners = {
        "upper right": (x1 - fx * (x1 - x0), y1 - fy * (y1 - y0), x1, y1),
        "upper left": (x0, y1 - fy * (y1 - y0), x0 + fx * (x1 - x0), y1),
        "lower left": (x0, y0, x0 + fx * (x1 - x0), y0 + fy * (y1 - y0)),
        "lower right": (x1 - fx * (x1 - x0), y0, x1, y0 + fy * (y1 - y0)),
    }
    counts = {
        name: int(
            np.count_nonzero(
                (points[:, 0] >= a)
                & (points[:, 0] <= c)
                & (points[:, 1] >= b)
                & (points[:, 1] <= d)
            )
        )
        for name, (a, b, c, d) in corners.items()
    }
    return min(counts, key=lambda name: counts[name])


def _name(result: Result) -> str:
    """The scenario name of ``result`` as figures show it (``checks.shown``)."""
    return shown(result.scenario.name)


def _title(title: str | None, default: str) -> str:
    return default if title is None else shown(title, 4 * SHOWN_CHARS)


@plain_text
def plot_xy(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
    legend: str = "best",
) -> Figure:
    """Path(s) in the horizontal plane (m) with obstacles, start and goal (report fig. 6);
    a second panel zoomed on the obstacles when the path dwarfs them (``ZOOM_RATIO``).
    ``legend``: "best" (inside, where it hides least) or "outside" (right of the axes).
    ``styles``: one dict of line properties per result (default blue, then red dashed)."""
    where = "plot_xy"
    res = check_results(where, results)
    title = check_title(where, title)
    styles = check_styles(where, styles, len(res))
    legend = check_choice(where, "legend", legend, ("best", "outside"))
    heading = _title(title, f"{_name(res[0])}: xy path")
    return _plane_figure(res, ("xy",), heading, styles, legend)


@plain_text
def plot_xz_yz(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """Path(s) in the xz and yz planes (m) with the obstacles projected along y and x (report
    fig. 7); a second row zoomed on the obstacles when the path dwarfs them. ``styles``: one
    dict of line properties per result."""
    where = "plot_xz_yz"
    res = check_results(where, results)
    title = check_title(where, title)
    styles = check_styles(where, styles, len(res))
    heading = _title(title, f"{_name(res[0])}: xz and yz paths")
    return _plane_figure(res, ("xz", "yz"), heading, styles, "best")


@plain_text
def plot_outputs(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """x, y, z (m), psi (rad) and the clearance rho (m) against t (s) (report fig. 11–12);
    each panel spans at least ``MIN_SPAN`` of its unit. Values that are not finite (a
    clearance of inf: no obstacle in range) are gaps. ``styles``: one dict per result."""
    where = "plot_outputs"
    res = check_results(where, results)
    title = check_title(where, title)
    styles = check_styles(where, styles, len(res))
    fig = new_figure(7.5, 10.0)
    axes = fig.subplots(5, 1, sharex=True)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.06, top=0.94, hspace=0.12)
    goal = res[0].scenario.goal
    targets = [*goal.position_m, goal.yaw_rad, None]
    for ax, name, unit, target in zip(
        axes, ("x", "y", "z", "psi", "rho"), ("m", "m", "m", "rad", "m"), targets, strict=True
    ):
        for k, r in enumerate(res):
            ax.plot(
                _drawable(r.t), _drawable(r.signal(name)), **_line_style(styles, k, _label(r), 1.4)
            )
        if target is not None:
            ax.axhline(target, color="tab:orange", lw=0.8, ls=":", label="goal")
        else:
            ax.axhline(0.0, color="k", lw=0.8, ls=":", label="contact")
        ax.set_ylabel(f"{'ψ' if name == 'psi' else 'ρ' if name == 'rho' else name} [{unit}]")
        ax.grid(True, alpha=0.3)
        keep_min_span(ax, MIN_SPAN[unit])
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(_title(title, f"{_name(res[0])}: outputs"))
    return fig


# --- the figures of one run -----------------------------------------------------------------

RUN_FIGURES = ("xy.png", "xz_yz.png", "outputs.png")
"""The figures ``quadfield run`` writes for every run."""
VIEW_3D_FIGURE = "view_3d.png"
"""The 3D view of path and obstacles, written by ``draw_run_figures(..., view_3d=True)``."""


def run_figures(
    result: Result, *, view_3d: bool = False
) -> list[tuple[str, Callable[[Result], Figure], int]]:
    """The figures of one run as (file name, plotting function, cost) in the order written:
    xy, xz/yz and outputs; with laser scans also scans, scan_polar and clearance; with
    ``view_3d`` the 3D view last. ``cost`` is a figure's drawing and encoding time in units of
    about 25 ms (measured on a 2-core machine, CPU time of each; it grows with the obstacles
    past a few hundred), for sharing the figures between drawers."""
    result = check_result("run_figures", result)
    view_3d = check_bool("run_figures", "view_3d", view_3d)
    return _run_figures(result, view_3d)


def _run_figures(
    result: Result, view_3d: bool
) -> list[tuple[str, Callable[[Result], Figure], int]]:
    n = len(result.world[0]) if result.world is not None else len(result.scenario.obstacles)
    plane = n // 170  # outlines: about 4 ms a panel per 100 obstacles past the budget
    figures: list[tuple[str, Callable[[Result], Figure], int]] = [
        ("xy.png", plot_xy, 4 + plane),
        ("xz_yz.png", plot_xz_yz, 6 + 2 * plane),
        ("outputs.png", plot_outputs, 6),
    ]
    if result.scans is not None and len(result.scans.t):
        figures += [
            ("scans.png", plot_scans_xy, 6 + plane),
            ("scan_polar.png", plot_scan_polar, 3),
            ("clearance.png", plot_clearance, 3),
        ]
    if view_3d:
        from quadfield.viz.view3d import MAX_3D_FACES, plot_3d

        faces = min(288 * n, MAX_3D_FACES)  # about 25 ms per 1 000 faces
        figures.append((VIEW_3D_FIGURE, plot_3d, 3 + faces // 1000))
    return figures


def share_figures(result: Result, drawers: int, *, view_3d: bool = False) -> list[list[int]]:
    """Indices into ``run_figures(result, view_3d=...)`` for each of ``drawers`` processes,
    balanced by cost (each figure to the least loaded drawer, largest first)."""
    result = check_result("share_figures", result)
    drawers = check_int("share_figures", "drawers", drawers, 1, 1024)
    view_3d = check_bool("share_figures", "view_3d", view_3d)
    figures = _run_figures(result, view_3d)
    shares: list[list[int]] = [[] for _ in range(drawers)]
    loads = [0] * drawers
    for i in sorted(range(len(figures)), key=lambda i: -figures[i][2]):
        k = loads.index(min(loads))
        shares[k].append(i)
        loads[k] += figures[i][2]
    return [sorted(share) for share in shares]


def draw_run_figures(
    result: Result,
    out: str | Path,
    indices: Sequence[int] | None = None,
    *,
    view_3d: bool = False,
) -> list[Path]:
    """Write the figures of one run (``run_figures``, or those at ``indices``) as PNGs into
    the folder ``out``; returns their paths."""
    where = "draw_run_figures"
    result = check_result(where, result)
    out = check_path(where, "out", out)
    view_3d = check_bool(where, "view_3d", view_3d)
    figures = _run_figures(result, view_3d)
    if indices is None:
        chosen = list(range(len(figures)))
    else:
        if isinstance(indices, str | bytes) or not isinstance(indices, Sequence):
            raise InputError(
                where, "indices", f"expected a list of integers, got {type(indices).__name__}"
            )
        chosen = [
            check_int(where, f"indices[{n}]", i, 0, len(figures) - 1) for n, i in enumerate(indices)
        ]
    return [save(figures[i][1](result), out / figures[i][0]) for i in chosen]


# --- laser scans ----------------------------------------------------------------------------


def _scan_index(result: Result, time_s: float) -> int:
    assert result.scans is not None
    with np.errstate(invalid="ignore"):
        gaps = np.abs(result.scans.t - time_s)
    return int(np.argmin(np.where(np.isnan(gaps), np.inf, gaps)))


@plain_text
def plot_scans_xy(
    result: Result, times_s: Sequence[float] | None = None, max_rays: int = 180
) -> Figure:
    """The xy path with laser scans drawn at ``times_s`` (s, within the run; default four
    spread over the scans), each in its own colour: the vehicle where it scanned (a diamond),
    rays from it to their hits (m), at most ``max_rays`` per scan. The legend sits outside
    the axes."""
    where = "plot_scans_xy"
    result = check_result(where, result, scans=True)
    times = check_times(where, "times_s", times_s, result)
    max_rays = check_int(where, "max_rays", max_rays, 1)
    scans = result.scans
    assert scans is not None
    if times is None:
        finite_t = scans.t[np.isfinite(scans.t)]
        first, last = (finite_t[0], finite_t[-1]) if len(finite_t) else (0.0, 0.0)
        times = list(np.linspace(first, last, 4))
    fig = _plane_figure(
        [result], ("xy",), f"{_name(result)}: laser scans on the xy path", None, "outside"
    )
    plane_axes = fig.axes
    handles: list[Line2D] = []
    labels: list[str] = []
    for n, t in enumerate(times):
        i = _scan_index(result, t)
        hits = _drawable(scans.hits_W(i))
        step = max(1, len(hits) // max_rays)
        origin = _drawable(scans.pose[i, :3])
        colour = SCAN_COLOURS[n % len(SCAN_COLOURS)]
        shown_hits = hits[::step]
        shown_hits = shown_hits[np.all(np.isfinite(shown_hits[:, :2]), axis=1)]
        rays_x = np.column_stack(
            [np.full(len(shown_hits), origin[0]), shown_hits[:, 0], shown_hits[:, 0] * np.nan]
        )
        rays_y = np.column_stack(
            [np.full(len(shown_hits), origin[1]), shown_hits[:, 1], shown_hits[:, 1] * np.nan]
        )
        for ax in plane_axes:
            ax.plot(rays_x.ravel(), rays_y.ravel(), color=colour, lw=0.6, alpha=0.55)
            ax.plot(hits[:, 0], hits[:, 1], ".", color=colour, ms=3.0)
            ax.plot(origin[0], origin[1], "D", color=colour, mec="k", mew=0.8, ms=9, zorder=5)
        handles.append(Line2D([], [], color=colour, lw=1.0, marker="D", mec="k", mew=0.8, ms=6))
        labels.append(f"scan at {scans.t[i]:.1f} s")
    legend_ax = plane_axes[-1]
    existing, existing_labels = legend_ax.get_legend_handles_labels()
    legend_ax.legend(
        [*existing, *handles],
        [*existing_labels, *labels],
        loc="upper left",
        bbox_to_anchor=(1.03, 1.0),
        fontsize=8,
        title="◆ vehicle at the scan,\nrays to its hits",
        title_fontsize=8,
    )
    return fig


@plain_text
def plot_scan_polar(result: Result, time_s: float | None = None) -> Figure:
    """Range (m) against the ray's horizontal angle in the body frame (rad) for the scan closest
    to ``time_s`` (s, within the run; default the closest approach to an obstacle); for a
    block scan, the shortest return over its vertical rays."""
    where = "plot_scan_polar"
    result = check_result(where, result, scans=True)
    scans = result.scans
    assert scans is not None
    if time_s is None:
        rho = np.where(np.isnan(result.rho), np.inf, result.rho)
        closest = int(np.argmin(rho)) if len(rho) else 0
        time_s = float(result.t[closest]) if len(rho) and np.isfinite(rho[closest]) else None
        if time_s is None or not math.isfinite(time_s):
            time_s = float(scans.t[0])
    else:
        time_s = check_time(where, "time_s", time_s, result)
    i = _scan_index(result, time_s)
    azimuth = np.arctan2(scans.dirs_B[:, 1], scans.dirs_B[:, 0])
    order = np.unique(np.round(azimuth, 9), return_inverse=True)
    best = np.full(len(order[0]), np.inf)
    np.minimum.at(
        best, np.ravel(order[1]), np.where(np.isnan(scans.ranges[i]), np.inf, scans.ranges[i])
    )
    fig = new_figure(6.0, 6.4)
    ax = fig.add_subplot(projection="polar")
    fig.subplots_adjust(top=0.86, bottom=0.06)
    finite = np.isfinite(best) & np.isfinite(order[0])
    ax.plot(order[0][finite], best[finite], ".", ms=4)
    top = float(result.scenario.laser.max_range_m)
    if not (math.isfinite(top) and 0.0 < top <= DRAWN_LIMIT_M):
        top = float(best[finite].max()) if finite.any() else 1.0
    ax.set_ylim(0.0, top)
    fig.suptitle(f"{_name(result)}: laser scan at t = {scans.t[i]:.2f} s")
    ax.set_title("range [m] against body azimuth", fontsize=9, pad=14)
    return fig


OFF_PANEL_RATIO = 10.0
"""``plot_clearance`` draws the rho_max line only when it lies within this many times the
largest clearance drawn (or 1 m); farther up, it would squash the signal flat, so the legend
gives its value instead."""


@plain_text
def plot_clearance(result: Result) -> Figure:
    """The clearance rho (m) against t (s): exact (from the world) and as the guidance saw it
    (the laser's held estimate). A clearance that is not finite (no obstacle in range) is a
    gap; a rho_max far above the signal is named in the legend, not drawn."""
    result = check_result("plot_clearance", result)
    fig = new_figure(8.0, 4.0)
    ax = fig.subplots()
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.13, top=0.9)
    t, rho, rho_est = (_drawable(s) for s in (result.t, result.rho, result.rho_est))
    ax.plot(t, rho, label="ρ exact", lw=1.4)
    ax.plot(t, rho_est, "--", label="ρ estimated (laser)", lw=1.2)
    ax.axhline(0.0, color="k", lw=0.8, ls=":", label="contact")
    rho_max = float(result.scenario.navigation.rho_max_m)
    drawn_values = np.concatenate([rho, rho_est])
    drawn_values = drawn_values[np.isfinite(drawn_values)]
    top = max(float(np.abs(drawn_values).max()) if len(drawn_values) else 0.0, 1.0)
    if rho_max <= OFF_PANEL_RATIO * top:
        ax.axhline(rho_max, color="0.5", lw=0.8, ls=":", label="ρ_max")
    else:
        ax.plot([], [], color="0.5", lw=0.8, ls=":", label=f"ρ_max = {rho_max:.3g} m (above)")
    ax.set(xlabel="t [s]", ylabel="ρ [m]", title=f"{_name(result)}: clearance")
    ax.grid(True, alpha=0.3)
    keep_min_span(ax, MIN_SPAN["m"])
    ax.legend(fontsize=8)
    return fig
