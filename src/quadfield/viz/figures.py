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

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle
from matplotlib.ticker import ScalarFormatter

from quadfield.sim.result import Result, atomic_write
from quadfield.viz.outlines import FAR_M, PLANES, outline, vector_at
from quadfield.world.kinds import (
    CYLINDER,
    CYLINDER_AXIS,
    CYLINDER_HALF_LENGTH,
    HALFSPACE,
    HALFSPACE_NORMAL,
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


def new_figure(width_in: float, height_in: float) -> Figure:
    """A Figure (inches) drawn without pyplot: no GUI backend, nothing global to close."""
    return Figure(figsize=(width_in, height_in))


def save(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Save a figure to ``path`` (PNG or anything matplotlib writes; ``dpi`` dots per inch)
    atomically; returns the path. The only way figures are written: a temporary file in the
    same folder, renamed into place, removed whatever fails (drawing, encoding, the rename).

    PNGs are compressed lightly (zlib level 1): about a fifth larger than the default and
    several times faster to encode."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    options: dict[str, Any] = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
    return atomic_write(path, lambda f: fig.savefig(f, format=fmt, dpi=dpi, **options), binary=True)


def leftover_temporaries(folder: str | Path, names: Sequence[str]) -> list[Path]:
    """The temporary files that ``save`` (through ``atomic_write``: ``.<name>.<random>.tmp``)
    may have left in ``folder`` for the figures ``names`` when its process was killed while
    writing (no unit: paths)."""
    return [p for name in names for p in Path(folder).glob(f".{name}.*.tmp")]


def _as_list(results: Result | Sequence[Result]) -> list[Result]:
    return [results] if isinstance(results, Result) else list(results)


def _label(result: Result) -> str:
    return f"{result.scenario.name} ({result.plant})"


def _style(styles: Sequence[dict] | None, k: int) -> dict:
    chosen = styles or STYLES
    return dict(chosen[k % len(chosen)])


def world_of(result: Result) -> tuple[np.ndarray, np.ndarray]:
    """The obstacles of ``result`` as ``(kinds (n,), data (n, 16))``: ``Result.world`` or,
    when unknown, built from its scenario (m)."""
    if result.world is not None:
        return result.world
    from quadfield.world.obstacles import world_arrays

    return world_arrays(result.scenario.obstacles)


# --- time series ----------------------------------------------------------------------------


def keep_min_span(ax: Any, min_span: float) -> None:
    """Widen the y limits of ``ax`` to at least ``min_span`` (in the signal's unit: m, rad)
    around the middle of what it plots, and turn off the offset notation of its tick labels,
    so that a signal varying by 1e-12 m is drawn flat and labelled plainly."""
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
    """The obstacles of one scenario seen in one plane: for each obstacle drawn, its outline
    (obstacle, C-obstacle, influence region; (h, 2) polygons in m) and whether it is bounded."""

    plane: str
    outlines: list[tuple[tuple[np.ndarray, np.ndarray, np.ndarray], bool]]
    note: str | None
    """``"obstacles projected along y"`` where a projection is not also a section, else None."""


def projection_note(world: tuple[np.ndarray, np.ndarray], plane: str) -> str | None:
    """``"obstacles projected along <axis>"`` when some obstacle of ``world`` (kinds (n,),
    data (n, 16)) changes along the depth axis of ``plane``, so that its drawn outline is a
    projection and not its section at the path's depth; None when every obstacle is a prism
    along that axis (an infinite cylinder parallel to it, a half-space whose boundary contains
    it), or there are none."""
    depth = DEPTH_AXIS[plane]
    kinds, data = world
    for kind, row in zip(kinds, data, strict=True):
        if kind == CYLINDER and np.isinf(row[CYLINDER_HALF_LENGTH]):
            if abs(abs(vector_at(row, CYLINDER_AXIS)[depth]) - 1.0) < 1e-9:
                continue
        elif kind == HALFSPACE and abs(vector_at(row, HALFSPACE_NORMAL)[depth]) < 1e-9:
            continue
        return f"obstacles projected along {AXIS_NAMES[depth]}"
    return None


def plane_obstacles(
    scenario: Any, plane: str, world: tuple[np.ndarray, np.ndarray] | None = None
) -> PlaneObstacles:
    """Outlines (m) of every obstacle of ``scenario`` in ``plane`` ("xy", "xz" or "yz"),
    grown by 0, r and r + rho_max. A half-space whose boundary is parallel to the view (a
    floor seen from above) is left out: it would cover the whole view. ``world``: the
    scenario's (kinds (n,), data (n, 16)) if already built (``Result.world``)."""
    if world is None:
        from quadfield.world.obstacles import world_arrays

        world = world_arrays(scenario.obstacles)
    r = scenario.navigation.radius_m
    rho_max = scenario.navigation.rho_max_m
    kinds, data = world
    depth = DEPTH_AXIS[plane]
    drawn = []
    for n in range(len(kinds)):
        normal = vector_at(data[n], HALFSPACE_NORMAL)
        if kinds[n] == HALFSPACE and abs(abs(normal[depth]) - 1.0) < 1e-12:
            continue
        grown = [outline(kinds[n], data[n], plane, grow) for grow in (0.0, r, r + rho_max)]
        drawn.append(((grown[0][0], grown[1][0], grown[2][0]), grown[0][1]))
    return PlaneObstacles(plane, drawn, projection_note(world, plane))


_OBSTACLE_STYLES: tuple[dict[str, Any], ...] = (
    {"closed": True, "color": "0.55", "alpha": 0.6, "lw": 0},
    {"closed": True, "fill": False, "ls": "--", "color": "0.3", "lw": 0.9},
    {"closed": True, "fill": False, "ls": ":", "color": "0.3", "lw": 0.9},
)
_OBSTACLE_LABELS = ("obstacle", "C-obstacle (+ r)", "influence (+ r + ρ_max)")


def clip_convex(polygon: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The convex ``polygon`` (h, 2) (m) cut to the rectangle [low (2,), high (2,)] (m)
    (Sutherland-Hodgman, one side at a time); (0, 2) when nothing is left."""
    points = np.asarray(polygon, dtype=float)
    for k in range(2):
        for bound, sign in ((low[k], 1.0), (high[k], -1.0)):
            if not len(points):
                return points.reshape(0, 2)
            inside = sign * (points[:, k] - bound) >= 0.0
            kept = []
            following = np.roll(points, -1, axis=0)
            for p, q, p_in, q_in in zip(
                points, following, inside, np.roll(inside, -1), strict=True
            ):
                if p_in:
                    kept.append(p)
                if p_in != q_in:
                    s = (bound - p[k]) / (q[k] - p[k])
                    kept.append(p + s * (q - p))
            points = np.array(kept).reshape(-1, 2)
    return points


def _draw_outlines(
    ax: Any, view: PlaneObstacles, near: tuple[np.ndarray, np.ndarray] | None = None
) -> None:
    """Draw ``view``'s outlines; unbounded ones cut to the rectangle ``near`` (m) when given
    (drawing a 2 km dashed edge costs far more than the visible part)."""
    for n, (polygons, bounded) in enumerate(view.outlines):
        labels = _OBSTACLE_LABELS if n == 0 else (None,) * 3
        for polygon, style, label in zip(polygons, _OBSTACLE_STYLES, labels, strict=True):
            if not bounded and near is not None:
                polygon = clip_convex(polygon, *near)
                if len(polygon) < 3:
                    continue
            patch = Polygon(polygon, label=label, **style)
            if bounded:
                ax.add_patch(patch)
            else:
                ax.add_artist(patch)  # infinite: cut far out, must not set the view's limits


def obstacle_sections(
    ax: Any, scenario: Any, plane: str, world: tuple[np.ndarray, np.ndarray] | None = None
) -> None:
    """Draw each obstacle as seen in ``plane`` ("xy", "xz" or "yz"), with its C-obstacle (grown
    by the vehicle radius r (m), dashed) and its influence region (grown by r + rho_max (m),
    dotted). ``world``: the scenario's (kinds (n,), data (n, 16)) if already built."""
    _draw_outlines(ax, plane_obstacles(scenario, plane, world))


def obstacle_region(scenario: Any, view: PlaneObstacles) -> tuple[np.ndarray, np.ndarray]:
    """(low (2,), high (2,)) corners (m) of the box in ``view``'s plane that holds the start,
    the goal (grown by the vehicle radius) and every influence outline, along each axis where
    that outline is bounded (an infinite cylinder seen from the side bounds one axis)."""
    i, j = PLANES[view.plane]
    r = scenario.navigation.radius_m
    ends = np.array([scenario.start.position_m, scenario.goal.position_m])[:, [i, j]]
    low, high = ends.min(axis=0) - r, ends.max(axis=0) + r
    for (_, _, influence), _bounded in view.outlines:
        for k in range(2):
            coords = influence[:, k]
            if np.all(np.abs(coords) < 0.5 * FAR_M):
                low[k] = min(low[k], coords.min())
                high[k] = max(high[k], coords.max())
    return low, high


def _path_box(results: list[Result], plane: str) -> tuple[np.ndarray, np.ndarray]:
    i, j = PLANES[plane]
    points = np.concatenate([r.position_m[:, [i, j]] for r in results])
    points = points[np.all(np.isfinite(points), axis=1)]
    return points.min(axis=0), points.max(axis=0)


def needs_zoom(results: Result | Sequence[Result], plane: str) -> bool:
    """Whether the paths of ``results`` in ``plane`` span more than ``ZOOM_RATIO`` times the
    obstacle region (both in m, the larger side of each box)."""
    res = _as_list(results)
    view = plane_obstacles(res[0].scenario, plane, world_of(res[0]))
    return _dwarfed(res, view)


def _dwarfed(results: list[Result], view: PlaneObstacles) -> bool:
    low, high = obstacle_region(results[0].scenario, view)
    path_low, path_high = _path_box(results, view.plane)
    whole = np.maximum(high, path_high) - np.minimum(low, path_low)
    return bool(whole.max() > ZOOM_RATIO * (high - low).max())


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
        low, high = obstacle_region(scenario, view)
        path_low, path_high = _path_box(results, view.plane)
        low, high = np.minimum(low, path_low), np.maximum(high, path_high)
    else:
        low, high = limits
    reach = 2.0 * float((high - low).max())
    _draw_outlines(ax, view, (low - reach, high + reach))
    for k, res in enumerate(results):
        path = res.position_m
        ax.plot(path[:, i], path[:, j], label=_label(res), lw=1.6, **_style(styles, k))
    start, goal = scenario.start.position_m, scenario.goal.position_m
    ax.plot(start[i], start[j], "o", color="tab:green", ms=7, label="start", zorder=6)
    ax.plot(goal[i], goal[j], "*", color="tab:orange", ms=12, label="goal", zorder=6)
    ax.set_xlabel(f"{AXIS_NAMES[i]} [m]")
    ax.set_ylabel(f"{AXIS_NAMES[j]} [m]")
    ax.grid(True, alpha=0.3)
    _plain_ticks(ax)
    if limits is None:
        ax.set_aspect("equal", adjustable="datalim")
    else:  # widen the short side to the panel's shape, so that equal scale fills it
        width_in, height_in = ax.get_position().size * ax.get_figure().get_size_inches()
        middle, half = 0.5 * (low + high), 0.5 * (high - low)
        scale = max(half[0] / width_in, half[1] / height_in)
        half = scale * np.array([width_in, height_in])
        ax.set_xlim(middle[0] - half[0], middle[0] + half[0])
        ax.set_ylim(middle[1] - half[1], middle[1] + half[1])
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
    world = world_of(results[0])
    views = [plane_obstacles(scenario, plane, world) for plane in planes]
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
        low, high = obstacle_region(scenario, view)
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
        legend_ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return fig


def plot_xy(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
    legend: str = "best",
) -> Figure:
    """Path(s) in the horizontal plane (m) with obstacles, start and goal (report fig. 6);
    a second panel zoomed on the obstacles when the path dwarfs them (``ZOOM_RATIO``).
    ``legend``: "best" (inside, where it hides least) or "outside" (right of the axes)."""
    res = _as_list(results)
    return _plane_figure(res, ("xy",), title or f"{res[0].scenario.name}: xy path", styles, legend)


def plot_xz_yz(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """Path(s) in the xz and yz planes (m) with the obstacles projected along y and x (report
    fig. 7); a second row zoomed on the obstacles when the path dwarfs them."""
    res = _as_list(results)
    name = res[0].scenario.name
    return _plane_figure(res, ("xz", "yz"), title or f"{name}: xz and yz paths", styles, "best")


def plot_outputs(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """x, y, z (m), psi (rad) and the clearance rho (m) against t (s) (report fig. 11–12);
    each panel spans at least ``MIN_SPAN`` of its unit."""
    res = _as_list(results)
    fig = new_figure(7.5, 10.0)
    axes = fig.subplots(5, 1, sharex=True)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.06, top=0.94, hspace=0.12)
    goal = res[0].scenario.goal
    targets = [*goal.position_m, goal.yaw_rad, None]
    for ax, name, unit, target in zip(
        axes, ("x", "y", "z", "psi", "rho"), ("m", "m", "m", "rad", "m"), targets, strict=True
    ):
        for k, r in enumerate(res):
            ax.plot(r.t, r.signal(name), label=_label(r), lw=1.4, **_style(styles, k))
        if target is not None:
            ax.axhline(target, color="tab:orange", lw=0.8, ls=":", label="goal")
        else:
            ax.axhline(0.0, color="k", lw=0.8, ls=":", label="contact")
        ax.set_ylabel(f"{'ψ' if name == 'psi' else 'ρ' if name == 'rho' else name} [{unit}]")
        ax.grid(True, alpha=0.3)
        keep_min_span(ax, MIN_SPAN[unit])
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or f"{res[0].scenario.name}: outputs")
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
    about 25 ms (measured on a 2-core machine, CPU time of each), for sharing the figures
    between drawers."""
    figures: list[tuple[str, Callable[[Result], Figure], int]] = [
        ("xy.png", plot_xy, 4),
        ("xz_yz.png", plot_xz_yz, 6),
        ("outputs.png", plot_outputs, 6),
    ]
    if result.scans is not None and len(result.scans.t):
        figures += [
            ("scans.png", plot_scans_xy, 6),
            ("scan_polar.png", plot_scan_polar, 3),
            ("clearance.png", plot_clearance, 3),
        ]
    if view_3d:
        from quadfield.viz.view3d import plot_3d

        figures.append((VIEW_3D_FIGURE, plot_3d, 3))
    return figures


def share_figures(result: Result, drawers: int, *, view_3d: bool = False) -> list[list[int]]:
    """Indices into ``run_figures(result, view_3d=...)`` for each of ``drawers`` processes,
    balanced by cost (each figure to the least loaded drawer, largest first)."""
    figures = run_figures(result, view_3d=view_3d)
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
    out = Path(out)
    figures = run_figures(result, view_3d=view_3d)
    chosen = range(len(figures)) if indices is None else indices
    return [save(figures[i][1](result), out / figures[i][0]) for i in chosen]


# --- laser scans ----------------------------------------------------------------------------


def _scan_index(result: Result, time_s: float) -> int:
    assert result.scans is not None
    return int(np.argmin(np.abs(result.scans.t - time_s)))


def plot_scans_xy(
    result: Result, times_s: Sequence[float] | None = None, max_rays: int = 180
) -> Figure:
    """The xy path with laser scans drawn at ``times_s`` (s; default four spread over the run),
    each in its own colour: the vehicle where it scanned (a diamond), rays from it to their
    hits (m), at most ``max_rays`` per scan. The legend sits outside the axes."""
    if result.scans is None or not len(result.scans.t):
        raise ValueError("this result has no laser scans (sensing = 'exact')")
    scans = result.scans
    if times_s is None:
        times_s = list(np.linspace(scans.t[0], scans.t[-1], 4))
    fig = plot_xy(
        result, title=f"{result.scenario.name}: laser scans on the xy path", legend="outside"
    )
    plane_axes = fig.axes
    handles: list[Line2D] = []
    labels: list[str] = []
    for n, t in enumerate(times_s):
        i = _scan_index(result, t)
        hits = scans.hits_W(i)
        step = max(1, len(hits) // max_rays)
        origin = scans.pose[i, :3]
        colour = SCAN_COLOURS[n % len(SCAN_COLOURS)]
        shown = hits[::step]
        shown = shown[np.isfinite(shown[:, 0])]
        rays_x = np.column_stack(
            [np.full(len(shown), origin[0]), shown[:, 0], shown[:, 0] * np.nan]
        )
        rays_y = np.column_stack(
            [np.full(len(shown), origin[1]), shown[:, 1], shown[:, 1] * np.nan]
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


def plot_scan_polar(result: Result, time_s: float | None = None) -> Figure:
    """Range (m) against the ray's horizontal angle in the body frame (rad) for the scan closest
    to ``time_s`` (s; default the closest approach to an obstacle); for a block scan, the
    shortest return over its vertical rays."""
    if result.scans is None or not len(result.scans.t):
        raise ValueError("this result has no laser scans (sensing = 'exact')")
    scans = result.scans
    if time_s is None:
        time_s = float(result.t[int(np.argmin(result.rho))])
    i = _scan_index(result, time_s)
    azimuth = np.arctan2(scans.dirs_B[:, 1], scans.dirs_B[:, 0])
    order = np.unique(np.round(azimuth, 9), return_inverse=True)
    best = np.full(len(order[0]), np.inf)
    np.minimum.at(best, order[1], scans.ranges[i])
    fig = new_figure(6.0, 6.4)
    ax = fig.add_subplot(projection="polar")
    fig.subplots_adjust(top=0.86, bottom=0.06)
    finite = np.isfinite(best)
    ax.plot(order[0][finite], best[finite], ".", ms=4)
    las = result.scenario.laser
    ax.set_ylim(0.0, las.max_range_m)
    fig.suptitle(f"{result.scenario.name}: laser scan at t = {scans.t[i]:.2f} s")
    ax.set_title("range [m] against body azimuth", fontsize=9, pad=14)
    return fig


def plot_clearance(result: Result) -> Figure:
    """The clearance rho (m) against t (s): exact (from the world) and as the guidance saw it
    (the laser's held estimate)."""
    fig = new_figure(8.0, 4.0)
    ax = fig.subplots()
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.13, top=0.9)
    ax.plot(result.t, result.rho, label="ρ exact", lw=1.4)
    ax.plot(result.t, result.rho_est, "--", label="ρ estimated (laser)", lw=1.2)
    ax.axhline(0.0, color="k", lw=0.8, ls=":", label="contact")
    ax.axhline(result.scenario.navigation.rho_max_m, color="0.5", lw=0.8, ls=":", label="ρ_max")
    ax.set(xlabel="t [s]", ylabel="ρ [m]", title=f"{result.scenario.name}: clearance")
    ax.grid(True, alpha=0.3)
    keep_min_span(ax, MIN_SPAN["m"])
    ax.legend(fontsize=8)
    return fig
