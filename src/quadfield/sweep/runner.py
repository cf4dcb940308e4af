"""Flying a sweep: chunks of runs through the batch engine, on this machine or a Dask cluster.

A chunk (``Sweep.chunk``) is the unit of work everywhere: ``fly_chunk`` builds its runs'
scenarios, flies those the batch kernel supports in one parallel call (``sim.batch``) and
the others (the mujoco plant, a sampled controller) one by one, and returns one row per run.
A run's row depends on the sweep and its index alone, so the local backend (this process, or
a pool of worker processes) and the Dask backend (a ``LocalCluster``, or the workers of a
scheduler) give the same rows, bit for bit. The results folder (``sweep.store``) keeps each
chunk as it arrives, so an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, NamedTuple

from quadfield.errors import InputError
from quadfield.sweep.spec import Sweep, cell

METRIC_COLUMNS = (
    "final_position_error_m", "final_yaw_error_rad", "time_to_goal_s", "yaw_settle_time_s",
    "min_clearance_m", "collided", "path_length_m", "max_speed_mps", "max_abs_roll_rad",
    "max_abs_pitch_rad", "thrust_min_N", "thrust_max_N", "min_rotor_force_N",
    "infeasible_fraction", "saturated_fraction", "max_infeasible_demand_N", "status",
    "end_time_s", "collision_time_s", "status_reason", "stopped_by", "jerk_rms_mps3",
    "max_abs_yaw_rate_radps",
)  # fmt: skip
"""The metric columns of a results row, in ``sim.metrics.compute_metrics`` order (SI units)."""
TEXT_METRICS = ("status", "status_reason", "stopped_by")
REFUSED = "refused"
"""The status of a run whose combination of values its validation refused (``error`` says why)."""
PATH_COLUMNS = ("run", "t", "x", "y", "z", "psi", "rho")
"""Columns of a kept trajectory row: run index, t (s), x, y, z (m), psi (rad), rho (m)."""

_KERNEL_LOCK = threading.Lock()
"""One parallel kernel at a time in a process (numba's workqueue layer is not thread safe)."""


def swept_types(sweep: Sweep) -> dict[str, Any]:
    """The pyarrow type of each swept key's column, from every value it can take: int64 for
    integers only, float64 for numbers, bool, string; JSON text for anything else."""
    import pyarrow as pa

    def kind(values: list[Any]) -> Any:
        if all(isinstance(v, bool) for v in values):
            return pa.bool_()
        if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            return pa.int64()
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            return pa.float64()
        return pa.string()

    types = {key: kind(list(values)) for key, values in sweep.grid}
    for d in sweep.draws:
        if d.kind == "integers":
            types[d.key] = pa.int64()
        elif d.kind == "choice":
            types[d.key] = kind(list(d.args))
        else:
            types[d.key] = pa.float64()
    return types


def results_schema(sweep: Sweep) -> Any:
    """The pyarrow schema of a results row: ``run``, the swept keys, every metric, ``error``."""
    import pyarrow as pa

    fields = [pa.field("run", pa.int64())]
    fields += [pa.field(k, t) for k, t in swept_types(sweep).items()]
    for name in METRIC_COLUMNS:
        typ = (
            pa.string()
            if name in TEXT_METRICS
            else pa.bool_()
            if name == "collided"
            else pa.float64()
        )
        fields.append(pa.field(name, typ))
    fields.append(pa.field("error", pa.string()))
    return pa.schema(fields)


def _as_type(value: Any, typ: Any) -> Any:
    import pyarrow as pa

    if value is None:
        return None
    if typ == pa.float64():
        return float(value)
    if typ == pa.string():
        return value if isinstance(value, str) else cell(value)
    return value


class Chunk(NamedTuple):
    """What a chunk's work returns: its rows and, when kept, its trajectories."""

    chunk: int
    """Its index."""
    runs: Any
    """pyarrow Table (``results_schema``)."""
    paths: Any | None
    """pyarrow Table (``PATH_COLUMNS``) or None."""
    steps: int
    """Integration steps flown (every run's, summed)."""


class Prepared(NamedTuple):
    """A chunk ready for the kernel: every run's values, the outcome of those already decided
    (refused, or flown one by one), the compiled runs of the batch."""

    chunk: int
    runs: list[int]
    values: dict[int, dict[str, Any]]
    outcome: dict[int, Any]
    batch: list[Any]
    batch_runs: list[int]
    steps: int


def prepare_chunk(sweep: Sweep, index: int) -> Prepared:
    """Build chunk ``index``'s scenarios and compile its batch (Python work, holding the
    interpreter); runs the batch kernel cannot fly (mujoco, a sampled controller) are flown
    here with ``simulate``, a refused one keeps its one-line reason."""
    from quadfield.sim.batch import BatchRun, batch_supported, compile_batch
    from quadfield.sim.simulation import simulate

    keep = sweep.trajectories
    runs = list(sweep.chunk(index))
    values = {i: sweep.values(i) for i in runs}
    outcome: dict[int, Any] = {}
    batch: list[Any] = []
    batch_runs: list[int] = []
    steps = 0
    for i in runs:
        try:
            scenario = sweep.scenario(i)
            if batch_supported(scenario, sweep.plant):
                batch.extend(compile_batch([scenario], sweep.plant, keep_rows=keep))
                batch_runs.append(i)
            else:
                result = simulate(scenario, sweep.plant)
                outcome[i] = BatchRun(result.metrics, result.rows if keep else None)
                steps += round(result.metrics["end_time_s"] / scenario.dt_s) + 1
        except InputError as exc:
            outcome[i] = exc.message
    return Prepared(index, runs, values, outcome, batch, batch_runs, steps)


def fly_prepared(prepared: Prepared, threads: int | None = None) -> list[Any]:
    """The ``BatchRun`` of every compiled run of ``prepared``, flown in one parallel kernel
    on ``threads`` numba threads (the kernel itself releases the interpreter)."""
    from quadfield.sim.batch import fly_batch

    if not prepared.batch:
        return []
    with _KERNEL_LOCK:
        return fly_batch(prepared.batch, threads)


def fly_chunk(sweep: Sweep, index: int, threads: int | None = None) -> Chunk:
    """Fly chunk ``index`` of ``sweep`` on ``threads`` numba threads (None: numba's setting)
    and return its rows. A run whose values are refused gets the status ``refused`` and the
    one-line reason in ``error``; every other run its metrics (SI units)."""
    prepared = prepare_chunk(sweep, index)
    return finish_chunk(sweep, prepared, fly_prepared(prepared, threads))


def finish_chunk(sweep: Sweep, prepared: Prepared, flown: list[Any]) -> Chunk:
    """The rows of a prepared chunk whose batch has flown (``flown``, in batch order)."""
    import numpy as np
    import pyarrow as pa

    from quadfield.sim import signals as G

    keep = sweep.trajectories
    runs, values, outcome = prepared.runs, prepared.values, dict(prepared.outcome)
    steps = prepared.steps
    for i, run, done in zip(prepared.batch_runs, prepared.batch, flown, strict=True):
        outcome[i] = done
        steps += round(done.metrics["end_time_s"] / run.spec.config.dt_s) + 1
    schema = results_schema(sweep)
    columns: dict[str, list[Any]] = {f.name: [] for f in schema}
    path_parts = []
    for i in runs:
        got = outcome[i]
        columns["run"].append(i)
        for key, value in values[i].items():
            columns[key].append(_as_type(value, schema.field(key).type))
        if isinstance(got, str):
            for name in METRIC_COLUMNS:
                columns[name].append(REFUSED if name == "status" else None)
            columns["error"].append(got)
            continue
        for name in METRIC_COLUMNS:
            columns[name].append(_as_type(got.metrics[name], schema.field(name).type))
        columns["error"].append(None)
        if keep and got.rows is not None and got.rows.shape[0]:
            r = got.rows
            part = np.column_stack(
                [
                    np.full(r.shape[0], i, dtype=float),
                    r[:, G.COL_T],
                    r[:, G.COL_STATE + 0],
                    r[:, G.COL_STATE + 1],
                    r[:, G.COL_STATE + 2],
                    r[:, G.COL_STATE + 5],
                    r[:, G.COL_RHO],
                ]
            )
            path_parts.append(part)
    table = pa.table(
        {k: pa.array(v, type=schema.field(k).type) for k, v in columns.items()}, schema=schema
    )
    paths = None
    if keep:
        data = np.concatenate(path_parts) if path_parts else np.zeros((0, len(PATH_COLUMNS)))
        arrays = [pa.array(data[:, 0].astype(np.int64))] + [
            pa.array(data[:, j]) for j in range(1, len(PATH_COLUMNS))
        ]
        paths = pa.table(arrays, names=list(PATH_COLUMNS))
    return Chunk(prepared.chunk, table, paths, steps)


# ---------------------------------------------------------------------------------------------
# backends: each yields the chunks as they finish


def cores() -> int:
    """The CPU cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _init_worker(threads: int) -> None:
    """In a worker process: leave Ctrl-C to the parent (which stops the pool) and use
    ``threads`` numba threads."""
    from quadfield.sim.batch import set_threads

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_threads(threads)


def _pipelined(sweep: Sweep, todo: list[int]) -> Iterator[Chunk]:
    """The chunks ``todo`` flown in this process, the next one prepared (its scenarios
    validated and compiled, Python work) while the kernel flies the current one on every
    core, so the set-up of a run does not wait for the flights."""
    from concurrent.futures import ThreadPoolExecutor

    if not todo:
        return
    kernel = ThreadPoolExecutor(max_workers=1, thread_name_prefix="quadfield-kernel")
    try:
        prepared = prepare_chunk(sweep, todo[0])
        for upcoming in [*todo[1:], None]:
            flight = kernel.submit(fly_prepared, prepared)
            following = prepare_chunk(sweep, upcoming) if upcoming is not None else None
            yield finish_chunk(sweep, prepared, flight.result())
            prepared = following  # type: ignore[assignment]
    finally:
        # Ctrl-C: the chunk in flight is dropped (its kernel cannot be stopped; the
        # command leaves without waiting for it)
        kernel.shutdown(wait=False, cancel_futures=True)


def _fly_in_worker(sweep: Sweep, index: int) -> Chunk:
    return fly_chunk(sweep, index)


def local_chunks(sweep: Sweep, todo: list[int], workers: int) -> Iterator[Chunk]:
    """The chunks ``todo`` flown here: in this process with every core's thread (one worker),
    or by ``workers`` processes sharing the cores."""
    if workers <= 1 or len(todo) <= 1:
        yield from _pipelined(sweep, todo)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    threads = max(1, cores() // workers)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_init_worker, initargs=(threads,)
    ) as pool:
        pending = {pool.submit(_fly_in_worker, sweep, i) for i in todo[: 2 * workers]}
        queue = list(todo[2 * workers :])
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield future.result()
                    if queue:
                        pending.add(pool.submit(_fly_in_worker, sweep, queue.pop(0)))
        except BaseException:
            # Ctrl-C or an error: the chunks in flight are dropped, their workers stopped
            for future in pending:
                future.cancel()
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _fly_on_dask(sweep: Sweep, index: int) -> Chunk:
    """A chunk on a Dask worker: one numba thread per task (the worker's threads run tasks
    side by side)."""
    return fly_chunk(sweep, index, threads=1)


def dask_chunks(
    sweep: Sweep, todo: list[int], workers: int, scheduler: str | None
) -> Iterator[Chunk]:
    """The chunks ``todo`` flown on Dask: the scheduler at ``scheduler`` (its workers), or a
    ``LocalCluster`` of ``workers`` single-threaded processes when none is given. A worker
    lost mid-way has its chunks flown again elsewhere (the scheduler's own recovery)."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - a dependency
        raise InputError("--backend", None, f"dask is not installed: {exc}") from None
    cluster = None
    try:
        if scheduler is None:
            # its worker processes start with Ctrl-C ignored: the sweep stops them itself
            main = threading.current_thread() is threading.main_thread()
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
            try:
                cluster = LocalCluster(
                    n_workers=max(1, workers), threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=40,
                )  # fmt: skip
            finally:
                if main:
                    signal.signal(signal.SIGINT, previous)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(
                    "--scheduler", None, f"cannot reach a Dask scheduler at {scheduler!r}: {exc}"
                ) from None
    except BaseException:
        if cluster is not None:
            cluster.close()
        raise
    try:
        shared = client.scatter(sweep, broadcast=True)
        futures = client.map(_fly_on_dask, [shared] * len(todo), todo, pure=False, retries=2)
        for future in as_completed(futures):
            yield future.result()
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------------------------------------
# the sweep


class SweepReport(NamedTuple):
    """How a sweep ended."""

    runs_done: int
    runs_total: int
    chunks_flown: int
    """Chunks flown by this call (a resumed sweep's earlier ones not counted)."""
    steps: int
    """Integration steps flown by this call."""
    wall_s: float
    complete: bool


def run_sweep(
    sweep: Sweep,
    out: Any,
    *,
    workers: int = 1,
    backend: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    source_text: str = "",
    progress: Callable[[int, int], None] | None = None,
) -> SweepReport:
    """Fly ``sweep`` into the results folder ``out`` (``sweep.store``) on ``backend``
    ("local": ``workers`` processes, or this one; "dask": ``scheduler`` or a LocalCluster of
    ``workers``), each chunk kept as it finishes. ``resume`` continues the sweep ``out``
    holds. ``progress(runs_done, runs_total)`` is called after every chunk. On Ctrl-C the
    finished chunks are merged and kept, and the KeyboardInterrupt goes on."""
    from quadfield.sweep.store import SweepFolder

    if backend not in ("local", "dask"):
        raise InputError("--backend", None, f"{backend!r}: use local or dask")
    if scheduler is not None and backend != "dask":
        raise InputError("--scheduler", None, "a scheduler address needs --backend dask")
    if not isinstance(workers, int) or not 1 <= workers <= 4096:
        raise InputError("--workers", None, f"{workers!r}: use an integer in [1, 4096]")
    began = time.perf_counter()
    with SweepFolder(out, sweep, resume=resume, source_text=source_text) as folder:
        done = folder.done_chunks()
        todo = [i for i in range(sweep.n_chunks) if i not in done]
        runs_done = sum(len(sweep.chunk(i)) for i in done)
        if progress is not None:
            progress(runs_done, sweep.n_runs)
        steps, flown = 0, 0
        chunks = (
            local_chunks(sweep, todo, workers)
            if backend == "local"
            else dask_chunks(sweep, todo, workers, scheduler)
        )

        def status(complete: bool) -> dict[str, Any]:
            wall = time.perf_counter() - began
            return {
                "sweep": sweep.name,
                "complete": complete,
                "runs_done": runs_done,
                "runs_total": sweep.n_runs,
                "chunks_done": len(done),
                "chunks_total": sweep.n_chunks,
                "last_call": {
                    "backend": backend,
                    "workers": workers,
                    "chunks_flown": flown,
                    "steps": steps,
                    "wall_s": round(wall, 3),
                    "vehicle_steps_per_s": round(steps / wall) if wall > 0 else None,
                },
            }

        try:
            for chunk in chunks:
                folder.write_chunk(chunk.chunk, chunk.runs, chunk.paths)
                done.add(chunk.chunk)
                runs_done += chunk.runs.num_rows
                steps += chunk.steps
                flown += 1
                if progress is not None:
                    progress(runs_done, sweep.n_runs)
        finally:
            close = getattr(chunks, "close", None)
            if close is not None:
                close()
            folder.merge(status(len(done) == sweep.n_chunks))
    wall = time.perf_counter() - began
    return SweepReport(runs_done, sweep.n_runs, flown, steps, wall, len(done) == sweep.n_chunks)


__all__ = ["METRIC_COLUMNS", "Chunk", "SweepReport", "fly_chunk", "results_schema", "run_sweep"]
