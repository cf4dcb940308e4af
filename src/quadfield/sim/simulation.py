"""``simulate``: one scenario, one plant, one Result."""

from __future__ import annotations

import numpy as np

from quadfield.errors import InputError
from quadfield.scenario.loader import field_gains, vehicle_params
from quadfield.scenario.schema import Scenario
from quadfield.sim import signals as G
from quadfield.sim.build import (
    PLANTS,
    initial_state,
    laser_arrays,
    loop_config,
    stages,
    tracking_arrays,
)
from quadfield.sim.loop import run_loop
from quadfield.sim.metrics import compute_metrics
from quadfield.sim.result import Result, ScanLog
from quadfield.world.obstacles import world_arrays


def simulate(scenario: Scenario, plant: str = "model") -> Result:
    """Run ``scenario`` on ``plant`` and return its Result.

    ``plant``: "model" (eq. 4 driven by the feedback-linearizing controller) or "chain" (the
    ideal integrator chains x^(4) = v, psi'' = v4 of the report's fig. 6). Both use the same
    guidance law. Only output steps are stored (every ``output_dt_s``).
    """
    if plant not in PLANTS:
        raise InputError(
            "simulate", "plant", f"unknown plant {plant!r}; use one of {sorted(PLANTS)}"
        )
    vp = vehicle_params(scenario, f"scenario '{scenario.name}'")
    cfg = loop_config(scenario)
    kinds, data = world_arrays(scenario.obstacles)
    ref, gains_c = tracking_arrays(scenario)
    goal = np.array([*scenario.goal.position_m, scenario.goal.yaw_rad])
    n_out = cfg.n_steps // cfg.output_every + 1
    rows = np.zeros((n_out, G.N_COLUMNS))
    acc = np.zeros(G.N_METRICS)
    x0 = initial_state(scenario, plant, vp)
    plant_stage, guidance_stage = stages(scenario, plant)
    dirs_B, laser_params, scan_log = laser_arrays(scenario)
    n_rows, status, t_end, n_scans = run_loop(
        plant_stage,
        guidance_stage,
        x0,
        cfg,
        vp,
        field_gains(scenario),
        (goal[0], goal[1], goal[2], goal[3]),  # a tuple: a value, no reference counting per stage
        kinds,
        data,
        ref,
        gains_c,
        rows,
        acc,
        dirs_B,
        laser_params,
        scan_log,
    )
    rows = rows[:n_rows]
    metrics = compute_metrics(
        acc,
        rows,
        status,
        t_end,
        goal,
        scenario.tolerances.goal_m,
        field=scenario.guidance == "field",
    )
    scans = None
    if scenario.sensing == "laser":
        log = scan_log[:n_scans]
        scans = ScanLog(t=log[:, 0], pose=log[:, 1:7], ranges=log[:, 7:], dirs_B=dirs_B)
    return Result(
        scenario=scenario,
        plant=plant,
        rows=rows,
        metrics=metrics,
        scans=scans,
        world=(kinds, data),
    )
