"""Reproduction of the report's Gazebo half (design §5.8): Sim 1–3 on the MuJoCo plant with
the authors' set-up, figs. 8–10 and 13–15, the yaw-rate noise of fig. 5, and a video per run.

Used by ``quadfield.paper``; built only from the public pieces (scenarios, ``simulate``, the
figures, ``analysis``, ``viz.video``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadfield.analysis import band, deviation, fast_part, yaw_rate
from quadfield.scenario.loader import load_scenario
from quadfield.sim.result import Result
from quadfield.sim.simulation import simulate

SIMS = (1, 2, 3)
MATLAB_COUNTERPART = {1: "report-sim1-figures", 2: "report-sim2-figures", 3: "report-sim3"}
"""The MATLAB-half run each Gazebo run is compared with: the gains closest to it (Sim 3 flies
the table's k_a, design §5.8)."""
VELOCITY_NOISE_MPS = 2e-4
"""Velocity noise (m/s) of the fig. 5 study: the smallest of 1e-4, 1.5e-4, 2e-4 that gives the
report's band with finite differences (design §5.8)."""
YAW_NOISE_RUNS = {
    "state derivatives, no noise": (),
    "state derivatives, velocity noise": (f"controller.velocity_noise_mps={VELOCITY_NOISE_MPS}",),
    "finite differences, no noise": ('controller.derivatives="finite_difference"',),
    "finite differences, velocity noise": (
        'controller.derivatives="finite_difference"',
        f"controller.velocity_noise_mps={VELOCITY_NOISE_MPS}",
    ),
}
"""The fig. 5 runs: Gazebo Sim 1 with each way of taking the derivatives (overrides)."""
BACK_TO_MATLAB = {
    "exact sensing": ('sensing="exact"',),
    "ρ_max 3 m": ("navigation.rho_max_m=3.0",),
    "yaw damping 40": ("gains.k_psi=40.0",),
    "the report's inertia": (
        "vehicle.inertia_x_kg_m2=0.2",
        "vehicle.inertia_y_kg_m2=0.2",
        "vehicle.inertia_z_kg_m2=0.4",
    ),
    "no limits": (
        "saturation.thrust_min_N=0.0",
        "saturation.thrust_max_N=1e6",
        "saturation.torque_max_N_m=1e6",
    ),
    "all of these": (),
}
"""Gazebo Sim 1 with one item of the authors' set-up put back to the MATLAB half's (overrides;
"all of these" is every one together): which item makes the difference between the halves."""
REPORT_BAND_RADPS = (0.05, 0.1)
"""The band of the report's fig. 5 (rad/s), read off the figure."""
VIDEO_SPEED = 4.0
"""Flight seconds per video second of the videos ``paper`` writes."""
FIGURES = {
    1: (("fig08_sim1_xy_gazebo", "xy", "fig. 8"), ("fig13_sim1_outputs_gazebo", "t", "fig. 13")),
    2: (
        ("fig09_sim2_xz_yz_gazebo", "xz_yz", "fig. 9"),
        ("fig14_sim2_outputs_gazebo", "t", "fig. 14"),
    ),
    3: (("fig10_sim3_xy_gazebo", "xy", "fig. 10"), ("fig15_sim3_outputs_gazebo", "t", "fig. 15")),
}
"""Per Gazebo run: (file stem, view, the report's figure)."""
STYLES = ({"color": "tab:blue"}, {"color": "tab:red", "ls": "--", "lw": 1.2})


def planned_runs() -> list[tuple[str, str, list[str]]]:
    """``(label, scenario name, overrides)`` of every Gazebo-half run, in order."""
    plan: list[tuple[str, str, list[str]]] = [
        (f"report-gazebo-sim{sim}", f"report-gazebo-sim{sim}", []) for sim in SIMS
    ]
    for label, sets in YAW_NOISE_RUNS.items():
        if sets:  # the noiseless one is the Gazebo Sim 1 run itself
            plan.append((f"fig. 5: {label}", "report-gazebo-sim1", list(sets)))
    every = [item for sets in BACK_TO_MATLAB.values() for item in sets]
    for label, sets in BACK_TO_MATLAB.items():
        plan.append((f"back to MATLAB: {label}", "report-gazebo-sim1", list(sets or every)))
    return plan


def run_all(progress: Callable[[str], None] | None = None) -> dict[str, Result]:
    """Fly every run of ``planned_runs`` on its scenario's plant (MuJoCo); by label."""
    runs = {}
    for label, name, sets in planned_runs():
        runs[label] = simulate(load_scenario(name, sets))
        if progress:
            progress(label)
    return runs


def gazebo_run(runs: dict[str, Result], sim: int) -> Result:
    """The Gazebo run of Sim ``sim``."""
    return runs[f"report-gazebo-sim{sim}"]


def yaw_noise_runs(runs: dict[str, Result]) -> dict[str, Result]:
    """The fig. 5 runs by ``YAW_NOISE_RUNS`` label."""
    out = {}
    for label, sets in YAW_NOISE_RUNS.items():
        out[label] = runs[f"fig. 5: {label}"] if sets else gazebo_run(runs, 1)
    return out


def bands(runs: dict[str, Result]) -> dict[str, float]:
    """The yaw-rate band (rad/s, ``analysis.band``) of each fig. 5 run."""
    return {label: band(r.t, yaw_rate(r)) for label, r in yaw_noise_runs(runs).items()}


def write_figures(
    runs: dict[str, Result], matlab: dict[tuple[str, str], Result], out: Path
) -> list[Path]:
    """Figs. 8–10 and 13–15 (each Gazebo run against its MATLAB-half counterpart from
    ``matlab``, keyed like ``PaperRuns.results``) and fig. 5 into ``out``; returns the paths."""
    from quadfield.viz.figures import plot_outputs, plot_xy, plot_xz_yz, save

    paths = []
    plots = {"xy": plot_xy, "xz_yz": plot_xz_yz, "t": plot_outputs}
    for sim in SIMS:
        pair = [gazebo_run(runs, sim), matlab[(MATLAB_COUNTERPART[sim], "model")]]
        for stem, view, figure in FIGURES[sim]:
            what = {"xy": "xy", "xz_yz": "xz / yz", "t": "[x, y, z, ψ] vs t"}[view]
            title = f"Sim {sim} {what}: MuJoCo with the authors' set-up vs MATLAB half ({figure})"
            paths.append(save(plots[view](pair, title=title, styles=STYLES), out / f"{stem}.png"))
    paths.append(save(yaw_rate_figure(runs), out / "fig05_yaw_rate_noise.png"))
    return paths


def yaw_rate_figure(runs: dict[str, Result]) -> Any:
    """The report's fig. 5, ours: the yaw rate of Gazebo Sim 1 for each way of taking the
    derivatives (top) and its fast part with the ± band (bottom), rad/s against s."""
    from quadfield.viz.figures import new_figure

    fig = new_figure(10.0, 7.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.08, top=0.92, hspace=0.1)
    measured = bands(runs)
    colours = ("tab:blue", "tab:green", "tab:purple", "tab:red")
    for colour, (label, res) in zip(colours, yaw_noise_runs(runs).items(), strict=True):
        rate = yaw_rate(res)
        tag = f"{label} (band ±{measured[label]:.2g} rad/s)"
        z = 2 if label == "finite differences, velocity noise" else 3  # the quiet ones on top
        top.plot(res.t, rate, color=colour, lw=0.8, label=tag, zorder=z)
        bottom.plot(res.t, fast_part(res.t, rate), color=colour, lw=0.6, zorder=z)
        bottom.axhline(measured[label], color=colour, lw=0.6, ls=":")
        bottom.axhline(-measured[label], color=colour, lw=0.6, ls=":")
    for level in REPORT_BAND_RADPS:
        bottom.axhspan(-level, level, color="k", alpha=0.05, lw=0)
    top.set_ylabel("ψ' [rad/s]")
    bottom.set_ylabel("ψ' − its 0.5 s mean [rad/s]")
    bottom.set_xlabel("t [s]")
    top.legend(fontsize=8, loc="best")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    fig.suptitle(
        "Yaw rate of Sim 1 on MuJoCo (the report's fig. 5): finite differences amplify "
        f"{VELOCITY_NOISE_MPS * 1e3:g} mm/s of velocity noise\n"
        "grey: the report's band, ±0.05 and ±0.1 rad/s; dotted: each run's measured band",
        fontsize=10,
    )
    return fig


def write_videos(
    runs: dict[str, Result], out: Path, progress: Callable[[int, int], None] | None = None
) -> list[Path]:
    """One video per Gazebo run into ``out`` (``video_sim{N}_gazebo.mp4``, the follow camera,
    ``VIDEO_SPEED`` times real time); returns the paths."""
    from quadfield.viz.video import render_video

    paths = []
    for sim in SIMS:
        path = out / f"video_sim{sim}_gazebo.mp4"
        render_video(gazebo_run(runs, sim), path, speed=VIDEO_SPEED, progress=progress)
        paths.append(path)
    return paths


def video_frames(runs: dict[str, Result]) -> int:
    """Frames of all the videos ``write_videos`` renders of ``runs`` (for progress bars)."""
    from quadfield.viz.video import frame_times

    total = 0
    for sim in SIMS:
        t = gazebo_run(runs, sim).t
        total += len(frame_times(float(t[0]), float(t[-1]), 30.0, VIDEO_SPEED))
    return total


def markdown(
    runs: dict[str, Result],
    matlab: dict[tuple[str, str], Result],
    design: str,
    videos: bool,
) -> list[str]:
    """The Gazebo section of ``report.md`` (lines): set-up, metrics against the MATLAB half,
    the differences, the yaw-rate band; ``design`` is the design document's link."""
    from quadfield.paper import _fmt  # the MATLAB half's cell format (paper imports this module)

    lines = [
        "## The Gazebo half, on MuJoCo",
        "",
        "The report's second half flew the controller in Gazebo. Here the same three runs fly "
        "on the `mujoco` plant with the authors' set-up (`report-gazebo-sim1..3`, "
        f"[design §6]({design}#s6) and [§5.8]({design}#s5-8)): the inertia 0.02/0.02/0.04 kg m², "
        "k_a 5, k_r 8, yaw gain 5, yaw damping 20, ρ_max 6 m, U1 within [1, 20] N with "
        "anti-windup on η, torques within ±15 N m, the 45 × 90 laser (1–4 m, 10 Hz, σ 5 mm, "
        "nearest return), the controller sampled at 1 kHz with its inputs held, 80 s. Sim 3 "
        "flies the table's k_a = 3: with 5 the vehicle reaches the first cylinder at 3.8 m/s, "
        "closer than the laser's 1 m minimum range, and touches it.",
        "",
        "| run | status | final error (m) | time to goal (s) | min clearance (m) | path (m) | "
        "max speed (m/s) | thrust (N) | MATLAB-half run | its final error (m) | "
        "its min clearance (m) | max path deviation (m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sim in SIMS:
        res = gazebo_run(runs, sim)
        ref = matlab[(MATLAB_COUNTERPART[sim], "model")]
        m, r = res.metrics, ref.metrics
        gap = deviation(res, ref)["position_m"]
        lines.append(
            f"| {res.scenario.name} | {m['status']} | {_fmt(m['final_position_error_m'])} | "
            f"{_fmt(m['time_to_goal_s'])} | {_fmt(m['min_clearance_m'])} | "
            f"{_fmt(m['path_length_m'])} | {_fmt(m['max_speed_mps'])} | "
            f"{m['thrust_min_N']:.3g}–{m['thrust_max_N']:.3g} | {ref.scenario.name} | "
            f"{_fmt(r['final_position_error_m'])} | {_fmt(r['min_clearance_m'])} | {gap:.3g} |"
        )
    lines += [
        "",
        "**The differences from the MATLAB half.** Every row below flies Gazebo Sim 1 with "
        "one item of the authors' set-up put back to the MATLAB half's, and gives its largest "
        "path deviation from `report-sim1-figures` on the model plant over the 60 s both have: "
        "the rows that shrink the deviation most are what makes the halves differ. The report "
        "saw an oscillating path in its fig. 8 and put it down to Gazebo's larger vehicle model.",
        "",
        "| Gazebo Sim 1 with | max path deviation from the MATLAB half (m) | final error (m) |",
        "|---|---|---|",
        f"| nothing changed | {deviation(gazebo_run(runs, 1), matlab[('report-sim1-figures', 'model')])['position_m']:.3g} "
        f"| {_fmt(gazebo_run(runs, 1).metrics['final_position_error_m'])} |",
    ]
    for label in BACK_TO_MATLAB:
        res = runs[f"back to MATLAB: {label}"]
        gap = deviation(res, matlab[("report-sim1-figures", "model")])["position_m"]
        lines.append(f"| {label} | {gap:.3g} | {_fmt(res.metrics['final_position_error_m'])} |")
    lines += [
        "",
        "### The yaw-rate noise of fig. 5",
        "",
        "| Sim 1 on MuJoCo | yaw-rate band (rad/s) | final error (m) | min clearance (m) |",
        "|---|---|---|---|",
    ]
    measured = bands(runs)
    for label, res in yaw_noise_runs(runs).items():
        m = res.metrics
        lines.append(
            f"| {label} | ±{measured[label]:.3g} | {_fmt(m['final_position_error_m'])} | "
            f"{_fmt(m['min_clearance_m'])} |"
        )
    fd = measured["finite differences, velocity noise"]
    state = measured["state derivatives, velocity noise"]
    noisy = yaw_noise_runs(runs)["finite differences, velocity noise"]
    tau = noisy.scenario.saturation.torque_max_N_m
    arm = noisy.scenario._vehicle.arm_length_m
    at_bound = float(
        np.mean(np.maximum(np.abs(noisy.U2), np.abs(noisy.U3)) * arm >= tau * (1 - 1e-9))
    )
    lines += [
        "",
        f"The band is the 99th percentile of |ψ' − its 0.5 s moving mean| after 1 s "
        f"([design §5.8]({design}#s5-8)). The report saw about ±0.05–0.1 rad/s. Finite "
        "differences by themselves add nothing: differencing exact samples 1 ms apart lags "
        f"by half a tick and one tick, and the band stays where the laser leaves it "
        f"(±{measured['finite differences, no noise']:.2g} rad/s). What they "
        "do is amplify measurement noise by about 1/T² into the jerk that the field damps. "
        f"With {VELOCITY_NOISE_MPS * 1e3:g} mm/s of Gaussian noise on the measured velocity, "
        f"the band is ±{fd:.2g} rad/s, {fd / state:.0f} times the default's under the same "
        "noise. The default takes the acceleration and jerk from the extended state (U1, η, "
        "attitude, rates), so the noise reaches it only through the velocity damping. At that "
        f"level the roll or pitch torque sits at its ±{tau:g} N m bound in {100 * at_bound:.0f} % "
        "of the rows and the path degrades (the final error above).",
        "",
        "![fig. 5](fig05_yaw_rate_noise.png)",
    ]
    for sim in SIMS:
        for stem, _, figure in FIGURES[sim]:
            lines.append(f"![{figure}]({stem}.png)")
    if videos:
        lines += ["", "Videos (follow camera, 4 × real time): " + ", ".join(
            f"[Sim {sim}](video_sim{sim}_gazebo.mp4)" for sim in SIMS
        ) + "."]  # fmt: skip
    return lines


def gazebo_summary(runs: dict[str, Result]) -> dict[str, Any]:
    """Figures of the Gazebo half for metrics.json: the bands (rad/s) by fig. 5 run."""
    return {"yaw_rate_band_radps": {k: float(v) for k, v in bands(runs).items()}}
