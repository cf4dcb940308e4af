"""The batch engine: many runs in one compiled parallel kernel (design §18).

Each run is compiled as ``simulate`` compiles it (``sim.compile``: its own spec, world, scratch,
buffers and random generator) and flown by the very driver ``simulate`` flies
(``driver.run_loop``), so a batch run is the single run bit for bit. The kernel loops over the
runs with ``prange``; numba hands the runs to its threads one at a time
(``parallel_chunksize(1)``), so a run that ends early (collided, trapped, diverged) frees its
thread for the next one. Runs whose records have the same numba type share one kernel call;
a batch mixing stage combinations makes one call per combination.

A run keeps only its metrics unless ``keep_rows``: its rows buffer is then a ring of
``RING_ROWS`` rows (``driver.Outputs``), so memory grows with the number of runs, not with
runs x steps; the largest yaw rate over the stored rows is accumulated in the loop and the
final errors come from the last stored row, exactly as ``simulate`` computes them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numba
import numpy as np
from numba import njit, prange, typed

from quadfield.scenario.checks import control_period
from quadfield.scenario.schema import Scenario
from quadfield.sim import signals as G
from quadfield.sim.compile import CompiledRun, as_plant, compile_run
from quadfield.sim.driver import end_of, new_carry, run_loop
from quadfield.sim.status import Plant

RING_ROWS = 2
"""Rows a metrics-only run keeps (a ring: the latest stored row survives a refused one)."""


def set_threads(threads: int) -> int:
    """Run numba's parallel kernels of this thread on ``threads`` threads (at least 1, at
    most ``NUMBA_NUM_THREADS``, the cores numba found; a count, no unit, shape ()); returns
    the previous setting."""
    previous = numba.get_num_threads()
    ceiling = int(getattr(numba.config, "NUMBA_NUM_THREADS", 1))
    numba.set_num_threads(max(1, min(threads, ceiling)))
    return previous


class BatchRun(NamedTuple):
    """One run of a batch: what ``simulate`` would have returned, less what was not kept."""

    metrics: dict[str, Any]
    """The metrics dict of ``sim.metrics.compute_metrics`` (SI units)."""
    rows: np.ndarray | None
    """(n, 25) the stored rows (``sim.signals``) when the batch kept them, else None."""


def batch_supported(scenario: Scenario, plant: Plant | str | None = None) -> bool:
    """Whether the batch kernel flies ``scenario`` on ``plant`` (None: the scenario's own):
    the continuous loop on the model or chain plant (a state of 14 entries, 18 with rotors, SI). The ``mujoco`` plant and a sampled
    ``[controller]`` step outside the compiled code (a sweep flies those with ``simulate``)."""
    plant = as_plant(scenario.plant if plant is None else plant)
    return plant != Plant.MUJOCO and not (
        plant == Plant.MODEL and control_period(scenario) is not None
    )


@njit(cache=True, parallel=True, nogil=True, error_model="numpy")
def fly_many(specs, scratches, outputs, rngs, carries) -> None:
    """Fly every run of the typed lists (one entry per run, all of one numba type: ``RunSpec``,
    ``Scratch``, ``Outputs``, generator, loop state ``carry`` of shape (C_X + 14,), SI) to its
    end, in parallel over the runs; each ``carries[i]`` ends as ``run_loop`` leaves it."""
    n = len(specs)
    for j in prange(n):
        i = n - n + j  # a signed index (prange's own is unsigned)
        spec = specs[i]
        run_loop(spec, scratches[i], outputs[i], rngs[i], carries[i], spec.config.n_steps + 1)


def compile_batch(
    scenarios: Sequence[Scenario], plant: Plant | str | None = None, *, keep_rows: bool = False
) -> list[CompiledRun]:
    """Each scenario compiled as ``simulate`` compiles it (rows (n, 25), SI); without
    ``keep_rows`` its rows buffer is a ring of shape (2, 25) (metrics only). Raises InputError for a scenario
    the batch cannot fly (``batch_supported``)."""
    from quadfield.errors import InputError

    runs = []
    for scenario in scenarios:
        if not batch_supported(scenario, plant):
            raise InputError(
                f"scenario '{scenario.name}'",
                "plant",
                "the batch engine flies the continuous loop on the model or chain plant; "
                "the mujoco plant and a sampled [controller] are flown one run at a time",
            )
        run = compile_run(scenario, scenario.plant if plant is None else plant)
        if not keep_rows:
            out = run.outputs
            run = run._replace(outputs=out._replace(rows=np.zeros((RING_ROWS, G.N_COLUMNS))))
        runs.append(run)
    return runs


def _groups(runs: Sequence[CompiledRun]) -> list[list[int]]:
    """Indices of ``runs`` grouped by the numba type of their records (one kernel each).

    ``numba.typeof`` of a run's record tree costs about a millisecond, more than a short run
    flies in, so the runs are first grouped by what decides their type almost always (the
    stage classes and the state's length) and a group is typed whole only when its members
    are not all of one type (``typed.List`` refuses them)."""
    from quadfield.sim.closed_loop import stage_classes

    coarse: dict[Any, list[int]] = {}
    for i, run in enumerate(runs):
        coarse.setdefault((stage_classes(run.spec), run.x0.shape[0]), []).append(i)
    return list(coarse.values())


def _typed_groups(runs: Sequence[CompiledRun], indices: list[int]) -> list[list[int]]:
    """``indices`` split by the exact numba type of each run's records."""
    exact: dict[Any, list[int]] = {}
    for i in indices:
        run = runs[i]
        key = numba.typeof((run.spec, run.scratch, run.outputs, run.rng, run.x0))
        exact.setdefault(key, []).append(i)
    return list(exact.values())


def _lists(runs: Sequence[CompiledRun], carries: list[np.ndarray], indices: list[int]) -> tuple:
    """The kernel's typed lists of the runs ``indices`` (records of one numba type; numba
    refuses, with some exception, a member of another type)."""
    members = [runs[i] for i in indices]
    return (
        typed.List([r.spec for r in members]),
        typed.List([r.scratch for r in members]),
        typed.List([r.outputs for r in members]),
        typed.List([r.rng for r in members]),
        typed.List([carries[i] for i in indices]),
    )


def fly_batch(runs: Sequence[CompiledRun], threads: int | None = None) -> list[BatchRun]:
    """Fly compiled ``runs`` (``compile_batch``) on ``threads`` numba threads (None: numba's
    current setting) and return each one's ``BatchRun`` (metrics in SI units, rows (n, 25)),
    in order."""
    carries = [new_carry(run.x0, run.outputs.metrics) for run in runs]
    previous = numba.get_num_threads() if threads is None else set_threads(threads)
    try:
        calls = []
        for indices in _groups(runs):
            try:
                calls.append(_lists(runs, carries, indices))
            except Exception:  # records of more than one type (an array of another layout)
                calls += [_lists(runs, carries, exact) for exact in _typed_groups(runs, indices)]
        with numba.parallel_chunksize(1):
            for lists in calls:
                fly_many(*lists)
    finally:
        numba.set_num_threads(previous)
    return [_batch_run(run, end_of(carry)) for run, carry in zip(runs, carries, strict=True)]


def _batch_run(run: CompiledRun, end: Any) -> BatchRun:
    """The ``BatchRun`` of a flown ``run`` that ended with ``end``: its rows when its buffer
    held every row, else (a ring) its metrics from the last stored row."""
    from quadfield.sim.simulation import result_of

    cfg, rows = run.spec.config, run.outputs.rows
    if rows.shape[0] >= cfg.n_steps // cfg.output_every + 1:  # every row kept
        result = result_of(run, end)
        return BatchRun(result.metrics, result.rows)
    n = end.n_rows
    last = rows[(n - 1) % rows.shape[0]][None, :] if n else rows[:0]
    ring = run._replace(outputs=run.outputs._replace(rows=last))
    return BatchRun(result_of(ring, end._replace(n_rows=min(n, 1))).metrics, None)


def run_batch(
    scenarios: Sequence[Scenario],
    plant: Plant | str | None = None,
    *,
    keep_rows: bool = False,
    threads: int | None = None,
) -> list[BatchRun]:
    """Fly every scenario (validated) on ``plant`` (None: each scenario's own) in one parallel
    kernel call per stage combination, on ``threads`` numba threads (None: numba's setting),
    and return one ``BatchRun`` per scenario, in order: its metrics (SI units) equal
    ``simulate``'s bit for bit, and with ``keep_rows`` its rows (n, 25) too. Raises InputError as ``simulate`` does."""
    return fly_batch(compile_batch(scenarios, plant, keep_rows=keep_rows), threads)
