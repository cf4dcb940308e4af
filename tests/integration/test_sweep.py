"""Sweeps end to end: the batch engine, the runner's backends, resume after SIGKILL, bad files.

Independent truth used here:

- the batch engine (``sim.batch.run_batch``) against N single ``simulate`` runs of the very
  same scenarios: metrics dicts ``==`` and stored rows ``np.array_equal`` (design §18: a batch
  run is the single run bit for bit), with per-run seeds (laser noise, gusts, sensor noise) so
  that a generator shared or swapped between runs would show;
- a sweep flown one way (one worker, in this process) against the same sweep flown another
  (two worker processes, a Dask LocalCluster, a scheduler and workers started here, a sweep
  killed with SIGKILL and resumed, a Dask worker killed mid-way): the results tables
  ``pyarrow.Table.equals``, and the ``run`` column exactly 0..n-1;
- malformed sweep files through the ``quadfield sweep`` command: exit code 2, one line on
  stderr naming the key, no traceback.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_cli import assert_one_line_error

from quadfield.scenario.loader import load_scenario
from quadfield.sim.batch import run_batch
from quadfield.sim.simulation import simulate

SHORT = ["duration_s=3.0"]
LASER = [
    'sensing="laser"',
    "laser.noise_std_m=0.05",
    "laser.dropout_probability=0.05",
    "laser.horizontal_rays=90",
]
ROTORS = ['vehicle.preset="report-physical"']
DISTURBED = [
    "disturbances.drag_m2=[0.05, 0.05, 0.08]",
    "disturbances.wind_mps=[0.5, -0.3, 0.0]",
    "disturbances.gust_std_mps=0.4",
    "disturbances.gust_length_m=5.0",
    "disturbances.position_noise_m=0.002",
    "disturbances.velocity_noise_mps=0.002",
]
VEHICLES: dict[str, tuple[list[str], str]] = {
    "model": ([], "model"),
    "chain": ([], "chain"),
    "rotors": (ROTORS, "model"),
    "disturbed": (DISTURBED, "model"),
}
STARTS = ([0.0, 0.0, 7.0], [0.4, -0.3, 7.2], [-0.2, 0.5, 6.8])


def _scenario(*overrides: str) -> Any:
    return load_scenario("report-sim1", [*SHORT, *overrides])


def _per_run(j: int, disturbed: bool = False) -> list[str]:
    """Run ``j``'s own start and seeds (every generator of the run seeded differently; the
    disturbance seeds only where disturbances fly: the chain plant refuses them)."""
    x, y, z = STARTS[j % len(STARTS)]
    own = [f"start.position_m=[{x}, {y}, {z}]", f"laser.seed={101 + j}"]
    if disturbed:
        own += [f"disturbances.gust_seed={7 + 3 * j}", f"disturbances.noise_seed={13 + 5 * j}"]
    return own


def _assert_equal_to_single(scenarios: list[Any], plant: str | None) -> None:
    """run_batch with and without rows equals simulate, run by run, bit for bit."""
    singles = [simulate(s, plant) for s in scenarios]
    with_rows = run_batch(scenarios, plant, keep_rows=True, threads=2)
    metrics_only = run_batch(scenarios, plant)
    assert len(with_rows) == len(metrics_only) == len(scenarios)
    for j, (one, full, lean) in enumerate(zip(singles, with_rows, metrics_only, strict=True)):
        assert full.metrics == one.metrics, j
        assert lean.metrics == one.metrics, j
        assert full.rows is not None and np.array_equal(full.rows, one.rows), j
        assert lean.rows is None
    # the runs really differ (their seeds and starts matter): no run equals its neighbour
    for a, b in itertools.pairwise(singles):
        assert not np.array_equal(a.rows, b.rows)


@pytest.mark.parametrize(
    "sensing",
    ["exact", pytest.param("laser", id="laser")],
)
@pytest.mark.parametrize(
    "vehicle",
    [
        "model",
        pytest.param("chain", marks=pytest.mark.slow),
        pytest.param("rotors", marks=pytest.mark.slow),
        pytest.param("disturbed", marks=pytest.mark.slow),
    ],
)
def test_batch_equals_single_runs(sensing: str, vehicle: str) -> None:
    extra, plant = VEHICLES[vehicle]
    sense = LASER if sensing == "laser" else []
    disturbed = vehicle == "disturbed"
    scenarios = [_scenario(*sense, *extra, *_per_run(j, disturbed)) for j in range(4)]
    if vehicle == "rotors":
        assert scenarios[0].vehicle.preset == "report-physical"
    _assert_equal_to_single(scenarios, plant)
    # runs 0 and 3 share their start and differ in their seeds only: their generators decide
    first, fourth = simulate(scenarios[0], plant).rows, simulate(scenarios[3], plant).rows
    stochastic = sensing == "laser" or disturbed
    assert np.array_equal(first, fourth) != stochastic


def test_batch_mixes_combinations_and_early_ends() -> None:
    """Exact and laser runs in one call, a trapped run (ends at 2 s) and one that collides
    (the status flags it, the run goes on) beside full runs: each equals its single run."""
    trapped = ["limits.progress_window_s=1.0", "limits.min_progress_m=50.0"]
    collides = [
        "start.position_m=[1.5, 2.5, 7.0]",
        "goal.position_m=[6.0, 10.0, 7.0]",
        "gains.k_r=0.001",
    ]
    scenarios = [
        _scenario(*_per_run(0)),
        _scenario(*LASER, *_per_run(1)),
        _scenario(*trapped),
        _scenario(*LASER, *_per_run(2)),
        _scenario(*collides),
        _scenario(*LASER, *trapped, *_per_run(3)),
        _scenario(*_per_run(4)),
    ]
    singles = [simulate(s) for s in scenarios]
    assert singles[2].metrics["status"] == "trapped"
    assert singles[2].metrics["end_time_s"] < 2.5
    assert singles[5].metrics["status"] == "trapped"
    assert singles[4].metrics["collided"] is True
    assert singles[0].metrics["end_time_s"] == 3.0
    for threads in (1, 2):
        flown = run_batch(scenarios, keep_rows=True, threads=threads)
        for j, (one, got) in enumerate(zip(singles, flown, strict=True)):
            assert got.metrics == one.metrics, (threads, j)
            assert got.rows is not None and np.array_equal(got.rows, one.rows), (threads, j)
    lean = run_batch(scenarios)
    assert [r.metrics for r in lean] == [s.metrics for s in singles]


# ---------------------------------------------------------------------------------------------
# sweeps: the same rows whatever the chunking, the workers, the backend, the interruptions

QUICK_SWEEP = """\
name = "quick"
base = "report-sim1"
seed = 5
[set]
duration_s = 2.0
[grid]
"gains.k_a" = [1.0, 3.0]
"gains.k_r" = [2.0, 5.0]
[random]
runs = 3
"start.position_m.1" = { uniform = [-0.5, 0.5] }
[output]
chunk_runs = 2
"""
"""12 runs in 6 chunks of 2, a few ms each."""
SLOW_SWEEP = """\
name = "slow"
base = "report-sim1"
seed = 9
[set]
duration_s = 3.0
dt_s = 1e-5
[grid]
"gains.k_a" = [2.0, 3.0]
[random]
runs = 5
"start.position_m.1" = { uniform = [-0.5, 0.5] }
[output]
chunk_runs = 1
"""
"""10 runs in 10 chunks of one, 300 000 steps each (about 0.3-0.6 s a run): slow enough to
be killed between its first chunk and its last."""
SLOW_RUNS = 10


def _command() -> list[str]:
    script = Path(sys.executable).with_name("quadfield")
    return [str(script)] if script.exists() else [sys.executable, "-m", "quadfield.cli"]


def _env() -> dict[str, str]:
    return {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}


def quadfield_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*_command(), *args], capture_output=True, text=True, timeout=timeout, env=_env()
    )


def _results(out: Path) -> Any:
    import pyarrow.parquet as pq

    return pq.read_table(out / "results.parquet")


def _sweep_file(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _local_reference(folder: Path, text: str) -> Any:
    """The sweep flown in this process with one worker (the reference rows)."""
    from quadfield.sweep.runner import run_sweep
    from quadfield.sweep.spec import load_sweep

    sweep = load_sweep(_sweep_file(folder, text))
    report = run_sweep(sweep, folder / "reference", workers=1)
    assert report.complete and report.runs_done == sweep.n_runs
    return _results(folder / "reference")


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory: pytest.TempPathFactory) -> Any:
    return _local_reference(tmp_path_factory.mktemp("slow"), SLOW_SWEEP)


class Processes:
    """Processes started by a test, each killed (its whole session) when the test ends."""

    def __init__(self) -> None:
        self.started: list[subprocess.Popen] = []

    def start(self, args: list[str], log: Path | None = None) -> subprocess.Popen:
        """Start ``args`` in its own session; its output piped, or into the file ``log``
        (a long-lived process, whose output nobody reads until it ends)."""
        if log is None:
            out: Any = subprocess.PIPE
            err: Any = subprocess.PIPE
        else:
            out, err = open(log, "w"), subprocess.STDOUT  # noqa: SIM115
        proc = subprocess.Popen(
            args, env=_env(), start_new_session=True, stdout=out, stderr=err, text=True
        )
        if log is not None:
            out.close()
        self.started.append(proc)
        return proc

    def kill_all(self) -> None:
        for proc in self.started:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):  # ended meanwhile
                    os.killpg(proc.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.communicate(timeout=30)


@pytest.fixture
def processes() -> Iterator[Processes]:
    procs = Processes()
    try:
        yield procs
    finally:
        procs.kill_all()


def _wait_for(predicate: Any, timeout: float, what: str, proc: Any = None) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"{what}: the process ended ({proc.returncode}): {out}{err}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def _chunk_files(out: Path) -> list[Path]:
    folder = out / "chunks"
    return sorted(folder.glob("runs-*.parquet")) if folder.is_dir() else []


def test_sweep_rows_independent_of_workers_and_chunking(tmp_path: Path) -> None:
    from quadfield.sweep.runner import run_sweep
    from quadfield.sweep.spec import load_sweep

    sweep = load_sweep(_sweep_file(tmp_path, QUICK_SWEEP))
    assert sweep.n_runs == 12 and sweep.n_chunks == 6
    one = run_sweep(sweep, tmp_path / "one", workers=1)
    two = run_sweep(sweep, tmp_path / "two", workers=2)
    assert one.complete and two.complete
    assert one.runs_done == two.runs_done == 12
    a, b = _results(tmp_path / "one"), _results(tmp_path / "two")
    assert a.num_rows == 12
    assert a.column("run").to_pylist() == list(range(12))
    assert a.equals(b)
    # another chunking of the same runs: the same rows
    other = load_sweep(
        _sweep_file(tmp_path, QUICK_SWEEP.replace("chunk_runs = 2", "chunk_runs = 5"), "c5.toml")
    )
    assert other.n_chunks == 3
    run_sweep(other, tmp_path / "five", workers=2)
    assert _results(tmp_path / "five").equals(a)
    # every row is its run's single simulate (independent of the batch engine)
    rows = a.to_pylist()
    for i in (0, 5, 11):
        single = simulate(sweep.scenario(i)).metrics
        assert rows[i]["gains.k_a"] == sweep.values(i)["gains.k_a"]
        assert rows[i]["start.position_m.1"] == sweep.values(i)["start.position_m.1"]
        for key in ("final_position_error_m", "path_length_m", "min_clearance_m", "status"):
            assert rows[i][key] == single[key], (i, key)
    # the CSV holds the same rows
    import pyarrow.csv as pacsv

    csv = pacsv.read_csv(tmp_path / "one" / "results.csv")
    assert csv.column("run").to_pylist() == list(range(12))
    np.testing.assert_array_equal(
        csv.column("path_length_m").to_numpy(), a.column("path_length_m").to_numpy()
    )
    status = json.loads((tmp_path / "one" / "status.json").read_text())
    assert status["complete"] is True and status["runs_done"] == 12


def test_kept_trajectories_are_the_single_runs_rows(tmp_path: Path) -> None:
    """With ``trajectories = true`` each run's kept path (x, y, z, psi, rho every
    trajectory_dt_s) and its metrics are those of its own ``simulate`` at that output step."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from quadfield.sim import signals as G
    from quadfield.sweep.runner import run_sweep
    from quadfield.sweep.spec import load_sweep

    text = QUICK_SWEEP.replace(
        "[output]\n", "[output]\ntrajectories = true\ntrajectory_dt_s = 0.05\n"
    )
    sweep = load_sweep(_sweep_file(tmp_path, text))
    report = run_sweep(sweep, tmp_path / "out")
    assert report.complete
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    paths = pq.read_table(tmp_path / "out" / "paths.parquet")  # merged, in run order
    assert paths.equals(
        pa.concat_tables(
            [pq.read_table(p) for p in sorted((tmp_path / "out" / "chunks").glob("paths-*"))]
        )
    )
    run_of = np.asarray(paths.column("run").to_pylist())
    assert sorted(set(run_of)) == list(range(sweep.n_runs))
    columns = {"x": 0, "y": 1, "z": 2, "psi": 5}
    for i in (0, 5, 11):
        single = simulate(sweep.scenario(i))
        assert single.scenario.output_dt_s == 0.05
        kept = run_of == i
        assert np.array_equal(
            np.asarray(paths.column("t").to_pylist())[kept], single.rows[:, G.COL_T]
        )
        for name, offset in columns.items():
            got = np.asarray(paths.column(name).to_pylist())[kept]
            assert np.array_equal(got, single.rows[:, G.COL_STATE + offset]), (i, name)
        assert rows[i]["final_position_error_m"] == single.metrics["final_position_error_m"]
        assert rows[i]["max_abs_yaw_rate_radps"] == single.metrics["max_abs_yaw_rate_radps"]


def test_refused_combination_is_a_row(tmp_path: Path) -> None:
    """Each grid value is valid alone, their combination puts the start inside the cylinder
    (axis through (3, 5), radius 1 m): that run's row says ``refused`` and why, the others
    fly and equal their single runs."""
    from quadfield.sweep.runner import run_sweep
    from quadfield.sweep.spec import parse_sweep

    raw = {
        "name": "combo",
        "base": "report-sim1",
        "set": {"duration_s": 2.0},
        "grid": {"start.position_m.0": [0.0, 3.0], "start.position_m.1": [0.0, 5.0]},
    }
    sweep = parse_sweep(raw, "combo.toml")
    report = run_sweep(sweep, tmp_path / "out")
    assert report.complete and report.runs_done == 4
    rows = _results(tmp_path / "out").to_pylist()
    assert [r["run"] for r in rows] == [0, 1, 2, 3]
    assert rows[3]["status"] == "refused"
    assert "run 3" in rows[3]["error"] and "start.position_m" in rows[3]["error"]
    assert rows[3]["final_position_error_m"] is None
    for i in range(3):
        assert rows[i]["error"] is None
        single = simulate(sweep.scenario(i)).metrics
        assert rows[i]["status"] == single["status"]
        assert rows[i]["path_length_m"] == single["path_length_m"]


def test_resume_on_a_new_folder_starts_the_sweep(tmp_path: Path) -> None:
    path = _sweep_file(tmp_path, QUICK_SWEEP)
    out = tmp_path / "new"
    proc = quadfield_cli("sweep", str(path), "--out", str(out), "--resume")
    assert proc.returncode == 0, proc.stderr
    assert _results(out).column("run").to_pylist() == list(range(12))
    assert (out / "sweep.toml").read_text() == QUICK_SWEEP


@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted(
    tmp_path: Path, slow_reference: Any, processes: Processes
) -> None:
    path = _sweep_file(tmp_path, SLOW_SWEEP)
    out = tmp_path / "out"
    proc = processes.start([*_command(), "sweep", str(path), "--out", str(out), "--workers", "2"])
    _wait_for(lambda: len(_chunk_files(out)) >= 1, 240, "a first chunk file", proc)
    assert proc.poll() is None
    os.killpg(proc.pid, signal.SIGKILL)  # the command and its worker processes
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    kept = len(_chunk_files(out))
    assert 1 <= kept < SLOW_RUNS, "the sweep ended before it could be killed mid-way"
    from quadfield.sweep.store import read_results

    _, partial = read_results(out)  # the finished chunks of a killed sweep, whole
    runs = partial.column("run").to_pylist()
    assert len(runs) >= kept and len(set(runs)) == len(runs)
    assert partial.equals(slow_reference.take(runs))
    assert (
        not (out / "results.parquet").exists()
        or not json.loads((out / "status.json").read_text())["complete"]
    )
    resumed = quadfield_cli("sweep", str(path), "--out", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    table = _results(out)
    assert table.column("run").to_pylist() == list(range(SLOW_RUNS))
    assert table.equals(slow_reference)
    status = json.loads((out / "status.json").read_text())
    assert status["complete"] is True
    assert status["last_call"]["chunks_flown"] == SLOW_RUNS - kept
    # resuming a complete sweep flies nothing and keeps the rows
    again = quadfield_cli("sweep", str(path), "--out", str(out), "--resume")
    assert again.returncode == 0, again.stderr
    assert _results(out).equals(slow_reference)
    assert json.loads((out / "status.json").read_text())["last_call"]["chunks_flown"] == 0


@pytest.mark.slow
def test_dask_local_cluster_equals_local(tmp_path: Path) -> None:
    path = _sweep_file(tmp_path, QUICK_SWEEP)
    (tmp_path / "ref").mkdir()
    reference = _local_reference(tmp_path / "ref", QUICK_SWEEP)
    out = tmp_path / "dask"
    proc = quadfield_cli(
        "sweep", str(path), "--out", str(out), "--backend", "dask", "--workers", "2"
    )
    assert proc.returncode == 0, proc.stderr
    assert _results(out).equals(reference)


def _dask_bin(name: str) -> str:
    script = Path(sys.executable).with_name(name)
    assert script.exists(), "the dask command of dask[distributed]"
    return str(script)


@pytest.fixture
def dask_cluster(tmp_path: Path, processes: Processes) -> Iterator[tuple[str, list[Any]]]:
    """A scheduler and two single-threaded workers (no nanny: each worker is the process
    started), on loopback, as separate processes; yields (address, worker processes)."""
    dask = _dask_bin("dask")
    file = tmp_path / "scheduler.json"
    scheduler = processes.start(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(file)],
        log=tmp_path / "scheduler.log",
    )  # fmt: skip
    _wait_for(file.exists, 120, "the scheduler file", scheduler)
    _wait_for(lambda: "address" in file.read_text(), 30, "the scheduler address", scheduler)
    address = json.loads(file.read_text())["address"]
    assert address.startswith("tcp://127.0.0.1:")
    workers = [
        processes.start(
            [
                dask,
                "worker",
                "--scheduler-file",
                str(file),
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
                "--name",
                f"w{k}",
            ],
            log=tmp_path / f"worker{k}.log",
        )
        for k in range(2)
    ]
    from dask.distributed import Client

    with Client(address, timeout=60) as client:
        client.wait_for_workers(2, timeout=120)
    yield address, workers


@pytest.mark.slow
def test_dask_scheduler_and_workers_equal_local(
    tmp_path: Path, dask_cluster: tuple[str, list[Any]]
) -> None:
    address, _ = dask_cluster
    path = _sweep_file(tmp_path, QUICK_SWEEP)
    (tmp_path / "ref").mkdir()
    reference = _local_reference(tmp_path / "ref", QUICK_SWEEP)
    out = tmp_path / "dask"
    proc = quadfield_cli(
        "sweep", str(path), "--out", str(out), "--backend", "dask", "--scheduler", address
    )
    assert proc.returncode == 0, proc.stderr
    assert _results(out).equals(reference)


@pytest.mark.slow
def test_dask_worker_killed_midway(
    tmp_path: Path,
    slow_reference: Any,
    dask_cluster: tuple[str, list[Any]],
    processes: Processes,
) -> None:
    address, workers = dask_cluster
    path = _sweep_file(tmp_path, SLOW_SWEEP)
    out = tmp_path / "out"
    proc = processes.start(
        [*_command(), "sweep", str(path), "--out", str(out), "--backend", "dask",
         "--scheduler", address]
    )  # fmt: skip
    _wait_for(lambda: len(_chunk_files(out)) >= 1, 240, "a first chunk file", proc)
    assert len(_chunk_files(out)) < SLOW_RUNS
    os.kill(workers[0].pid, signal.SIGKILL)
    workers[0].wait(timeout=30)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    table = _results(out)
    assert table.column("run").to_pylist() == list(range(SLOW_RUNS))
    assert table.equals(slow_reference)


# ---------------------------------------------------------------------------------------------
# malformed sweep files and options: one line naming the key, exit code 2, no traceback

HEAD = 'name = "bad"\nbase = "report-sim1"\n[set]\nduration_s = 2.0\n'
BAD_FILES = {
    "unknown-top-key": ('name = "bad"\nbase = "report-sim1"\nbogus = 1\n', ["bogus"]),
    "unknown-grid-key": (HEAD + '[grid]\n"gains.k_aa" = [1.0, 2.0]\n', ["grid.gains.k_aa"]),
    "empty-grid": (HEAD + '[grid]\n"gains.k_a" = []\n', ["grid.gains.k_a", "empty"]),
    "grid-negative-gain": (HEAD + '[grid]\n"gains.k_a" = [1.0, -1.0]\n', ["grid.gains.k_a"]),
    "grid-first-negative": (HEAD + '[grid]\n"gains.k_a" = [-1.0, 1.0]\n', ["grid.gains.k_a"]),
    "grid-nan": (HEAD + '[grid]\n"gains.k_r" = [1.0, nan]\n', ["grid.gains.k_r"]),
    "grid-inf": (HEAD + '[grid]\n"gains.k_r" = [inf]\n', ["grid.gains.k_r"]),
    "grid-huge-time": (
        'name = "bad"\nbase = "report-sim1"\n[grid]\nduration_s = [2.0, 1e308]\n',
        ["grid.duration_s"],
    ),
    "grid-not-a-list": (HEAD + '[grid]\n"gains.k_a" = 1.0\n', ["grid.gains.k_a"]),
    "random-unknown": (
        HEAD + '[random]\n"start.position_m.1" = { gaussian = [0.0, 1.0] }\n',
        ["random.start.position_m.1", "gaussian"],
    ),
    "random-low-equals-high": (
        HEAD + '[random]\n"start.position_m.1" = { uniform = [1.0, 1.0] }\n',
        ["random.start.position_m.1"],
    ),
    "random-low-above-high": (
        HEAD + '[random]\n"start.position_m.1" = { uniform = [1.0, -1.0] }\n',
        ["random.start.position_m.1"],
    ),
    "loguniform-zero": (
        HEAD + '[random]\n"gains.k_a" = { loguniform = [0.0, 2.0] }\n',
        ["random.gains.k_a"],
    ),
    "loguniform-negative": (
        HEAD + '[random]\n"gains.k_a" = { loguniform = [-1.0, 2.0] }\n',
        ["random.gains.k_a"],
    ),
    "integers-not-integer": (
        HEAD + '[random]\n"laser.seed" = { integers = [0.5, 3] }\n',
        ["random.laser.seed"],
    ),
    "integers-empty-range": (
        HEAD + '[random]\n"laser.seed" = { integers = [3, 3] }\n',
        ["random.laser.seed"],
    ),
    "integers-out-of-scenario-range": (
        HEAD + '[random]\n"laser.seed" = { integers = [0, 4294967297] }\n',
        ["random.laser.seed"],
    ),
    "normal-zero-std": (
        HEAD + '[random]\n"start.position_m.1" = { normal = [0.0, 0.0] }\n',
        ["random.start.position_m.1"],
    ),
    "uniform-refused-by-scenario": (
        HEAD + '[random]\n"gains.k_a" = { uniform = [-2.0, 1.0] }\n',
        ["random.gains.k_a"],
    ),
    "random-runs-zero": (HEAD + "[random]\nruns = 0\n", ["random.runs"]),
    "set-and-grid": (
        HEAD + '"gains.k_a" = 1.0\n[grid]\n"gains.k_a" = [1.0, 2.0]\n',
        ["gains.k_a", "[set]"],
    ),
    "grid-and-random": (
        HEAD + '[grid]\n"gains.k_a" = [1.0]\n[random]\n"gains.k_a" = { uniform = [1.0, 2.0] }\n',
        ["random.gains.k_a", "[grid]"],
    ),
    "world-key-without-world": (
        HEAD + '[grid]\n"world.density_per_m2" = [0.1]\n',
        ["world.density_per_m2", "[world]"],
    ),
    "world-params-without-generator": (HEAD + "[world]\ndensity_per_m2 = 0.1\n", ["world"]),
    "unknown-generator": (HEAD + '[world]\ngenerator = "maze9"\n', ["world.generator", "maze9"]),
    "missing-base": ('name = "bad"\n[set]\nduration_s = 2.0\n', ["base"]),
    "base-file-missing": ('name = "bad"\nbase = "nowhere.toml"\n', ["base", "nowhere"]),
    "base-unknown-name": ('name = "bad"\nbase = "report-sim9"\n', ["base"]),
    "not-toml": ('name = "bad"\nbase = = "report-sim1"\n', []),
    "chunk-runs-zero": (HEAD + "[output]\nchunk_runs = 0\n", ["output.chunk_runs"]),
    "chunk-runs-negative": (HEAD + "[output]\nchunk_runs = -4\n", ["output.chunk_runs"]),
    "output-unknown-key": (HEAD + "[output]\nchunks = 4\n", ["output.chunks"]),
    "bad-name": ('name = "a b/c"\nbase = "report-sim1"\n', ["name"]),
    "bad-plant": (HEAD.replace("[set]", 'plant = "gazebo"\n[set]'), ["plant", "gazebo"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_malformed_sweep_file(case: str, tmp_path: Path) -> None:
    text, words = BAD_FILES[case]
    path = _sweep_file(tmp_path, text, "bad.toml")
    out = tmp_path / "out"
    proc = quadfield_cli("sweep", str(path), "--out", str(out), timeout=120)
    assert_one_line_error(proc, "bad.toml", *words)
    assert not out.exists()  # refused before any run flies


def test_sweep_file_is_a_directory(tmp_path: Path) -> None:
    folder = tmp_path / "adir.toml"
    folder.mkdir()
    proc = quadfield_cli("sweep", str(folder), "--out", str(tmp_path / "out"), timeout=120)
    assert_one_line_error(proc, "adir.toml")


def test_sweep_file_is_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    proc = quadfield_cli("sweep", str(fifo), "--out", str(tmp_path / "out"), timeout=60)
    assert_one_line_error(proc, "pipe.toml")


def test_sweep_file_missing(tmp_path: Path) -> None:
    proc = quadfield_cli("sweep", str(tmp_path / "gone.toml"), "--out", str(tmp_path / "o"))
    assert_one_line_error(proc, "gone.toml")


BAD_OPTIONS = {
    "workers-zero": (["--workers", "0"], ["--workers"]),
    "workers-negative": (["--workers", "-3"], ["--workers"]),
    "scheduler-without-dask": (["--scheduler", "tcp://127.0.0.1:8786"], ["--scheduler"]),
    "unknown-backend": (["--backend", "slurm"], ["--backend", "slurm"]),
    "unreachable-scheduler": (
        ["--backend", "dask", "--scheduler", "tcp://127.0.0.1:9"],
        ["--scheduler"],
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_OPTIONS))
def test_bad_sweep_options(case: str, tmp_path: Path) -> None:
    options, words = BAD_OPTIONS[case]
    path = _sweep_file(tmp_path, QUICK_SWEEP)
    out = tmp_path / "out"
    proc = quadfield_cli("sweep", str(path), "--out", str(out), *options, timeout=120)
    assert_one_line_error(proc, *words)
    assert not _chunk_files(out)


def test_out_holding_another_sweep(tmp_path: Path) -> None:
    path = _sweep_file(tmp_path, QUICK_SWEEP)
    out = tmp_path / "out"
    first = quadfield_cli("sweep", str(path), "--out", str(out))
    assert first.returncode == 0, first.stderr
    before = _results(out)
    # the same sweep again without --resume: refused
    again = quadfield_cli("sweep", str(path), "--out", str(out))
    assert_one_line_error(again, "--out", "--resume")
    # another sweep, without and with --resume: refused
    other = _sweep_file(tmp_path, QUICK_SWEEP.replace("seed = 5", "seed = 6"), "other.toml")
    assert_one_line_error(quadfield_cli("sweep", str(other), "--out", str(out)), "--out")
    assert_one_line_error(
        quadfield_cli("sweep", str(other), "--out", str(out), "--resume"), "--out", "another"
    )
    assert _results(out).equals(before)
    # a folder holding something else: refused
    stray = tmp_path / "stray"
    stray.mkdir()
    (stray / "notes.txt").write_text("mine")
    assert_one_line_error(quadfield_cli("sweep", str(path), "--out", str(stray)), "--out")
    assert (stray / "notes.txt").read_text() == "mine"
    # a file as --out: refused
    assert_one_line_error(
        quadfield_cli("sweep", str(path), "--out", str(stray / "notes.txt")), "--out"
    )


@pytest.mark.slow
@pytest.mark.parametrize("resume", [False, True], ids=["plain", "resume"])
def test_two_sweeps_on_one_folder(tmp_path: Path, processes: Processes, resume: bool) -> None:
    path = _sweep_file(tmp_path, SLOW_SWEEP)
    out = tmp_path / "out"
    first = processes.start([*_command(), "sweep", str(path), "--out", str(out)])
    _wait_for(lambda: (out / "sweep.json").exists(), 120, "the first sweep's record", first)
    second = quadfield_cli("sweep", str(path), "--out", str(out), *(["--resume"] if resume else []))
    assert first.poll() is None, "the first sweep ended before the second started"
    assert_one_line_error(second, "--out", "another sweep")
    stdout, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stdout + stderr
    table = _results(out)
    assert table.column("run").to_pylist() == list(range(SLOW_RUNS))
