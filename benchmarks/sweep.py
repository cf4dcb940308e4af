"""Sweep throughput and memory: vehicle-steps per second of the batch engine and of
``run_sweep``, the gain from a second worker or thread, the peak memory of a large sweep.

A vehicle-step is one RK4 step of one run through the whole pipeline (exact sensing, field,
feedback linearization, eq. (4) model) at dt = 1 ms; a run of ``end_time_s`` counts
``end_time_s / dt + 1`` steps, what the driver flies. Runs are variants of ``report-sim1`` cut
to ``--duration`` seconds (default 3 s: 3 001 steps), each with its own ``gains.k_a`` within
±1 % of the report's 3.0, so no two runs are the same.

1. Throughput at 1, 100 and 10 000 runs (``--quick``: 1, 100, 1 000): ``run_batch`` timed
   whole (end to end: ``compile_batch`` set-up, then ``fly_batch``), with the ``fly_batch``
   wall inside it (the kernel row: typed lists, the compiled ``fly_many`` call, the metrics
   of every run) and the ``fly_many`` call alone (the compiled loop). The scenarios are
   validated once beforehand (``derive``), as a caller holds them. Baseline: one ``simulate``
   of the same scenario, its steps over its wall time ("one run alone").
2. Scaling: a sweep file of 512 runs (``--quick``: 128) written to a temporary folder, flown by
   ``run_sweep(workers=1)`` (this process, every core's numba thread) and ``workers=2`` (two
   spawned processes of one thread each, their start-up included), alternating; then
   ``fly_batch(threads=1)`` against ``threads=2`` on the same runs. Ratio of medians.
3. Memory: a metrics-only sweep of 100 000 runs of 0.05 s (51 steps each; ``--quick``:
   10 000) through ``run_sweep`` in a fresh child; peak RSS of that child
   (``getrusage(RUSAGE_SELF).ru_maxrss``) and of its largest worker (``RUSAGE_CHILDREN``).

Every measurement runs in a child process of the same interpreter (one BLAS thread, numba's
threads left at every core). Run: ``.venv/bin/python benchmarks/sweep.py [--quick]
[--skip-memory] [--json PATH]``; prints a table, writes ``benchmarks/results/sweep.json``,
exits 0 whatever the targets say (shared machines are noisy), 2 when a worker fails.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from pinning import machine

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
SCENARIO = "report-sim1"
K_A = 3.0
"""``report-sim1``'s attraction gain; runs spread over ±1 % of it."""
TARGET_STEPS_PER_S = 4e6
"""Vehicle-steps/s at 10 000 runs, kernel (the issue's target)."""
STRETCH_STEPS_PER_S = 10e6
TARGET_PEAK_RSS_MB = 1000.0
"""Peak resident memory of the 100 000-run metrics-only sweep (MB = 10^6 B), per process."""
MARK = "QUADFIELD-SWEEP "
"""Prefix of the one stdout line through which a worker returns its JSON."""


def ka_values(n: int) -> list[float]:
    """``n`` attraction gains evenly spread over [0.99, 1.01] x ``K_A`` (1/s^2)."""
    if n == 1:
        return [K_A]
    return [K_A * (0.99 + 0.02 * i / (n - 1)) for i in range(n)]


def steps_flown(metrics: dict[str, Any], dt_s: float) -> int:
    """Integration steps a run flew: ``end_time_s / dt_s + 1`` (its initial row included)."""
    return round(metrics["end_time_s"] / dt_s) + 1


def sweep_text(name: str, runs: int, duration_s: float) -> str:
    """A sweep file (TOML) of ``runs`` variants of ``report-sim1`` lasting ``duration_s`` (s),
    ``gains.k_a`` drawn uniformly within ±1 % of 3.0, metrics only."""
    return (
        f'name = "{name}"\nbase = "{SCENARIO}"\nseed = 1\n\n'
        f"[set]\nduration_s = {duration_s!r}\n\n"
        f'[random]\nruns = {runs}\n"gains.k_a" = {{ uniform = [{K_A * 0.99!r}, {K_A * 1.01!r}] }}\n'
    )


def peak_rss_mb() -> dict[str, float]:
    """Peak RSS (MB, 10^6 B) of this process and of its largest finished child (Linux: KiB)."""
    scale = 1024.0 / 1e6 if sys.platform != "darwin" else 1.0 / 1e6
    return {
        "self": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale,
        "children": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * scale,
    }


def _emit(payload: dict[str, Any]) -> None:
    sys.stdout.write(MARK + json.dumps(payload) + "\n")
    sys.stdout.flush()


# --------------------------------------------------------------------------------------------
# worker side (child processes)
# --------------------------------------------------------------------------------------------


class _Timed:
    """A callable wrapped to add its wall time (s) to ``total`` at every call."""

    def __init__(self, fn: Any) -> None:
        self.fn, self.total = fn, 0.0

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.total += time.perf_counter() - t


def _worker_throughput(sizes: list[int], duration_s: float, repeat: int, big_repeat: int) -> None:
    """Time ``run_batch`` at every size (with its ``fly_batch`` and ``fly_many`` parts) and
    one ``simulate`` alone; print the JSON."""
    import numba

    import quadfield
    from quadfield.scenario.loader import derive
    from quadfield.sim import batch

    base = quadfield.load_scenario(SCENARIO)
    dt = base.dt_s
    fly_batch, fly_many = _Timed(batch.fly_batch), _Timed(batch.fly_many)
    batch.fly_batch, batch.fly_many = fly_batch, fly_many  # type: ignore[assignment]  # globals
    warm = [derive(base, {"duration_s": duration_s, "gains.k_a": k}) for k in ka_values(2)]
    t = time.perf_counter()
    batch.run_batch(warm)  # kernels loaded (or compiled) before any timing
    warmup_s = time.perf_counter() - t
    out: dict[str, Any] = {
        "threads": numba.get_num_threads(),
        "dt_s": dt,
        "sensing": base.sensing,
        "duration_s": duration_s,
        "warmup_s": warmup_s,
        "sizes": {},
    }
    for n in sizes:
        t = time.perf_counter()
        scenarios = [derive(base, {"duration_s": duration_s, "gains.k_a": k}) for k in ka_values(n)]
        build_s = time.perf_counter() - t
        reps = big_repeat if n >= 10_000 else repeat
        rows: dict[str, list[float]] = {"run_batch_s": [], "fly_batch_s": [], "fly_many_s": []}
        steps, statuses = 0, dict[str, int]()
        for _ in range(reps):
            gc.collect()
            fly_batch.total = fly_many.total = 0.0
            t = time.perf_counter()
            flown = batch.run_batch(scenarios)
            rows["run_batch_s"].append(time.perf_counter() - t)
            rows["fly_batch_s"].append(fly_batch.total)
            rows["fly_many_s"].append(fly_many.total)
            steps = sum(steps_flown(r.metrics, dt) for r in flown)
            statuses = {}
            for r in flown:
                statuses[r.metrics["status"]] = statuses.get(r.metrics["status"], 0) + 1
            del flown
        out["sizes"][str(n)] = {
            "runs": n,
            "steps": steps,
            "statuses": statuses,
            "scenario_build_s": build_s,
            **rows,
            "rss_mb_after": peak_rss_mb()["self"],
        }
        del scenarios
    # one run alone: simulate, the same scenario, the same way of counting
    alone = derive(base, {"duration_s": duration_s})
    quadfield.simulate(alone)
    samples, steps = [], 0
    for _ in range(max(7, repeat)):
        gc.collect()
        t = time.perf_counter()
        m = quadfield.simulate(alone).metrics
        samples.append(time.perf_counter() - t)
        steps = steps_flown(m, dt)
    out["simulate"] = {"steps": steps, "wall_s": samples, "status": m["status"]}
    _emit(out)


def _worker_scaling(runs: int, duration_s: float, repeat: int) -> None:
    """Time ``run_sweep`` with 1 and 2 workers (alternating) and ``fly_batch`` on 1 and 2
    threads; print the JSON."""
    from quadfield.sim.batch import compile_batch, fly_batch
    from quadfield.sweep.runner import cores, run_sweep
    from quadfield.sweep.spec import load_sweep

    out: dict[str, Any] = {"runs": runs, "duration_s": duration_s, "cores": cores()}
    with tempfile.TemporaryDirectory(prefix="quadfield-bench-sweep-") as tmp:
        folder = Path(tmp)
        path = folder / "scaling.toml"
        path.write_text(sweep_text("bench-scaling", runs, duration_s))
        sweep = load_sweep(path)
        out["chunks"], out["chunk_runs"] = sweep.n_chunks, sweep.chunk_runs
        run_sweep(sweep, folder / "warm", workers=1)  # kernels loaded before any timing
        walls: dict[str, list[float]] = {"1": [], "2": []}
        steps: dict[str, int] = {}
        for i in range(repeat):
            for w in (1, 2) if i % 2 == 0 else (2, 1):
                gc.collect()
                t = time.perf_counter()
                report = run_sweep(sweep, folder / f"w{w}-{i}", workers=w)
                walls[str(w)].append(time.perf_counter() - t)
                steps[str(w)] = report.steps
                if not report.complete:
                    raise RuntimeError(f"the sweep with {w} workers did not complete")
        out["run_sweep_s"], out["run_sweep_steps"] = walls, steps
        scenarios = [sweep.scenario(i) for i in range(runs)]
    threads: dict[str, list[float]] = {"1": [], "2": []}
    kernel_steps = 0
    for i in range(repeat):
        for th in (1, 2) if i % 2 == 0 else (2, 1):
            runs_c = compile_batch(scenarios)
            gc.collect()
            t = time.perf_counter()
            flown = fly_batch(runs_c, threads=th)
            threads[str(th)].append(time.perf_counter() - t)
            kernel_steps = sum(steps_flown(r.metrics, runs_c[0].spec.config.dt_s) for r in flown)
    out["fly_batch_s"], out["fly_batch_steps"] = threads, kernel_steps
    _emit(out)


def _worker_memory(runs: int, duration_s: float, workers: int) -> None:
    """Fly a metrics-only sweep of ``runs`` runs with ``workers`` and print its peak RSS."""
    from quadfield.sweep.runner import run_sweep
    from quadfield.sweep.spec import load_sweep

    before = peak_rss_mb()["self"]
    with tempfile.TemporaryDirectory(prefix="quadfield-bench-memory-") as tmp:
        path = Path(tmp) / "memory.toml"
        path.write_text(sweep_text("bench-memory", runs, duration_s))
        sweep = load_sweep(path)
        t = time.perf_counter()
        report = run_sweep(sweep, Path(tmp) / "out", workers=workers)
        wall = time.perf_counter() - t
        results_bytes = sum(f.stat().st_size for f in (Path(tmp) / "out").rglob("*") if f.is_file())
    rss = peak_rss_mb()
    _emit(
        {
            "runs": runs,
            "duration_s": duration_s,
            "workers": workers,
            "chunks": sweep.n_chunks,
            "wall_s": wall,
            "steps": report.steps,
            "complete": report.complete,
            "rss_mb_after_import": before,
            "peak_rss_mb_self": rss["self"],
            "peak_rss_mb_largest_worker": rss["children"] if workers > 1 else None,
            "results_folder_bytes": results_bytes,
        }
    )


# --------------------------------------------------------------------------------------------
# parent side
# --------------------------------------------------------------------------------------------


def child_env() -> dict[str, str]:
    """A worker's environment: one BLAS thread, the Agg backend; numba on every core."""
    env = dict(os.environ)
    env.update(
        OPENBLAS_NUM_THREADS="1",
        OMP_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        MPLBACKEND="Agg",
        PYTHONDONTWRITEBYTECODE="1",
    )
    env.pop("NUMBA_NUM_THREADS", None)
    return env


def run_worker(*flags: str) -> dict[str, Any]:
    """Run this script as a worker with ``flags``; its JSON. RuntimeError when it fails."""
    cmd = [sys.executable, str(Path(__file__).resolve()), *flags]
    proc = subprocess.run(cmd, env=child_env(), capture_output=True, text=True)
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith(MARK):
            return json.loads(line[len(MARK) :])
    raise RuntimeError(f"worker {flags[:2]} failed (rc {proc.returncode}): {proc.stderr[-1500:]}")


def stats(samples: list[float]) -> dict[str, Any]:
    """Median, min, max and count of ``samples``."""
    return {
        "median": statistics.median(samples),
        "min": min(samples),
        "max": max(samples),
        "n": len(samples),
    }


def summarize_throughput(raw: dict[str, Any]) -> dict[str, Any]:
    """Per size: the three walls' statistics and the steps/s of their medians (and of the best
    sample); the ``simulate`` baseline likewise."""
    rows: dict[str, Any] = {}
    for key, r in raw["sizes"].items():
        row: dict[str, Any] = {"runs": r["runs"], "steps": r["steps"], "statuses": r["statuses"]}
        for part in ("fly_many_s", "fly_batch_s", "run_batch_s"):
            s = stats(r[part])
            row[part] = s
            row[part.replace("_s", "_steps_per_s")] = r["steps"] / s["median"]
            row[part.replace("_s", "_steps_per_s_best")] = r["steps"] / s["min"]
        row["setup_s_median"] = row["run_batch_s"]["median"] - row["fly_batch_s"]["median"]
        row["setup_ms_per_run"] = 1e3 * row["setup_s_median"] / r["runs"]
        row["fly_batch_overhead_ms_per_run"] = (
            1e3 * (row["fly_batch_s"]["median"] - row["fly_many_s"]["median"]) / r["runs"]
        )
        row["rss_mb_after"] = r["rss_mb_after"]
        rows[key] = row
    sim = raw["simulate"]
    s = stats(sim["wall_s"])
    baseline = {"steps": sim["steps"], "wall_s": s, "steps_per_s": sim["steps"] / s["median"]}
    big = rows[max(rows, key=lambda k: rows[k]["runs"])]
    verdict = {
        "runs": big["runs"],
        "kernel_steps_per_s": big["fly_batch_steps_per_s"],
        "target_min": TARGET_STEPS_PER_S,
        "stretch": STRETCH_STEPS_PER_S,
        "pass": big["fly_batch_steps_per_s"] >= TARGET_STEPS_PER_S,
    }
    return {"sizes": rows, "simulate_alone": baseline, "target": verdict}


def summarize_scaling(raw: dict[str, Any]) -> dict[str, Any]:
    """Statistics and the speed-up (ratio of medians) from one to two workers and threads."""
    out: dict[str, Any] = {k: raw[k] for k in ("runs", "duration_s", "cores", "chunks")}
    for name, steps_key in (("run_sweep_s", "run_sweep_steps"), ("fly_batch_s", "fly_batch_steps")):
        one, two = stats(raw[name]["1"]), stats(raw[name]["2"])
        steps = raw[steps_key]
        steps_one = steps["1"] if isinstance(steps, dict) else steps
        out[name] = {
            "1": one,
            "2": two,
            "steps": steps_one,
            "steps_per_s_1": steps_one / one["median"],
            "steps_per_s_2": steps_one / two["median"],
            "speedup": one["median"] / two["median"],
        }
    return out


def render(report: dict[str, Any]) -> None:
    """Print the tables."""
    m = report["machine"]
    print(f"sweep benchmarks — {m['cpu_count']} CPU(s) {m['cpu_model']}, Python {m['python']}")
    tp = report.get("throughput")
    if tp:
        o = report["options"]
        print(
            f"\n1. throughput: report-sim1 variants of {o['duration_s']:g} s, dt 1 ms, exact "
            f"sensing, {tp['threads']} numba threads (M vehicle-steps/s of the median wall)"
        )
        print(
            f"{'runs':>7} {'steps':>11} {'run_batch s':>11} {'end to end':>10} "
            f"{'fly_batch s':>11} {'kernel':>7} {'fly_many s':>10} {'loop':>6} "
            f"{'set-up ms/run':>13} {'n':>2}"
        )
        for r in tp["sizes"].values():
            print(
                f"{r['runs']:>7} {r['steps']:>11,} {r['run_batch_s']['median']:>11.3f} "
                f"{r['run_batch_steps_per_s'] / 1e6:>10.2f} {r['fly_batch_s']['median']:>11.3f} "
                f"{r['fly_batch_steps_per_s'] / 1e6:>7.2f} {r['fly_many_s']['median']:>10.3f} "
                f"{r['fly_many_steps_per_s'] / 1e6:>6.2f} {r['setup_ms_per_run']:>13.2f} "
                f"{r['run_batch_s']['n']:>2}"
            )
        b = tp["simulate_alone"]
        print(
            f"one run alone (simulate, {b['steps']:,} steps): {b['wall_s']['median'] * 1e3:.1f} ms"
            f" = {b['steps_per_s'] / 1e6:.2f} M steps/s"
        )
        v = tp["target"]
        print(
            f"target: kernel at {v['runs']:,} runs >= {v['target_min'] / 1e6:g} M/s (stretch "
            f"{v['stretch'] / 1e6:g} M/s): {v['kernel_steps_per_s'] / 1e6:.2f} M/s, "
            f"{'PASS' if v['pass'] else 'FAIL'}"
        )
    sc = report.get("scaling")
    if sc:
        print(f"\n2. one against two ({sc['runs']} runs of {sc['duration_s']:g} s)")
        print(f"{'what':<26} {'1: s':>8} {'2: s':>8} {'1: M/s':>7} {'2: M/s':>7} {'speed-up':>8}")
        for name, label in (
            ("run_sweep_s", "run_sweep workers 1 / 2"),
            ("fly_batch_s", "fly_batch threads 1 / 2"),
        ):
            r = sc[name]
            print(
                f"{label:<26} {r['1']['median']:>8.3f} {r['2']['median']:>8.3f} "
                f"{r['steps_per_s_1'] / 1e6:>7.2f} {r['steps_per_s_2'] / 1e6:>7.2f} "
                f"{r['speedup']:>7.2f}x"
            )
    mem = report.get("memory")
    if mem:
        worst = mem["peak_rss_mb_self"]
        if mem["peak_rss_mb_largest_worker"] is not None:
            worst = max(worst, mem["peak_rss_mb_largest_worker"])
        print(
            f"\n3. memory: {mem['runs']:,} runs of {mem['duration_s']:g} s, metrics only, "
            f"{mem['workers']} worker(s), {mem['wall_s']:.0f} s "
            f"({mem['runs'] / mem['wall_s']:.0f} runs/s, {mem['steps'] / mem['wall_s'] / 1e3:.0f} k steps/s)"
        )
        largest = mem["peak_rss_mb_largest_worker"]
        print(
            f"peak RSS: sweep process {mem['peak_rss_mb_self']:.0f} MB, largest worker "
            f"{'-' if largest is None else f'{largest:.0f} MB'}; target <= "
            f"{TARGET_PEAK_RSS_MB:.0f} MB per process: {'PASS' if worst <= TARGET_PEAK_RSS_MB else 'FAIL'}"
        )
    print("\nmedians over repeats; targets never change the exit code")


def main(argv: list[str] | None = None) -> int:
    """Measure in worker processes, print the tables, write the JSON; 0 once measured."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="smaller sizes (1 000 runs at most)")
    p.add_argument("--skip-memory", action="store_true", help="skip the large memory sweep")
    p.add_argument("--duration", type=float, default=3.0, help="run length, s (3)")
    p.add_argument("--repeat", type=int, default=None, help="samples per small size (5; 3 quick)")
    p.add_argument("--memory-runs", type=int, default=None, help="100 000 (10 000 quick)")
    p.add_argument("--memory-workers", type=int, default=2, help="workers of the memory sweep")
    p.add_argument("--json", type=Path, default=RESULTS / "sweep.json", help="output JSON")
    p.add_argument("--worker", choices=("throughput", "scaling", "memory"), help=argparse.SUPPRESS)
    p.add_argument("--sizes", default=None, help=argparse.SUPPRESS)
    p.add_argument("--runs", type=int, default=0, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    repeat = args.repeat or (3 if args.quick else 5)
    if repeat < 1 or not 0 < args.duration <= 60:
        p.error("--repeat must be >= 1 and --duration in (0, 60] s")
    if args.worker == "throughput":
        sizes = [int(s) for s in args.sizes.split(",")]
        _worker_throughput(sizes, args.duration, repeat, 1 if args.quick else 2)
        return 0
    if args.worker == "scaling":
        _worker_scaling(args.runs, args.duration, repeat)
        return 0
    if args.worker == "memory":
        _worker_memory(args.runs, args.duration, args.memory_workers)
        return 0

    sizes = [1, 100, 1_000] if args.quick else [1, 100, 10_000]
    scaling_runs = 128 if args.quick else 512
    memory_runs = args.memory_runs or (10_000 if args.quick else 100_000)
    memory_duration = 0.05
    began = time.perf_counter()
    report: dict[str, Any] = {
        "scenario": SCENARIO,
        "options": {
            "quick": args.quick,
            "duration_s": args.duration,
            "repeat": repeat,
            "sizes": sizes,
            "scaling_runs": scaling_runs,
            "memory_runs": None if args.skip_memory else memory_runs,
            "memory_duration_s": memory_duration,
            "memory_workers": args.memory_workers,
        },
        "machine": machine(),
    }
    common = ["--duration", str(args.duration), "--repeat", str(repeat)]
    try:
        sys.stderr.write(f"throughput: {sizes} runs of {args.duration:g} s\n")
        flags = ["--worker", "throughput", "--sizes", ",".join(map(str, sizes)), *common]
        raw = run_worker(*flags, *(["--quick"] if args.quick else []))
        report["throughput"] = {
            "threads": raw["threads"],
            "sensing": raw["sensing"],
            "warmup_s": raw["warmup_s"],
            **summarize_throughput(raw),
        }
        sys.stderr.write(f"scaling: {scaling_runs} runs, workers and threads 1 against 2\n")
        raw = run_worker("--worker", "scaling", "--runs", str(scaling_runs), *common)
        report["scaling"] = summarize_scaling(raw)
        if not args.skip_memory:
            sys.stderr.write(
                f"memory: {memory_runs} runs of {memory_duration:g} s, "
                f"{args.memory_workers} worker(s)\n"
            )
            report["memory"] = run_worker(
                "--worker", "memory", "--runs", str(memory_runs),
                "--duration", str(memory_duration), "--memory-workers", str(args.memory_workers),
            )  # fmt: skip
            report["memory"]["target_max_mb"] = TARGET_PEAK_RSS_MB
    except RuntimeError as exc:
        sys.stderr.write(f"{exc}\n")
        return 2
    report["machine"]["load_average_end"] = (
        list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    )
    report["total_runtime_s"] = time.perf_counter() - began
    render(report)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json} ({report['total_runtime_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
