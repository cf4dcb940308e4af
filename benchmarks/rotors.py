"""What rotor-level actuation costs: ``report-sim1`` on each physical preset flown at the rotors
level and at the inputs level, side by side.

For each of ``report-physical``, ``crazyflie2`` and ``os4`` the same 60 s flight is timed twice:
with ``actuation.level = "rotors"`` (``RotorPlant``: 18 states, speed commands within the range,
first-order motors, the gyroscopic term from the speeds) and with ``actuation.level =
"inputs"`` (the ideal inputs applied as they are). Both keep the preset and the field's derived
force limit (``navigation.force_limit = "auto"`` derives it from the vehicle, whatever the
level), so the only difference is the rotor stage. The plain ``report-sim1`` (the report's
vehicle, no rotor range) is timed as the reference row.

Every figure is ``quadfield.simulate(scenario)`` as a user calls it (``compile_run``, which
derives the force limit, cached, then the compiled loop and the metrics), in one child process
pinned to one CPU with one BLAS/numba thread, after one warm-up call of every variant; the
variants alternate within each repeat so drift in the machine's load hits them alike. The part
that is ``compile_run`` alone is timed the same way. Rows: medians, min, max (s) and the ratio
of medians rotors / inputs per preset; target <= 1.5 (the issue's speed target).

Run: ``.venv/bin/python benchmarks/rotors.py [--repeat N] [--json PATH]`` (default 15 repeats,
``benchmarks/results/rotors.json``). Prints a table; exits 0 whatever the targets say (shared
machines are noisy), 2 when the worker process fails (quadfield not importable, a
refused scenario: its message is printed).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from pinning import machine, pin_one_cpu

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
SCENARIO = "report-sim1"
PRESETS = ("report-physical", "crazyflie2", "os4")
"""The physical presets: each has a rotor speed range, so "auto" flies it at the rotors level."""
TARGET_RATIO = 1.5
"""Rotor-level run at most this times the ideal-input run (median over median)."""
MARK = "QUADFIELD-ROTORS "
"""Prefix of the one stdout line through which the worker returns its JSON."""


# --------------------------------------------------------------------------------------------
# worker side (a child process)
# --------------------------------------------------------------------------------------------


def variants(presets: tuple[str, ...]) -> dict[str, list[str]]:
    """Name -> overrides of ``report-sim1``: ``reference`` (as shipped), then for each preset
    ``<preset>/rotors`` and ``<preset>/inputs``."""
    out: dict[str, list[str]] = {"reference": []}
    for preset in presets:
        for level in ("rotors", "inputs"):
            out[f"{preset}/{level}"] = [f'vehicle.preset="{preset}"', f'actuation.level="{level}"']
    return out


def _worker(repeat: int, presets: tuple[str, ...]) -> None:
    """Time ``simulate`` and ``compile_run`` of every variant, interleaved, and print the JSON."""
    cpu = pin_one_cpu()
    import quadfield
    from quadfield.sim.compile import compile_run

    scenarios = {k: quadfield.load_scenario(SCENARIO, v) for k, v in variants(presets).items()}
    info: dict[str, dict[str, Any]] = {}
    t0 = time.perf_counter()
    for key, sc in scenarios.items():  # warm-up: kernels loaded (or compiled), caches filled
        run = compile_run(sc)
        m = quadfield.simulate(sc).metrics
        planner = run.spec.planner
        info[key] = {
            "status": m["status"],
            "plant_stage": type(run.spec.plant).__name__,
            "allocation_stage": type(run.spec.allocation).__name__,
            "force_limit_m_per_s4": getattr(planner, "force_max", None),
            "saturated_fraction": m["saturated_fraction"],
            "max_infeasible_demand_N": m["max_infeasible_demand_N"],
            "time_to_goal_s": m["time_to_goal_s"],
            "n_states": int(run.x0.shape[0]),
        }
    warmup_s = time.perf_counter() - t0
    sim: dict[str, list[float]] = {k: [] for k in scenarios}
    comp: dict[str, list[float]] = {k: [] for k in scenarios}
    keys = list(scenarios)
    for i in range(repeat):
        # alternate the order too, so neither level always runs right after the other
        for key in keys if i % 2 == 0 else keys[::-1]:
            sc = scenarios[key]
            gc.collect()
            t = time.perf_counter()
            quadfield.simulate(sc)
            sim[key].append(time.perf_counter() - t)
            gc.collect()
            t = time.perf_counter()
            compile_run(sc)
            comp[key].append(time.perf_counter() - t)
    payload = {
        "pinned_cpu": cpu,
        "warmup_s": warmup_s,
        "duration_s": scenarios["reference"].duration_s,
        "dt_s": scenarios["reference"].dt_s,
        "info": info,
        "simulate_s": sim,
        "compile_run_s": comp,
    }
    sys.stdout.write(MARK + json.dumps(payload) + "\n")
    sys.stdout.flush()


# --------------------------------------------------------------------------------------------
# parent side
# --------------------------------------------------------------------------------------------


def child_env() -> dict[str, str]:
    """The worker's environment: one BLAS/numba thread, the Agg backend."""
    env = dict(os.environ)
    env.update(
        OPENBLAS_NUM_THREADS="1",
        OMP_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        NUMBA_NUM_THREADS="1",
        MPLBACKEND="Agg",
        PYTHONDONTWRITEBYTECODE="1",
    )
    return env


def stats(samples: list[float]) -> dict[str, Any]:
    """Median, min and max of ``samples`` (s), and the samples."""
    return {
        "median": statistics.median(samples),
        "min": min(samples),
        "max": max(samples),
        "n": len(samples),
        "samples": samples,
    }


def summarize(raw: dict[str, Any], presets: tuple[str, ...]) -> dict[str, Any]:
    """The rows: per variant the simulate and compile_run statistics; per preset the ratio of
    medians rotors / inputs and its verdict."""
    rows: dict[str, Any] = {}
    for key in raw["simulate_s"]:
        rows[key] = {
            "simulate_s": stats(raw["simulate_s"][key]),
            "compile_run_s": stats(raw["compile_run_s"][key]),
            **raw["info"][key],
        }
    ratios: dict[str, Any] = {}
    for preset in presets:
        rot, inp = rows[f"{preset}/rotors"], rows[f"{preset}/inputs"]
        ratio = rot["simulate_s"]["median"] / inp["simulate_s"]["median"]
        loop_rot = rot["simulate_s"]["median"] - rot["compile_run_s"]["median"]
        loop_inp = inp["simulate_s"]["median"] - inp["compile_run_s"]["median"]
        ratios[preset] = {
            "ratio_simulate": ratio,
            "ratio_without_compile_run": loop_rot / loop_inp if loop_inp > 0 else None,
            "target_max": TARGET_RATIO,
            "pass": ratio <= TARGET_RATIO,
        }
    return {"variants": rows, "ratios": ratios}


def render(report: dict[str, Any]) -> None:
    """Print the table."""
    rows, ratios = report["variants"], report["ratios"]
    print(
        f"{'variant':<24} {'simulate s':>10} {'min':>8} {'max':>8} {'compile_run s':>13} "
        f"{'F limit':>8} {'sat.':>5} {'status':<10}"
    )
    for key, r in rows.items():
        s, c = r["simulate_s"], r["compile_run_s"]
        lim = r["force_limit_m_per_s4"]
        lim_text = "-" if lim is None else f"{lim:.1f}"
        print(
            f"{key:<24} {s['median']:>10.4f} {s['min']:>8.4f} {s['max']:>8.4f} "
            f"{c['median']:>13.5f} {lim_text:>8} {r['saturated_fraction']:>5.2f} {r['status']:<10}"
        )
    print()
    print(f"{'preset':<16} {'rotors/inputs':>13} {'loop only':>9} {'target':>7}  verdict")
    for preset, r in ratios.items():
        loop = r["ratio_without_compile_run"]
        loop_text = "-" if loop is None else f"{loop:.2f}"
        verdict = "PASS" if r["pass"] else "FAIL"
        print(
            f"{preset:<16} {r['ratio_simulate']:>13.2f} {loop_text:>9} "
            f"{r['target_max']:>7.2f}  {verdict}"
        )
    print(
        f"medians of {report['options']['repeat']} alternating samples, one pinned CPU; "
        "targets never change the exit code"
    )


def main(argv: list[str] | None = None) -> int:
    """Measure in a worker process, print the table, write the JSON; 0 once measured."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="samples per variant (15)")
    parser.add_argument(
        "--preset", action="append", choices=PRESETS, help="physical preset (repeatable; all)"
    )
    parser.add_argument("--json", type=Path, default=RESULTS / "rotors.json", help="output JSON")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    presets = tuple(args.preset) if args.preset else PRESETS
    if args.worker:
        _worker(args.repeat, presets)
        return 0
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--repeat", str(args.repeat)]
    for preset in presets:
        cmd += ["--preset", preset]
    began = time.perf_counter()
    sys.stderr.write(f"timing {len(presets)} presets x 2 levels + reference, x{args.repeat}\n")
    proc = subprocess.run(cmd, env=child_env(), capture_output=True, text=True)
    raw = next(
        (
            json.loads(line[len(MARK) :])
            for line in reversed(proc.stdout.splitlines())
            if line.startswith(MARK)
        ),
        None,
    )
    if raw is None:
        sys.stderr.write(f"the worker failed (rc {proc.returncode}): {proc.stderr[-1500:]}\n")
        return 2
    report = {
        "scenario": SCENARIO,
        "options": {"repeat": args.repeat, "presets": list(presets)},
        "machine": machine(),
        "pinned_cpu": raw["pinned_cpu"],
        "warmup_s": raw["warmup_s"],
        "duration_s": raw["duration_s"],
        "dt_s": raw["dt_s"],
        **summarize(raw, presets),
        "total_runtime_s": time.perf_counter() - began,
    }
    render(report)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json} ({report['total_runtime_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
