"""Figures of results: xy, xz/yz and signals over time (matplotlib, Agg).

Every function takes Results (compute and present are separate) and returns a Figure; obstacles
are drawn with their inflated C-obstacle (radius + r, dashed) and the influence radius
(radius + r + rho_max, dotted); start and goal are marked.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from quadfield.sim.result import Result
from quadfield.viz.outlines import PLANES, outline
from quadfield.world.kinds import HALFSPACE

STYLES = ({"color": "tab:blue", "ls": "-"}, {"color": "tab:red", "ls": "--"})


def new_figure(width_in: float, height_in: float) -> Figure:
    """A Figure (inches) drawn without pyplot: no GUI backend, nothing global to close."""
    return Figure(figsize=(width_in, height_in))


def _as_list(results: Result | Sequence[Result]) -> list[Result]:
    return [results] if isinstance(results, Result) else list(results)


def _label(result: Result) -> str:
    return f"{result.scenario.name} ({result.plant})"


def obstacle_sections(
    ax: Any, scenario: Any, plane: str, world: tuple[np.ndarray, np.ndarray] | None = None
) -> None:
    """Draw each obstacle as seen in ``plane`` ("xy", "xz" or "yz"), with its C-obstacle (grown
    by the vehicle radius r, dashed) and its influence region (grown by r + rho_max, dotted).
    ``world``: the scenario's (kinds (n,), data (n, 16)) if already built (``Result.world``)."""
    if world is None:
        from quadfield.world.obstacles import world_arrays

        world = world_arrays(scenario.obstacles)
    r = scenario.navigation.radius_m
    rho_max = scenario.navigation.rho_max_m
    kinds, data = world
    for n in range(len(kinds)):
        out_of_plane = np.delete(data[n, 3:6], list(PLANES[plane]))[0]
        if kinds[n] == HALFSPACE and abs(abs(out_of_plane) - 1.0) < 1e-12:
            continue  # a boundary parallel to the view (a floor seen from above) would cover it
        labels = (
            ("obstacle", "C-obstacle (+ r)", "influence (+ r + ρ_max)") if n == 0 else (None,) * 3
        )
        styles: tuple[dict[str, Any], ...] = (
            {"closed": True, "color": "0.55", "alpha": 0.6, "lw": 0},
            {"closed": True, "fill": False, "ls": "--", "color": "0.3", "lw": 0.9},
            {"closed": True, "fill": False, "ls": ":", "color": "0.3", "lw": 0.9},
        )
        for grow, style, label in zip((0.0, r, r + rho_max), styles, labels, strict=True):
            polygon, bounded = outline(kinds[n], data[n], plane, grow)
            patch = Polygon(polygon, label=label, **style)
            if bounded:
                ax.add_patch(patch)
            else:
                ax.add_artist(patch)  # infinite: cut far out, must not set the view's limits


def _plane(ax: Any, results: list[Result], plane: str, styles: Sequence[dict] | None) -> None:
    i, j = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}[plane]
    scenario = results[0].scenario
    obstacle_sections(ax, scenario, plane, results[0].world)
    for k, res in enumerate(results):
        style = (styles or STYLES)[k % len(styles or STYLES)]
        ax.plot(res.position_m[:, i], res.position_m[:, j], label=_label(res), lw=1.6, **style)
    start, goal = scenario.start.position_m, scenario.goal.position_m
    ax.plot(start[i], start[j], "o", color="tab:green", ms=7, label="start")
    ax.plot(goal[i], goal[j], "*", color="tab:orange", ms=12, label="goal")
    names = "xyz"
    ax.set_xlabel(f"{names[i]} [m]")
    ax.set_ylabel(f"{names[j]} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def plot_xy(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """Path(s) in the horizontal plane (m) with obstacles, start and goal (report fig. 6)."""
    res = _as_list(results)
    fig = new_figure(6.4, 6.0)
    ax = fig.subplots()
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.09, top=0.93)
    _plane(ax, res, "xy", styles)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or f"{res[0].scenario.name}: xy path")
    return fig


def plot_xz_yz(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """Path(s) in the xz and yz planes (m) with obstacle sections (report fig. 7)."""
    res = _as_list(results)
    fig = new_figure(11.0, 4.8)
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.11, top=0.88, wspace=0.2)
    for ax, plane in zip(axes, ("xz", "yz"), strict=True):
        _plane(ax, res, plane, styles)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title or f"{res[0].scenario.name}: xz and yz paths")
    return fig


def plot_outputs(
    results: Result | Sequence[Result],
    *,
    title: str | None = None,
    styles: Sequence[dict] | None = None,
) -> Figure:
    """x, y, z (m), psi (rad) and the clearance rho (m) against t (s) (report fig. 11–12)."""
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
            style = (styles or STYLES)[k % len(styles or STYLES)]
            ax.plot(r.t, r.signal(name), label=_label(r), lw=1.4, **style)
        if target is not None:
            ax.axhline(target, color="tab:orange", lw=0.8, ls=":", label="goal")
        else:
            ax.axhline(0.0, color="k", lw=0.8, ls=":", label="contact")
        ax.set_ylabel(f"{'ψ' if name == 'psi' else 'ρ' if name == 'rho' else name} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or f"{res[0].scenario.name}: outputs")
    return fig


def save(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Save a figure to ``path`` (PNG or anything matplotlib writes) atomically.

    PNGs are compressed lightly (zlib level 1): about a fifth larger than the default and
    several times faster to encode."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    options: dict[str, Any] = {"pil_kwargs": {"compress_level": 1}} if path.suffix == ".png" else {}
    fig.savefig(tmp, dpi=dpi, **options)
    tmp.replace(path)
    return path


RUN_FIGURES = ("xy.png", "xz_yz.png", "outputs.png")
"""The figures ``quadfield run`` writes."""


def run_figures(result: Result) -> list[tuple[str, Callable[[Result], Figure], int]]:
    """The figures of one run as (file name, plotting function, panels) in the order written:
    xy, xz/yz and outputs; with laser scans also scans, scan_polar and clearance. ``panels``
    (the number of axes) measures the drawing cost, for sharing the figures between drawers."""
    figures: list[tuple[str, Callable[[Result], Figure], int]] = [
        ("xy.png", plot_xy, 1),
        ("xz_yz.png", plot_xz_yz, 2),
        ("outputs.png", plot_outputs, 5),
    ]
    if result.scans is not None and len(result.scans.t):
        figures += [
            ("scans.png", plot_scans_xy, 1),
            ("scan_polar.png", plot_scan_polar, 1),
            ("clearance.png", plot_clearance, 1),
        ]
    return figures


def share_figures(result: Result, drawers: int) -> list[list[int]]:
    """Indices into ``run_figures(result)`` for each of ``drawers`` processes, balanced by
    panels (each figure to the least loaded drawer, largest first)."""
    figures = run_figures(result)
    shares: list[list[int]] = [[] for _ in range(drawers)]
    loads = [0] * drawers
    for i in sorted(range(len(figures)), key=lambda i: -figures[i][2]):
        k = loads.index(min(loads))
        shares[k].append(i)
        loads[k] += figures[i][2]
    return [sorted(share) for share in shares]


def draw_run_figures(
    result: Result, out: str | Path, indices: Sequence[int] | None = None
) -> list[Path]:
    """Write the figures of one run (``run_figures``, or those at ``indices``) as PNGs into
    the folder ``out``; returns their paths."""
    out = Path(out)
    figures = run_figures(result)
    chosen = range(len(figures)) if indices is None else indices
    return [save(figures[i][1](result), out / figures[i][0]) for i in chosen]


def _scan_index(result: Result, time_s: float) -> int:
    assert result.scans is not None
    return int(np.argmin(np.abs(result.scans.t - time_s)))


def plot_scans_xy(
    result: Result, times_s: Sequence[float] | None = None, max_rays: int = 180
) -> Figure:
    """The xy path with laser scans drawn at ``times_s`` (s; default four spread over the run):
    rays from the vehicle to their hits (m), at most ``max_rays`` per scan."""
    if result.scans is None or not len(result.scans.t):
        raise ValueError("this result has no laser scans (sensing = 'exact')")
    scans = result.scans
    if times_s is None:
        times_s = list(np.linspace(scans.t[0], scans.t[-1], 4))
    fig = plot_xy(result, title=f"{result.scenario.name}: laser scans on the xy path")
    ax = fig.axes[0]
    for n, t in enumerate(times_s):
        i = _scan_index(result, t)
        hits = scans.hits_W(i)
        step = max(1, len(hits) // max_rays)
        origin = scans.pose[i, :3]
        colour = f"C{(n + 2) % 10}"
        for h in hits[::step]:
            if np.isfinite(h[0]):
                ax.plot([origin[0], h[0]], [origin[1], h[1]], color=colour, lw=0.4, alpha=0.5)
        ax.plot(
            hits[:, 0], hits[:, 1], ".", color=colour, ms=2.5, label=f"scan at {scans.t[i]:.1f} s"
        )
    ax.legend(loc="best", fontsize=8)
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
    fig = new_figure(6.0, 6.0)
    ax = fig.add_subplot(projection="polar")
    finite = np.isfinite(best)
    ax.plot(order[0][finite], best[finite], ".", ms=4)
    las = result.scenario.laser
    ax.set_ylim(0.0, las.max_range_m)
    ax.set_title(f"scan at t = {scans.t[i]:.2f} s: range [m] vs body azimuth", fontsize=10)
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
    ax.legend(fontsize=8)
    return fig
