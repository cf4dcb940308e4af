"""Reproduction of the report (design §5): its MATLAB/Simulink half (runs, figures) and, through
``quadfield.paper_gazebo``, its Gazebo half on MuJoCo; report.md.

Built only from the public pieces: scenarios, ``simulate``, the figures and the analysis.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from quadfield import paper_gazebo
from quadfield.analysis import deviation, sharpest_turn, value_at
from quadfield.scenario.loader import load_scenario
from quadfield.sim.result import Result, atomic_write, json_safe
from quadfield.sim.simulation import simulate

GAIN_SETS = {"table": "", "figures": "-figures"}
"""Gain sets: the report's table (the text) and the one that drew its plots (design §5.5)."""
K_A_STUDY = (1.0, 2.0, 3.0, 4.0)
VIOLENT_SPEED_MPS = 20.0
"""Runs faster than this (m/s) get a note in report.md."""
DESIGN_DOC = "docs/design.md"
"""The project's design document, relative to the repository root; report.md cites it."""

# Values read off the report's figures (design §5.5), for the comparison table.
REPORT_FIGURE_VALUES = {
    "fig. 6 dip of y near x = 4 (m)": 2.55,
    "fig. 11 x at 10 s (m)": 5.45,
    "fig. 11 y at 10 s (m)": 4.5,
    "fig. 11 min z (m)": 6.88,
    "fig. 11 psi at 5 s (rad)": -0.72,
    "fig. 11 psi at 10 s (rad)": -1.12,
    "fig. 11 psi at 20 s (rad)": -1.45,
}


@dataclass
class PaperRuns:
    """Every run of the reproduction, by key ``(scenario name, plant)``."""

    results: dict[tuple[str, str], Result] = field(default_factory=dict)
    k_a: dict[float, Result] = field(default_factory=dict)
    gazebo: dict[str, Result] = field(default_factory=dict)
    """The Gazebo half's runs by label (``paper_gazebo.planned_runs``)."""


def planned_runs() -> list[tuple[str, str, list[str]]]:
    """``(label, scenario name, overrides)`` of every run, in order (for progress bars)."""
    plan: list[tuple[str, str, list[str]]] = []
    for suffix in GAIN_SETS.values():
        for sim in (1, 2, 3):
            plan.append((f"report-sim{sim}{suffix}", f"report-sim{sim}{suffix}", []))
    for k_a in K_A_STUDY:
        plan.append((f"k_a={k_a:g}", "report-sim1", [f"gains.k_a={k_a}"]))
    return plan + paper_gazebo.planned_runs()


def run_all(progress: Callable[[str], None] | None = None) -> PaperRuns:
    """Run every scenario of the reproduction on both plants (k_a study: model only)."""
    runs = PaperRuns()
    gazebo = {label for label, _, _ in paper_gazebo.planned_runs()}
    for label, name, overrides in planned_runs():
        scenario = load_scenario(name, overrides)
        if label in gazebo:  # on the plant the scenario names (MuJoCo)
            runs.gazebo[label] = simulate(scenario)
        elif label.startswith("k_a="):
            runs.k_a[float(label[4:])] = simulate(scenario, "model")
        else:
            for plant in ("model", "chain"):
                runs.results[(name, plant)] = simulate(scenario, plant)
        if progress:
            progress(label)
    return runs


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def write_figures(runs: PaperRuns, out: Path) -> list[Path]:
    """All figures of the reproduction into ``out``; returns the paths."""
    from quadfield.viz.figures import plot_outputs, plot_xy, plot_xz_yz, save

    paths = []
    for gain_set, suffix in GAIN_SETS.items():
        pair = {
            sim: [runs.results[(f"report-sim{sim}{suffix}", p)] for p in ("model", "chain")]
            for sim in (1, 2, 3)
        }
        what = f"{gain_set} gains, model (blue) vs chain (red dashed)"
        figures = (
            (plot_xy, 1, f"Sim 1 xy, {what} (fig. 6)", "fig06_sim1_xy"),
            (plot_xz_yz, 2, f"Sim 2 xz / yz, {what} (fig. 7)", "fig07_sim2_xz_yz"),
            (
                plot_outputs,
                1,
                f"Sim 1 [x, y, z, ψ] vs t, {gain_set} gains (fig. 11)",
                "fig11_sim1_outputs",
            ),
            (
                plot_outputs,
                2,
                f"Sim 2 [x, y, z, ψ] vs t, {gain_set} gains (fig. 12)",
                "fig12_sim2_outputs",
            ),
            (plot_xy, 3, f"Sim 3 xy, {what}", "sim3_xy"),
        )
        for plot, sim, title, stem in figures:
            paths.append(save(plot(pair[sim], title=title), out / f"{stem}_{gain_set}.png"))
        view = _three_d_figure(pair, f"Sim 1–3 in 3D, {what}")
        paths.append(save(view, out / f"sims_3d_{gain_set}.png"))
    paths.append(save(_k_a_figure(runs), out / "k_a_study.png"))
    if runs.gazebo:
        paths += paper_gazebo.write_figures(runs.gazebo, runs.results, out)
    return paths


def _three_d_figure(pair: dict[int, list[Result]], title: str) -> Any:
    """Sim 1, 2 and 3 side by side in 3D (paths and obstacles where they are, at equal scale
    on x, y, z; the plane figures project the obstacles), besides the figures of design §5.7."""
    from quadfield.viz.figures import new_figure
    from quadfield.viz.view3d import draw_3d, legend_3d

    fig = new_figure(18.0, 6.0)
    fig.subplots_adjust(left=0.01, right=0.97, bottom=0.02, top=0.9, wspace=0.12)
    for sim in (1, 2, 3):
        ax = fig.add_subplot(1, 3, sim, projection="3d", computed_zorder=False)
        notes = draw_3d(ax, pair[sim])
        ax.set_box_aspect(ax.get_box_aspect(), zoom=0.92)  # room for the z labels between
        ax.set_title(f"Sim {sim}" + (f" ({'; '.join(notes)})" if notes else ""), fontsize=9)
        if sim == 1:
            legend_3d(ax)
    fig.suptitle(title)
    return fig


def _k_a_figure(runs: PaperRuns) -> Any:
    from quadfield.viz.figures import new_figure, obstacle_sections

    fig = new_figure(12.0, 5.0)
    ax1, ax2 = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.1, top=0.92, wspace=0.2)
    first = next(iter(runs.k_a.values()))
    obstacle_sections(ax1, first.scenario, "xy")
    for k_a, res in runs.k_a.items():
        ax1.plot(res.x, res.y, label=f"k_a = {k_a:g}")
        goal = np.array(res.scenario.goal.position_m)
        ax2.semilogy(res.t, np.linalg.norm(res.position_m - goal, axis=1), label=f"k_a = {k_a:g}")
    ax1.plot(*first.scenario.goal.position_m[:2], "*", color="tab:orange", ms=12, label="goal")
    ax1.set(xlabel="x [m]", ylabel="y [m]", title="Sim 1 paths for k_a = 1…4")
    ax1.set_aspect("equal", adjustable="datalim")
    ax2.axhline(first.scenario.tolerances.goal_m, color="k", ls=":", lw=0.8, label="goal tolerance")
    ax2.set(xlabel="t [s]", ylabel="|p − p_goal| [m]", title="distance to goal")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def _claims(runs: PaperRuns) -> list[str]:
    lines = []
    sim1 = runs.results[("report-sim1", "model")]
    turn = sharpest_turn(sim1)
    near = float(np.hypot(turn["x_m"] - 3.0, turn["y_m"] - 3.0))
    lines.append(
        f"- **Sharp turn near (3, 3) in Sim 1** — sharpest turn at ({turn['x_m']:.2f}, "
        f"{turn['y_m']:.2f}) m, t = {turn['t_s']:.2f} s, curvature {turn['curvature_per_m']:.3g} 1/m; "
        f"{near:.2f} m from (3, 3): {'confirmed' if near < 1.0 else 'not confirmed'}."
    )
    sim2 = runs.results[("report-sim2", "model")]
    sym = float(np.max(np.abs(sim2.x - sim2.y)))
    lines.append(
        f"- **x(t) = y(t) in Sim 2 by symmetry** — max |x − y| = {sym:.2e} m: "
        f"{'confirmed' if sym < 1e-9 else 'not confirmed'}."
    )
    errs = {k: r.metrics["final_position_error_m"] for k, r in runs.k_a.items()}
    jerk = {k: r.metrics["jerk_rms_mps3"] for k, r in runs.k_a.items()}
    reached = {k: r.metrics["time_to_goal_s"] for k, r in runs.k_a.items()}
    ks = sorted(errs)
    slower = all(errs[a] > errs[b] for a, b in pairwise(ks))
    smoother = all(jerk[a] < jerk[b] for a, b in pairwise(ks))
    lines.append(
        f"- **Smaller k_a: smoother, slower** — error at 60 s falls as k_a grows: "
        f"{'yes' if slower else 'no'}; RMS jerk rises with k_a: {'yes' if smoother else 'no'}."
    )
    not_reached = [k for k in ks if reached[k] is None]
    tol = sim1.scenario.tolerances.goal_m
    lines.append(
        f'- **"With k_a < 3 it does not converge within 60 s"** — runs that never come within '
        f"{tol} m of the goal: k_a ∈ {{{', '.join(f'{k:g}' for k in not_reached)}}}. "
        + (
            "Confirmed for k_a < 3; note that k_a = 3 itself also ends outside the tolerance."
            if set(not_reached) >= {k for k in ks if k < 3}
            else "Not confirmed."
        )
    )
    return lines


def _dip(res: Result) -> tuple[float, float]:
    """(x, y) (m) of the lowest y while 3.5 m < x < 4.5 m: the dip of the report's fig. 6."""
    band = (res.x > 3.5) & (res.x < 4.5)
    if not band.any():
        return float("nan"), float("nan")
    i = int(np.argmin(np.where(band, res.y, np.inf)))
    return float(res.x[i]), float(res.y[i])


def figure_values(res: Result) -> dict[str, float]:
    """The quantities of ``REPORT_FIGURE_VALUES`` measured on a Sim 1 run (m, rad)."""
    return {
        "fig. 6 dip of y near x = 4 (m)": _dip(res)[1],
        "fig. 11 x at 10 s (m)": value_at(res, "x", 10.0),
        "fig. 11 y at 10 s (m)": value_at(res, "y", 10.0),
        "fig. 11 min z (m)": float(res.z.min()),
        "fig. 11 psi at 5 s (rad)": value_at(res, "psi", 5.0),
        "fig. 11 psi at 10 s (rad)": value_at(res, "psi", 10.0),
        "fig. 11 psi at 20 s (rad)": value_at(res, "psi", 20.0),
    }


def design_link(out: Path | None = None) -> str:
    """Where a report.md written into the folder ``out`` finds the design document: the path
    relative to ``out`` when quadfield runs from its source tree, else ``DESIGN_DOC``."""
    root = Path(__file__).resolve().parents[2]
    doc = root / DESIGN_DOC
    if out is None or not doc.is_file():
        return DESIGN_DOC
    return Path(os.path.relpath(doc, Path(out).resolve())).as_posix()


def _figure_comparison(runs: PaperRuns, design: str = DESIGN_DOC) -> list[str]:
    res = runs.results[("report-sim1-figures", "model")]
    ours = figure_values(res)
    ours_table = figure_values(runs.results[("report-sim1", "model")])
    lines = ["| quantity | report's figure | `figures` gains | table gains |", "|---|---|---|---|"]
    for key, ref in REPORT_FIGURE_VALUES.items():
        lines.append(f"| {key} | {ref:g} | {ours[key]:.3f} | {ours_table[key]:.3f} |")
    lines.append("")
    lines.append(
        f"The dip of the `figures` run is at x = {_dip(res)[0]:.2f} m. Still unexplained "
        f"([design §5.5]({design}#s5-5)): "
        "the report's y(t) lags (≈ 4.5 m at 10 s) and its z dips to ≈ 6.88 m, while eq. (4) "
        "from a hover start under exact feedback linearization keeps z at 7 m in Sim 1 (the "
        "cylinder is vertical, so nothing pushes z). The authors' Simulink plant was not exactly "
        "eq. (4) from hover."
    )
    return lines


METRIC_COLUMNS = (
    "status",
    "final_position_error_m",
    "final_yaw_error_rad",
    "time_to_goal_s",
    "yaw_settle_time_s",
    "min_clearance_m",
    "path_length_m",
    "max_speed_mps",
    "max_abs_roll_rad",
    "thrust_min_N",
    "thrust_max_N",
    "min_rotor_force_N",
    "infeasible_fraction",
)


def report_markdown(runs: PaperRuns, design: str = DESIGN_DOC, videos: bool = False) -> str:
    """The text of ``report.md``: metrics, model-vs-chain deviation, claims, figure values, the
    Gazebo half (with links to its videos when ``videos``); ``design`` is the link to the
    design document it cites (see ``design_link``)."""
    lines = [
        "# Reproduction of Aversa & Perera (2011)",
        "",
        "## The MATLAB/Simulink half",
        "",
        "Generated by `quadfield paper`. Start [0, 0, 7] m, ψ = 0, at rest in hover; RK4 with "
        "dt = 1 ms, the controller evaluated at every stage; exact sensing. Two gain sets: "
        "`table` (the report's §5 table: k_a 3, k_r 5, k_y 3, k_ψ 8) and `figures` (k_a 5, "
        "k_r 8, k_y 5, k_ψ 40, which reproduce the report's plots; "
        f"[design §5.5]({design}#s5-5)).",
        "",
        "### Metrics",
        "",
        "| run | plant | " + " | ".join(METRIC_COLUMNS) + " |",
        "|---|---|" + "---|" * len(METRIC_COLUMNS),
    ]
    for (name, plant), res in runs.results.items():
        cells = [_fmt(res.metrics[c]) for c in METRIC_COLUMNS]
        lines.append(f"| {name} | {plant} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Negative rotor forces (`min_rotor_force_N` < 0) are expected with the `report` vehicle: "
        "eq. (4) applies d/Iz·U4 with d = 4.5e-7, so the yaw channel asks for |U4| of order 1e6 N "
        f"(erratum [design E2]({design}#e2)). They are flagged, not clipped, so the runs follow "
        "the report's equations.",
    ]
    for (name, plant), res in runs.results.items():
        m = res.metrics
        if plant != "model" or m["max_speed_mps"] <= VIOLENT_SPEED_MPS:
            continue
        kick = res.scenario.gains.k_r / max(m["min_clearance_m"], 1e-9) ** 3
        status = ""
        if m["status"] != "completed" and m["status_reason"]:
            status = (
                f" Its status is `{m['status']}`: {m['status_reason']} "
                f"([design §12]({design}#s12))."
            )
        lines += [
            "",
            f"**{name}** reaches {m['max_speed_mps']:.3g} m/s after passing {m['min_clearance_m']:.3g} m "
            "from an inflated obstacle: Khatib's repulsion grows like 1/ρ³ and is used as the desired "
            f"snap, so a close pass gives a huge snap impulse (k_r/ρ³ ≈ {kick:.2g} m/s⁴ here) that "
            "flings the vehicle away before the attraction brings it back. This is the field law as "
            "printed; model and chain drift apart more on such a run (below)." + status,
        ]
    lines += [
        "",
        "### Model vs chain (integration error only)",
        "",
        "| run | max position deviation (m) | max ψ deviation (rad) | max U1 deviation (N) |",
        "|---|---|---|---|",
    ]
    names = sorted({name for name, _ in runs.results})
    for name in names:
        dev = deviation(runs.results[(name, "model")], runs.results[(name, "chain")])
        lines.append(f"| {name} | {dev['position_m']:.2e} | {dev['psi']:.2e} | {dev['U1']:.2e} |")
    lines += [
        "",
        "### The report's claims",
        "",
        *_claims(runs),
        "",
        "### k_a study (Sim 1, table gains otherwise)",
        "",
    ]
    lines += [
        "| k_a | error at 60 s (m) | time to goal (s) | RMS jerk (m/s³) | path length (m) |",
        "|---|---|---|---|---|",
    ]
    for k_a, res in runs.k_a.items():
        m = res.metrics
        lines.append(
            f"| {k_a:g} | {_fmt(m['final_position_error_m'])} | {_fmt(m['time_to_goal_s'])} | "
            f"{_fmt(m['jerk_rms_mps3'])} | {_fmt(m['path_length_m'])} |"
        )
    comparison = _figure_comparison(runs, design)
    lines += ["", "### The report's figures against ours (Sim 1)", "", *comparison, ""]
    lines += ["### Figures", ""]
    for gain_set in GAIN_SETS:
        for stem in (
            "fig06_sim1_xy",
            "fig07_sim2_xz_yz",
            "fig11_sim1_outputs",
            "fig12_sim2_outputs",
            "sim3_xy",
            "sims_3d",
        ):
            lines.append(f"![{stem} {gain_set}]({stem}_{gain_set}.png)")
    lines.append("![k_a study](k_a_study.png)")
    if runs.gazebo:
        lines += ["", *paper_gazebo.markdown(runs.gazebo, runs.results, design, videos)]
    return "\n".join(lines) + "\n"


def write_outputs(
    runs: PaperRuns,
    out: Path,
    figures: bool = True,
    videos: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Write report.md, metrics.json (every run), the figures and, when ``videos``, one video
    per Gazebo run into ``out`` (``progress(done, total)`` after each video frame)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    metrics = {f"{name}/{plant}": res.metrics for (name, plant), res in runs.results.items()}
    metrics.update({f"k_a={k:g}/model": r.metrics for k, r in runs.k_a.items()})
    metrics.update({f"{label}/{r.plant}": r.metrics for label, r in runs.gazebo.items()})
    if runs.gazebo:
        metrics["fig. 5"] = paper_gazebo.gazebo_summary(runs.gazebo)
    text = json.dumps(json_safe(metrics), indent=2) + "\n"
    paths.append(atomic_write(out / "metrics.json", lambda f: f.write(text)))
    if figures:
        paths += write_figures(runs, out)
    if videos and runs.gazebo:
        paths += paper_gazebo.write_videos(runs.gazebo, out, progress)
    report = report_markdown(runs, design_link(out), videos and bool(runs.gazebo))
    paths.append(atomic_write(out / "report.md", lambda f: f.write(report)))
    return paths
