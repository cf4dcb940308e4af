"""What a ROS 2 bag costs: ``quadfield run`` with and without ``--bag``, and ``write_bag``.

Run with ``.venv/bin/python benchmarks/bag.py`` (``--repeat N``, default 5; ``--json PATH``,
default ``benchmarks/results/bag.json``). Prints a table and writes JSON. Every figure is a
median:

- ``cli_*``: wall time of the ``quadfield run SCENARIO`` command (a fresh process each time,
  kernels already compiled by a warm-up call) without and with ``--bag``, alternating, for
  ``report-sim1`` (60 s, model plant, exact sensing: 6 001 rows) and ``report-gazebo-sim1``
  (80 s, MuJoCo plant, a 45 x 90 laser block: 8 001 rows and 161 kept scans of 4 050 rays),
  with ``--no-figures`` and with the figures (the default command). The overhead is the
  ratio with / without; target <= 1.20.
- ``write_bag_*``: ``io.bag.write_bag`` alone in this process (the run flown once, outside
  the timing), with the fast record path and without it (``FAST_RECORDS = False``: one
  ``rosbags`` ``Writer.write`` per message).

The script exits 0 whatever the targets say: shared machines are noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
SCENARIOS = ("report-sim1", "report-gazebo-sim1")
TARGET_RATIO = 1.20


def _quadfield() -> list[str]:
    script = Path(sys.executable).with_name("quadfield")
    return [str(script)] if script.exists() else [sys.executable, "-m", "quadfield.cli"]


def _timed(args: list[str]) -> float:
    """Wall time (s) of one command; raises when it fails."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    began = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - began
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed: {done.stderr.strip()}")
    return elapsed


def cli_rows(scenario: str, figures: bool, repeat: int, folder: Path) -> dict[str, float]:
    """Median wall times (s) of ``run`` without and with ``--bag``, and their ratio."""
    base = [*_quadfield(), "run", scenario, "--force", "--out", str(folder / "out")]
    if not figures:
        base.append("--no-figures")
    target = folder / "run.mcap"
    with_bag = [*base, "--bag", str(target)]
    _timed(base)  # warm-up: kernels compiled, caches filled
    _timed(with_bag)
    plain, bagged = [], []
    for _ in range(repeat):
        plain.append(_timed(base))
        target.unlink(missing_ok=True)
        bagged.append(_timed(with_bag))
        target.unlink(missing_ok=True)
    a, b = statistics.median(plain), statistics.median(bagged)
    return {"without_bag_s": a, "with_bag_s": b, "ratio": b / a, "bag_extra_s": b - a}


def write_bag_rows(scenario: str, repeat: int, folder: Path) -> dict[str, float]:
    """Median time (s) of ``write_bag`` with and without the fast record path."""
    from quadfield.io import bag
    from quadfield.scenario.loader import load_scenario
    from quadfield.sim.simulation import simulate

    sc = load_scenario(scenario)
    result = simulate(sc, sc.plant)
    out: dict[str, float] = {"rows": float(result.rows.shape[0])}
    for fast in (True, False):
        bag.FAST_RECORDS = fast
        times = []
        for i in range(repeat + 1):
            path = folder / f"w{i}.mcap"
            began = time.perf_counter()
            bag.write_bag(result, path)
            times.append(time.perf_counter() - began)
            out["messages"] = float(bag.bag_info(path).message_count)
            out["bytes"] = float(path.stat().st_size)
            path.unlink()
        out["fast_s" if fast else "per_message_s"] = statistics.median(times[1:])
    bag.FAST_RECORDS = True
    return out


def main() -> int:
    """Measure, print the table, write the JSON; exit 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", type=Path, default=RESULTS / "bag.json")
    args = parser.parse_args()
    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for scenario in SCENARIOS:
            for figures in (False, True):
                name = f"cli_{scenario}_{'figures' if figures else 'no_figures'}"
                print(f"measuring {name} ...", file=sys.stderr, flush=True)
                results[name] = cli_rows(scenario, figures, args.repeat, folder)
            print(f"measuring write_bag_{scenario} ...", file=sys.stderr, flush=True)
            results[f"write_bag_{scenario}"] = write_bag_rows(scenario, args.repeat, folder)
    print(f"{'row':44} {'without':>9} {'with':>9} {'ratio':>7}  target")
    for name, row in results.items():
        if name.startswith("cli_"):
            verdict = "pass" if row["ratio"] <= TARGET_RATIO else "FAIL"
            print(
                f"{name:44} {row['without_bag_s']:8.3f}s {row['with_bag_s']:8.3f}s "
                f"{row['ratio']:7.3f}  <= {TARGET_RATIO:.2f} {verdict}"
            )
    print(f"\n{'write_bag':44} {'fast':>9} {'per msg':>9} {'messages':>9} {'MB':>7}")
    for name, row in results.items():
        if name.startswith("write_bag_"):
            print(
                f"{name:44} {row['fast_s']:8.3f}s {row['per_message_s']:8.3f}s "
                f"{row['messages']:9.0f} {row['bytes'] / 1e6:7.2f}"
            )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "repeat": args.repeat,
        "cpus": os.cpu_count(),
        "target_ratio": TARGET_RATIO,
        "rows": results,
    }
    args.json.write_text(json.dumps(record, indent=2) + "\n")
    print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
