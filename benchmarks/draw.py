"""quadfield benchmark: drawing a run's figures for worlds of many obstacles.

Run with ``.venv/bin/python benchmarks/draw.py``. For worlds of 100, 1 000 and 10 000 random
spheres (``random_spheres``, a region that grows with the count), times every figure that
``quadfield run`` writes, plus the ``--3d`` view: building the figure and writing its PNG, in
this process, the median of ``--repeat`` samples. Prints a table and writes JSON to
``benchmarks/results/draw.json``. The run is a straight 50-row path from start to goal (no
simulation: drawing is what is measured). The target is 10 s for the 10 000-sphere world's
figures together; the script exits 0 whatever it says (shared machines are noisy).

Options::

    --repeat N     samples per figure (default 3)
    --counts ...   obstacle counts (default 100 1000 10000)
    --json PATH    where to write the JSON
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
TARGET_S = 10.0
"""Most seconds the figures of a 10 000-obstacle world may take together (issue target)."""


def world_result(count: int) -> Any:
    """A Result over ``count`` random spheres (seed 1, region side 6 sqrt(count) m)."""
    import numpy as np

    from quadfield.scenario.loader import load_scenario, scenario_from_dict
    from quadfield.sim.result import Result
    from quadfield.sim.signals import TRAJECTORY_COLUMNS
    from quadfield.world.generators import generate
    from quadfield.world.obstacles import world_arrays

    side = round(6.0 * math.sqrt(count), 1)
    world = generate(
        "random_spheres", 1, count=count, region_m=((0.0, side), (0.0, side), (2.0, 12.0))
    )
    raw = load_scenario("report-sim1").model_dump(mode="python")
    raw.update(
        name=f"random_spheres-{count}",
        obstacles=world.obstacles,
        start={"position_m": list(world.start_m), "yaw_rad": 0.0},
        goal={"position_m": list(world.goal_m), "yaw_rad": 0.0},
    )
    scenario = scenario_from_dict(raw, f"{count} spheres")
    rows = np.zeros((50, len(TRAJECTORY_COLUMNS)))
    rows[:, 0] = np.linspace(0.0, 20.0, 50)
    rows[:, 1:4] = np.linspace(world.start_m, world.goal_m, 50)
    rows[:, TRAJECTORY_COLUMNS.index("rho")] = 1.0
    rows[:, TRAJECTORY_COLUMNS.index("rho_est")] = 1.0
    return Result(scenario, "model", rows, {}, world=world_arrays(scenario.obstacles))


def time_figures(result: Any, repeat: int, folder: Path) -> dict[str, float]:
    """Median seconds (build + write) of each run figure and the 3D view of ``result``."""
    from quadfield.viz.figures import run_figures, save

    times: dict[str, float] = {}
    for name, plot, _ in run_figures(result, view_3d=True):
        samples = []
        for _ in range(repeat):
            start = time.perf_counter()
            save(plot(result), folder / name)
            samples.append(time.perf_counter() - start)
        times[name] = statistics.median(samples)
    return times


def main() -> int:
    """Measure, print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--counts", type=int, nargs="+", default=[100, 1000, 10_000])
    parser.add_argument("--json", type=Path, default=HERE / "results" / "draw.json")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for count in args.counts:
            result = world_result(count)
            times = time_figures(result, args.repeat, Path(tmp))
            rows.append({"obstacles": count, "seconds": times, "total_s": sum(times.values())})
            print(f"  {count} obstacles: {sum(times.values()):.2f} s", file=sys.stderr, flush=True)
    names = list(rows[0]["seconds"])
    print(f"drawing a run's figures, median of {args.repeat} (s, build + PNG)")
    print(
        f"{'obstacles':>10} "
        + " ".join(f"{n.removesuffix('.png'):>9}" for n in names)
        + "     total"
    )
    for row in rows:
        cells = " ".join(f"{row['seconds'][n]:9.2f}" for n in names)
        verdict = ""
        if row["obstacles"] == 10_000:
            verdict = "  pass" if row["total_s"] <= TARGET_S else "  FAIL"
            verdict += f" (target {TARGET_S:g} s)"
        print(f"{row['obstacles']:>10} {cells} {row['total_s']:9.2f}{verdict}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    report = {
        "when": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "machine": {"cpus": os.cpu_count(), "load_1min": load, "python": platform.python_version()},
        "repeat": args.repeat,
        "target_10000_s": TARGET_S,
        "rows": rows,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json} (1-min load average {load})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
