"""``simulate``: one scenario, one plant, one Result."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from quadfield.scenario.checks import control_period
from quadfield.scenario.loader import checked
from quadfield.scenario.schema import Scenario
from quadfield.sim import driver as D
from quadfield.sim.compile import as_plant, compile_run
from quadfield.sim.driver import RunEnd, end_of, new_carry, run_loop
from quadfield.sim.metrics import compute_metrics
from quadfield.sim.result import Result, ScanLog
from quadfield.sim.status import Plant, Reason, Status

FIRST_CHUNK_STEPS = 256
"""Steps in the first chunk of a run; later chunks grow until one takes ``CHUNK_S``."""
CHUNK_S = 0.05
"""Wall time a chunk of the compiled loop aims at (s): how soon Ctrl-C is honoured."""


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C (SIGINT). ``result`` is what was computed up to then: its
    status is ``interrupted`` (unless an earlier event decided it) and ``stopped_by`` says
    when. A ``KeyboardInterrupt``, so a script that does not catch it stops as usual."""

    def __init__(self, result: Result) -> None:
        super().__init__(f"interrupted at t = {result.metrics['end_time_s']:.3f} s")
        self.result = result


def simulate(
    scenario: Scenario,
    plant: Plant | str | None = None,
    progress: Callable[[float], None] | None = None,
) -> Result:
    """Run ``scenario`` on ``plant`` and return its Result.

    ``plant``: "model" (eq. 4 driven by the feedback-linearizing controller), "chain" (the
    ideal integrator chains x^(4) = v, psi'' = v4 of the report's fig. 6) or "mujoco" (the
    MuJoCo physics engine steps the rigid body, the controller sampled every ``dt_s`` with its
    inputs held; ``sim.sampled``); None flies the scenario's own ``plant`` key ("model" unless
    it names another). A scenario whose ``[controller]`` is sampled (a rate, finite-difference
    derivatives or velocity noise) flies the sampled loop on the model plant too. All use the
    same guidance law. Only output steps are stored (every
    ``output_dt_s``, in s; rows (n, 25) in SI units, see ``Result``). A scenario derived without validation (``model_copy``,
    ``model_construct``) is validated first and refused with the message ``load_scenario``
    gives (``InputError``). Ctrl-C stops the run within about ``CHUNK_S`` and raises
    ``RunInterrupted`` holding the partial Result. ``progress``, if given, is called with the
    simulated time reached (s) after every chunk.
    """
    scenario = checked(scenario)
    # the plant the scenario names when none is given ("model" unless it says)
    plant = as_plant(scenario.plant if plant is None else plant)
    period = control_period(scenario)
    if plant == Plant.MUJOCO or (period is not None and plant == Plant.MODEL):
        from quadfield.sim.sampled import simulate_sampled

        return simulate_sampled(scenario, scenario.dt_s if period is None else period, plant.value)
    run = compile_run(scenario, plant)
    carry = new_carry(run.x0, run.outputs.metrics)
    last_step = run.spec.config.n_steps
    chunk = FIRST_CHUNK_STEPS
    try:
        while carry[D.C_DONE] == 0.0:
            began = time.perf_counter()
            run_loop(
                run.spec, run.scratch, run.outputs, run.rng, carry,
                min(int(carry[D.C_K]) + chunk, last_step + 1),
            )  # fmt: skip
            if time.perf_counter() - began < CHUNK_S:
                chunk *= 2
            if progress is not None:
                progress(float(carry[D.C_T]))
    except KeyboardInterrupt:
        # the compiled loop updates ``carry`` in place: whatever it completed is consistent
        _mark_interrupted(carry)
        raise RunInterrupted(result_of(run, end_of(carry))) from None
    return result_of(run, end_of(carry))


def _mark_interrupted(carry: Any) -> None:
    """End the loop state ``carry`` as interrupted at its last state's time."""
    t = carry[D.C_T]
    carry[D.C_DONE] = 1.0
    carry[D.C_STOP], carry[D.C_STOP_VALUE], carry[D.C_T_STOP] = Reason.INTERRUPTED, t, t
    if carry[D.C_STATUS] == Status.COMPLETED:
        carry[D.C_STATUS] = Status.INTERRUPTED
        carry[D.C_REASON], carry[D.C_VALUE], carry[D.C_T_REASON] = Reason.INTERRUPTED, t, t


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
