"""quadfield fuzz campaign: thousands of hostile inputs through the API and the command line.

Run with ``.venv/bin/python benchmarks/fuzz.py`` (10 000 generated cases and the corpus of
tests/fuzz/corpus). The cases, drivers and oracles are the fuzz suite's (tests/fuzz): every
input class (malformed TOML, unknown keys, wrong types, extreme numbers, deep nesting, hostile
strings, huge lists, empty values, extreme and degenerate obstacles, ``--set`` overrides,
``with_overrides``, ``model_validate``, vehicle presets, generator parameters, ``world``
command lines, RotorPy worlds, flights across obstacles) is drawn from one seeded random
source per case, run in a worker process under a time limit (a hang is a failure) and judged:
accepted, refused cleanly, or a failure (traceback, non-finite output, hang, obstacle
integrity, a message too long or on several lines, a wrong exit code or extra output, an
outcome other than the one a corpus file states).

Most cases run in-process (the API; the command line through ``quadfield.cli.run_cli`` when the
package has it); one in ``--subprocess-every`` runs the real ``quadfield`` command as a process.

Prints a table of counts per class and outcome and writes JSON (default
``benchmarks/results/fuzz.json``, git-ignored) with the counts and up to three examples of each
failure. Exits 1 when any case failed, 0 otherwise.

Options::

    --count N             generated cases (default 10 000)
    --seed S              seed of the campaign (default 0): case i draws from "S-i"
    --subprocess-every K  one generated case in K through a separate process (default 33)
    --no-corpus           leave out the corpus
    --jobs J              worker processes (default 1)
    --timeout SECONDS     limit per case (default 60)
    --json PATH           where to write the JSON
"""

from __future__ import annotations

import argparse
import collections
import datetime as _dt
import json
import random
import sys
import threading
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
RESULTS = HERE / "results"
sys.path.insert(0, str(REPO / "tests" / "fuzz"))

import drivers  # noqa: E402
import hostile  # noqa: E402

from run import git_revision  # noqa: E402  (benchmarks/run.py, beside this script)

WEIGHTS = {
    "malformed_toml": 6,
    "unknown_key": 4,
    "wrong_type": 6,
    "hostile_number": 12,
    "deep_nesting": 3,
    "hostile_string": 5,
    "huge_list": 1,
    "empty_value": 4,
    "obstacle_extreme": 10,
    "obstacle_degenerate": 5,
    "set_override": 10,
    "with_overrides": 6,
    "model_validate": 6,
    "preset": 8,
    "generator": 8,
    "world_cli": 4,
    "rotorpy": 6,
    "integrity": 12,
}
"""Relative share of each input class among the generated cases."""
COLUMNS = ("accepted", "refused", "skipped", *drivers.FAILURES, "expectation")
FAILED = (*drivers.FAILURES, "expectation")
"""Failures: the suite's, a corpus expectation missed, and "harness" (the campaign itself
could not run a case: a defect of the fuzz suite, not of quadfield)."""
EXAMPLES_PER_FAILURE = 3


def plan(count: int, seed: int, subprocess_every: int) -> list[hostile.Case]:
    """The generated cases: case i draws its class, route and input from ``Random(f"{seed}-{i}")``.
    CLI routes go in-process when ``run_cli`` exists, and one case in ``subprocess_every``
    (a CLI case) runs the real command as a process."""
    classes = list(WEIGHTS)
    weights = [WEIGHTS[c] for c in classes]
    in_process = drivers.in_process_cli()
    cases = []
    for i in range(count):
        rng = random.Random(f"{seed}-{i}")
        cls = rng.choices(classes, weights)[0]
        forced = subprocess_every > 0 and i % subprocess_every == 0
        if cls in hostile.API_ONLY and forced:
            cls = rng.choice([c for c in classes if c not in hostile.API_ONLY])
        if cls in hostile.CLI_ONLY or forced:
            route = "cli"
        elif cls in hostile.API_ONLY:
            route = "api"
        else:
            route = "cli" if in_process and rng.random() < 0.4 else "api"
        case = hostile.make_case(rng, cls, route)
        if forced:
            case.subprocess = True
        case.label = case.label or f"{seed}-{i}"
        cases.append(case)
    return cases


def outcome_of(found: dict[str, Any]) -> str:
    """The table column of a verdict: its outcome, or "expectation" when a corpus case was
    accepted where it had to be refused (or the reverse)."""
    if "unexpected" in found and found["outcome"] in ("accepted", "refused"):
        return "expectation"
    return found["outcome"]


def run_all(
    cases: list[hostile.Case], jobs: int, timeout_s: float
) -> list[tuple[hostile.Case, dict[str, Any], float]]:
    """Every case through ``jobs`` workers; (case, verdict, seconds) in the cases' order."""
    results: list[Any] = [None] * len(cases)
    lock = threading.Lock()
    cursor = iter(range(len(cases)))
    started = time.monotonic()
    done = [0]

    def drive() -> None:
        worker = drivers.Worker(timeout_s=timeout_s)
        worker.warm()
        try:
            while True:
                with lock:
                    i = next(cursor, None)
                if i is None:
                    return
                t0 = time.monotonic()
                try:
                    found = worker.run(cases[i])
                except Exception as exc:  # the campaign's own fault: counted apart
                    found = drivers.verdict("harness", f"{type(exc).__name__}: {exc}")
                results[i] = (cases[i], found, time.monotonic() - t0)
                with lock:
                    done[0] += 1
                    if done[0] % 250 == 0:
                        rate = done[0] / (time.monotonic() - started)
                        print(
                            f"  {done[0]}/{len(cases)} cases, {rate:.1f}/s",
                            file=sys.stderr,
                            flush=True,
                        )
        finally:
            worker.close()

    threads = [threading.Thread(target=drive) for _ in range(max(1, jobs))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return results


def table(counts: dict[str, collections.Counter]) -> str:
    """The counts as a text table: one row per class, one column per outcome, and totals."""
    width = max(len(c) for c in [*counts, "class", "total"]) + 2
    head = "class".ljust(width) + "".join(f"{c:>12}" for c in COLUMNS) + f"{'total':>9}"
    lines = [head, "-" * len(head)]
    total: collections.Counter = collections.Counter()
    for cls in sorted(counts):
        row = counts[cls]
        total.update(row)
        lines.append(
            cls.ljust(width)
            + "".join(f"{row.get(c, 0):>12}" for c in COLUMNS)
            + f"{sum(row.values()):>9}"
        )
    lines.append("-" * len(head))
    lines.append(
        "total".ljust(width)
        + "".join(f"{total.get(c, 0):>12}" for c in COLUMNS)
        + f"{sum(total.values()):>9}"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the campaign; 1 when any case failed, else 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=10_000, help="generated cases")
    parser.add_argument("--seed", type=int, default=0, help="seed of the campaign")
    parser.add_argument(
        "--subprocess-every", type=int, default=33, help="one case in K as a process"
    )
    parser.add_argument("--no-corpus", action="store_true", help="leave out the corpus")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--timeout", type=float, default=60.0, help="limit per case (s)")
    parser.add_argument("--json", type=Path, default=RESULTS / "fuzz.json", help="JSON output path")
    args = parser.parse_args(argv)

    cases = plan(args.count, args.seed, args.subprocess_every)
    if not args.no_corpus:
        cases += hostile.corpus_cases()
    in_process = drivers.in_process_cli()
    print(
        f"fuzz: {len(cases)} cases ({args.count} generated, seed {args.seed}); command line "
        f"{'in-process (run_cli)' if in_process else 'as subprocesses (no run_cli)'}",
        file=sys.stderr,
        flush=True,
    )
    started = time.monotonic()
    results = run_all(cases, args.jobs, args.timeout)
    elapsed = time.monotonic() - started

    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    examples: dict[str, list[dict[str, Any]]] = collections.defaultdict(list)
    routes: collections.Counter = collections.Counter()
    slowest: list[tuple[float, str]] = []
    for case, found, seconds in results:
        column = outcome_of(found)
        counts[case.cls][column] += 1
        routes[found.get("how", case.route)] += 1
        slowest.append((seconds, case.short(160)))
        if column in FAILED and len(examples[f"{case.cls}/{column}"]) < EXAMPLES_PER_FAILURE:
            examples[f"{case.cls}/{column}"].append(
                {
                    "case": case.short(600),
                    "detail": found.get("unexpected") or found["detail"],
                    "route": found.get("how", case.route),
                }
            )
    text = table(counts)
    print(text)
    failures = sum(counts[c][f] for c in counts for f in FAILED)
    print(
        f"\n{len(cases)} cases in {elapsed:.0f} s ({len(cases) / elapsed:.1f}/s); routes: {dict(routes)}; failures: {failures}"
    )
    for key in sorted(examples):
        print(f"\n{key}:")
        for example in examples[key][:2]:
            print(f"  {example['detail'][:240]}\n    case: {example['case'][:300]}")

    report = {
        "when": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "commit": (git_revision() or {}).get("commit"),
        "count": args.count,
        "seed": args.seed,
        "cases": len(cases),
        "seconds": round(elapsed, 1),
        "in_process_cli": in_process,
        "routes": dict(routes),
        "counts": {cls: dict(counts[cls]) for cls in sorted(counts)},
        "totals": dict(sum(counts.values(), collections.Counter())),
        "failures": failures,
        "examples": dict(sorted(examples.items())),
        "slowest": [
            {"seconds": round(s, 2), "case": c} for s, c in sorted(slowest, reverse=True)[:10]
        ],
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2, default=repr) + "\n")
    print(f"\nwrote {args.json}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
