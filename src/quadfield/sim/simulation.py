"""``simulate``: one scenario, one plant, one Result."""

from __future__ import annotations

from typing import Any

from quadfield.scenario.schema import Scenario
from quadfield.sim.compile import compile_run
from quadfield.sim.driver import RunEnd, run_loop
from quadfield.sim.metrics import compute_metrics
from quadfield.sim.result import Result, ScanLog
from quadfield.sim.status import Plant


def simulate(scenario: Scenario, plant: Plant | str = Plant.MODEL) -> Result:
    """Run ``scenario`` on ``plant`` and return its Result.

    ``plant``: "model" (eq. 4 driven by the feedback-linearizing controller) or "chain" (the
    ideal integrator chains x^(4) = v, psi'' = v4 of the report's fig. 6). Both use the same
    guidance law. Only output steps are stored (every ``output_dt_s``, in s; rows (n, 25) in
    SI units, see ``Result``). A scenario derived
    without validation (``model_copy``, ``model_construct``) is validated first and refused
    with the message ``load_scenario`` gives (``InputError``).
    """
    run = compile_run(scenario, plant)
    end = RunEnd(*run_loop(run.spec, run.x0, run.scratch, run.outputs, run.rng))
    return result_of(run, end)


def result_of(run: Any, end: RunEnd) -> Result:
    """The Result of a compiled run (``sim.compile.CompiledRun``) that ended with ``end``:
    its first ``end.n_rows`` rows (n, 25) in SI units and the metrics."""
    out, sc = run.outputs, run.scenario
    rows = out.rows[: end.n_rows]
    metrics = compute_metrics(out.metrics, rows, end, sc.goal, sc.tolerances.goal_m)
    scans = None
    if sc.sensing == "laser":
        log = out.scan_log[: end.n_scans]
        scans = ScanLog(
            t=log[:, 0], pose=log[:, 1:7], ranges=log[:, 7:], dirs_B=run.spec.sensor.dirs_B
        )
    world = run.spec.world
    return Result(
        scenario=sc,
        plant=str(run.plant.value),
        rows=rows,
        metrics=metrics,
        scans=scans,
        world=(world.kinds, world.data),
    )
