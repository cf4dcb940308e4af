"""Drivers of the fuzz suite: feed a :class:`hostile.Case` to quadfield and judge the outcome.

Routes:

- ``api``: the library in-process (``load_scenario``, ``Scenario.model_validate``,
  ``Scenario.with_overrides``, ``world.generators.generate``, ``world.rotorpy.load_rotorpy_world``)
  and ``simulate`` for what they accept. Only ``InputError`` may come out (``model_validate``
  may also raise pydantic's ``ValidationError``), its message one line of at most 1 000
  printable characters.
- ``cli``: the ``quadfield`` command, in-process through ``quadfield.cli.run_cli`` when the
  package has it, else (and for inputs that block or fill memory) as a subprocess. A refusal
  exits 2 with exactly one stderr line starting ``error: `` and no traceback or warning; an
  accepted ``run`` exits 0 with strict, finite ``metrics.json`` and all-finite
  ``trajectory.csv``; what ``world`` prints loads and is flown too.

Every case runs in a worker process (:class:`Worker`) under a time limit (a hang is a failure)
and a memory limit, so one bad input can neither stop nor starve the suite.

Outcomes: ``accepted``, ``refused`` (cleanly), ``skipped`` (an argument too long for any
process: only the in-process command line takes it), the failures ``traceback``,
``nonfinite``, ``hang``, ``integrity``, ``message`` (too long, several lines, raw control
characters, an unfilled placeholder) and ``exit`` (wrong exit code, extra output, a warning),
and ``harness`` (the suite itself failed to run the case).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import multiprocessing
import os
import pickle
import resource
import shutil
import subprocess
import sys
import tempfile
import traceback
import unicodedata
import warnings
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import hostile  # noqa: E402
import oracle  # noqa: E402

OUTCOMES = (
    "accepted",
    "refused",
    "skipped",
    "traceback",
    "nonfinite",
    "hang",
    "integrity",
    "message",
    "exit",
    "harness",
)
FAILURES = ("traceback", "nonfinite", "hang", "integrity", "message", "exit", "harness")
MEMORY_LIMIT_BYTES = 6 * 2**30
"""Address space allowed to a worker or a command (bytes)."""
ARGUMENT_MAX = 131_072
"""Longest single argument a process can be given on Linux (bytes, MAX_ARG_STRLEN)."""
CSV_RELATIVE = 1e-9
"""trajectory.csv keeps 10 significant digits: positions read back within 1e-9 relative."""


def _limit_memory() -> None:
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))


def quadfield_command() -> list[str]:
    """How to start the ``quadfield`` command: the console script beside this interpreter."""
    script = Path(sys.executable).with_name("quadfield")
    return [str(script)] if script.exists() else [sys.executable, "-m", "quadfield.cli"]


def verdict(outcome: str, detail: str = "", **extra: Any) -> dict[str, Any]:
    """An outcome record: ``outcome`` (one of ``OUTCOMES``) and a one-line ``detail``."""
    detail = " ".join(detail.split())
    return {"outcome": outcome, "detail": detail[:600], **extra}


# --- materialising a case ----------------------------------------------------------------------


def _subst(value: Any, folder: str, depth: int = 0) -> Any:
    """``value`` with ``{dir}`` replaced by ``folder`` in its strings, down to 8 levels (the
    hostile nesting below is passed on as it is)."""
    if isinstance(value, str):
        return value.replace("{dir}", folder)
    if depth > 8:
        return value
    if isinstance(value, list):
        return [_subst(v, folder, depth + 1) for v in value]
    if isinstance(value, dict):
        return {
            (_subst(k, folder) if isinstance(k, str) else k): _subst(v, folder, depth + 1)
            for k, v in value.items()
        }
    return value


def write_files(case: hostile.Case, folder: Path) -> None:
    """Write the case's files into ``folder`` (``{dir}`` in their bytes becomes its path)."""
    for name, content in case.files.items():
        path = folder / name
        if isinstance(content, str) and content.startswith("@"):
            if content == "@dir":
                path.mkdir()
            elif content == "@fifo":
                os.mkfifo(path)
            elif content.startswith("@link:"):
                path.symlink_to(content[len("@link:") :])
            continue
        assert isinstance(content, bytes)
        path.write_bytes(content.replace(b"{dir}", str(folder).encode()))


# --- the API route -------------------------------------------------------------------------------


def _refusal(exc: BaseException, allowed: tuple[type, ...]) -> dict[str, Any]:
    from quadfield.errors import InputError

    if isinstance(exc, InputError):
        problem = oracle.message_problem(exc.message)
        if problem:
            return verdict("message", f"InputError message: {problem}: {exc.message[:300]!r}")
        return verdict("refused", exc.message[:300])
    if allowed and isinstance(exc, allowed):
        return verdict(
            "refused", f"{type(exc).__name__}: {str(exc).splitlines()[0][:200] if str(exc) else ''}"
        )
    where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    at = f" at {Path(where.filename).name}:{where.lineno}" if where else ""
    return verdict(
        "traceback", f"{type(exc).__name__}{at}: {str(exc)[:200]!r}", error=type(exc).__name__
    )


def fly(scenario: Any, plant: str = "model") -> dict[str, Any]:
    """Simulate an accepted scenario (when short enough) and judge the Result: strict finite
    metrics JSON, finite rows, obstacle integrity."""
    from quadfield.sim.simulation import simulate

    steps = scenario.duration_s / scenario.dt_s
    if (
        not math.isfinite(steps)
        or steps > hostile.FLY_STEPS_MAX
        or len(scenario.obstacles) > hostile.FLY_OBSTACLES_MAX
    ):
        return verdict("accepted", "not flown (too long or too many obstacles)")
    result = simulate(scenario, plant)
    bad = oracle.nonfinite_json(result.metrics_json())
    if bad:
        return verdict("nonfinite", f"metrics: {bad}")
    allowed = oracle.allowed_infinite(bool(scenario.obstacles), scenario.sensing == "laser")
    bad = oracle.nonfinite_rows(trajectory_columns(), result.rows, allowed)
    if bad:
        return verdict("nonfinite", f"{bad}; status {result.metrics.get('status')}")
    lies = oracle.integrity_violations(
        scenario.obstacles,
        result.position_m,
        result.metrics,
        scenario.navigation.radius_m,
        tolerance_m=1e-9,
    )
    if lies:
        return verdict("integrity", lies[0], status=result.metrics.get("status"))
    return verdict(
        "accepted", f"flown: {result.metrics.get('status')}", status=result.metrics.get("status")
    )


def trajectory_columns() -> list[str]:
    """The names of a Result's row columns (trajectory.csv's header)."""
    from quadfield.sim import result

    return list(result.TRAJECTORY_COLUMNS)


def base_model() -> Any:
    """The base scenario (``hostile.BASE_SCENARIO``) as a validated Scenario."""
    from quadfield.scenario.schema import Scenario

    return Scenario.model_validate(json.loads(json.dumps(hostile.BASE_SCENARIO)))


def run_api(case: hostile.Case, folder: Path) -> dict[str, Any]:
    """Run an ``api`` case in this process; exceptions become outcomes."""
    from pydantic import ValidationError

    args = _subst(case.args, str(folder))
    allowed: tuple[type, ...] = ()
    try:
        if case.op == "load":
            from quadfield.scenario.loader import load_scenario

            sc = load_scenario(args["target"], args["overrides"])
            return fly(sc, args.get("plant", "model"))
        if case.op == "validate":
            from quadfield.scenario.schema import Scenario

            allowed = (ValidationError,)
            sc = Scenario.model_validate(args["data"])
            allowed = ()
            return fly(sc)
        if case.op == "derive":
            sc = base_model().with_overrides(args["overrides"])
            return fly(sc)
        if case.op == "generate":
            from quadfield.scenario.loader import scenario_from_dict
            from quadfield.world.generators import generate, world_to_scenario_dict

            world = generate(args["name"], args["seed"], **args["params"])
            data = world_to_scenario_dict(world, duration_s=2.0)
            data.update(dt_s=0.01, output_dt_s=0.01)
            data["gains"] = {**data.get("gains", {}), "k_a": 10.0}
            return fly(scenario_from_dict(data, "generated world"))
        if case.op == "rotorpy":
            from quadfield.scenario.loader import scenario_from_dict
            from quadfield.world.rotorpy import load_rotorpy_world

            boxes = load_rotorpy_world(args["path"])
            data = json.loads(json.dumps(hostile.BASE_SCENARIO))
            data["obstacles"] = boxes
            data["gains"]["k_r"] = 0.0
            return fly(scenario_from_dict(data, "RotorPy world"))
        raise AssertionError(f"unknown op {case.op}")
    except Exception as exc:
        return _refusal(exc, allowed)
    except RecursionError as exc:  # pragma: no cover - RecursionError is an Exception
        return _refusal(exc, ())


# --- the CLI route -------------------------------------------------------------------------------


def run_cli_inprocess(argv: list[str]) -> tuple[int, str, str]:
    """``quadfield.cli.run_cli(argv)`` with stdout and stderr captured (exit code, out, err);
    warnings reach the captured stderr as they would a terminal."""
    import quadfield.cli

    out, err = io.StringIO(), io.StringIO()
    with (
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("default")
        code = quadfield.cli.run_cli(list(argv))
    return int(code), out.getvalue(), err.getvalue()


def run_cli_subprocess(argv: list[str], timeout_s: float) -> tuple[int, str, str] | None:
    """The ``quadfield`` command as a separate process (exit code, out, err); None when it
    outlived ``timeout_s`` (it is killed)."""
    env = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "200"}
    env.pop("PYTHONWARNINGS", None)
    try:
        proc = subprocess.run(
            [*quadfield_command(), *argv],
            capture_output=True,
            timeout=timeout_s,
            env=env,
            preexec_fn=_limit_memory,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        return None
    return (
        proc.returncode,
        proc.stdout.decode("utf-8", "replace"),
        proc.stderr.decode("utf-8", "replace"),
    )


def in_process_cli() -> bool:
    """Whether ``quadfield.cli.run_cli`` exists (else the command runs as a subprocess)."""
    try:
        import quadfield.cli
    except Exception:
        return False
    return hasattr(quadfield.cli, "run_cli")


def judge_cli(
    case: hostile.Case, argv: list[str], code: int, out: str, err: str, folder: Path
) -> dict[str, Any]:
    """Judge a command's exit code and output (see the module text)."""
    text = out + err
    if "Traceback" in text:
        last = [ln for ln in err.splitlines() if ln.strip()][-1:] or [""]
        return verdict("traceback", f"exit {code}: {last[0][:300]}")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if code == 2:
        if len(lines) != 1 or not lines[0].startswith("error: "):
            return verdict("exit", f"exit 2 with {len(lines)} stderr lines: {err[:300]!r}")
        problem = oracle.message_problem(lines[0])
        if problem:
            return verdict("message", f"{problem}: {lines[0][:300]!r}")
        return verdict("refused", lines[0][:300])
    if code != 0:
        if "unexpected " in err and "defect" in err:  # an exception the command caught late
            return verdict("traceback", f"exit {code}: {err.strip()[:300]}")
        return verdict("exit", f"exit {code}: {err[-300:]!r}")
    command = argv[0]
    raw = [c for c in out if unicodedata.category(c) in ("Cc", "Cf") and c not in "\n\t"]
    if raw:  # control and format characters (escape codes, bidirectional overrides)
        return verdict(
            "message",
            f"raw control characters {sorted(set(map(repr, raw)))[:5]} on standard output",
        )
    if command == "run":
        allowed = len(lines) == 0 or (len(lines) == 1 and lines[0].startswith("warning: "))
        if not allowed:
            return verdict("exit", f"exit 0 with stderr {err[:300]!r}")
        if lines and oracle.message_problem(lines[0]):
            return verdict("message", f"warning line: {oracle.message_problem(lines[0])}")
        return _judge_run_outputs(case, argv, folder)
    if lines:
        return verdict("exit", f"exit 0 with stderr {err[:300]!r}")
    if command == "show":
        return _load_printed(out, folder, "show")
    if command == "world" and "--describe" not in argv and len(argv) > 1 and out.strip():
        return _fly_printed_world(out, folder)
    return verdict("accepted", f"exit 0, {len(out)} characters out")


def _argument(argv: list[str], flag: str) -> list[str]:
    return [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == flag]


def _judge_run_outputs(case: hostile.Case, argv: list[str], folder: Path) -> dict[str, Any]:
    out_dir = Path(_argument(argv, "--out")[0])
    try:
        metrics_text = (out_dir / "metrics.json").read_text()
        csv_text = (out_dir / "trajectory.csv").read_text()
    except OSError as exc:
        return verdict("exit", f"exit 0 but {exc}")
    bad = oracle.nonfinite_json(metrics_text)
    if bad:
        return verdict("nonfinite", f"metrics.json: {bad}")
    metrics = json.loads(metrics_text)
    from quadfield.scenario.loader import load_scenario

    try:
        sc = load_scenario(argv[1], _argument(argv, "--set"))
    except Exception as exc:
        return verdict(
            "traceback",
            f"run accepted what load_scenario refuses: {type(exc).__name__}: {str(exc)[:200]}",
        )
    allowed = oracle.allowed_infinite(bool(sc.obstacles), sc.sensing == "laser")
    bad = oracle.nonfinite_csv(csv_text, allowed)
    if bad:
        return verdict("nonfinite", f"trajectory.csv: {bad}")
    lies = oracle.integrity_violations(
        sc.obstacles,
        oracle.csv_positions(csv_text),
        metrics,
        sc.navigation.radius_m,
        tolerance_m=1e-9,
        relative=CSV_RELATIVE,
    )
    if lies:
        return verdict("integrity", lies[0], status=metrics.get("status"))
    return verdict("accepted", f"flown: {metrics.get('status')}", status=metrics.get("status"))


def _load_printed(text: str, folder: Path, command: str) -> dict[str, Any]:
    """What ``show`` printed must load as it is (the complete scenario, defaults filled in)."""
    path = folder / "printed.toml"
    path.write_text(text)
    from quadfield.errors import InputError
    from quadfield.scenario.loader import load_scenario

    try:
        load_scenario(str(path))
    except InputError as exc:
        return verdict("exit", f"what {command} printed does not load: {exc.message[:250]}")
    except Exception as exc:
        return verdict(
            "traceback", f"what {command} printed: {type(exc).__name__}: {str(exc)[:200]}"
        )
    return verdict("accepted", f"exit 0, {len(text)} characters of TOML that load back")


def _fly_printed_world(text: str, folder: Path) -> dict[str, Any]:
    """What ``world`` printed must load, and is flown for 2 s at k_a = 10 (obstacle integrity)."""
    path = folder / "printed.toml"
    path.write_text(text)
    from quadfield.scenario.loader import load_scenario

    try:
        sc = load_scenario(
            str(path), ["duration_s=2", "dt_s=0.01", "output_dt_s=0.01", "gains.k_a=10"]
        )
    except Exception as exc:
        return verdict(
            "traceback", f"what world printed does not load: {type(exc).__name__}: {str(exc)[:200]}"
        )
    try:
        return fly(sc)
    except Exception as exc:
        return _refusal(exc, ())


def run_cli_case(case: hostile.Case, folder: Path, timeout_s: float) -> dict[str, Any]:
    """Run a ``cli`` case in-process when possible, else as a subprocess; judge it."""
    argv = _subst(case.args["argv"], str(folder))
    if not case.subprocess and in_process_cli():
        code, out, err = run_cli_inprocess(argv)
        how = "in-process"
    elif any(len(a.encode("utf-8", "surrogatepass")) >= ARGUMENT_MAX for a in argv):
        return verdict(
            "skipped", "an argument past the system's limit for a process", how="subprocess"
        )
    else:
        done = run_cli_subprocess(argv, timeout_s)
        if done is None:
            return verdict(
                "hang",
                f"quadfield {' '.join(a[:60] for a in argv[:8])} ran past {timeout_s:.0f} s",
                how="subprocess",
            )
        code, out, err = done
        how = "subprocess"
    found = judge_cli(case, argv, code, out, err, folder)
    found["how"] = how
    return found


# --- running a case ------------------------------------------------------------------------------


def run_case(case: hostile.Case, timeout_s: float = 60.0) -> dict[str, Any]:
    """Run ``case`` here (the worker's side): a fresh temporary folder, the files, the route."""
    folder = Path(tempfile.mkdtemp(prefix="qf-fuzz-"))
    try:
        write_files(case, folder)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            found = (
                run_cli_case(case, folder, timeout_s)
                if case.route == "cli"
                else run_api(case, folder)
            )
        if caught and case.route == "api":
            found["warnings"] = sorted(
                {f"{w.category.__name__}: {w.message}"[:120] for w in caught}
            )[:3]
        found["expect"] = case.expect
        if case.expect and case.expect.startswith("not:"):
            word = case.expect[len("not:") :].strip()
            if found["outcome"] == "refused" and word in found["detail"]:
                found["unexpected"] = f"refused saying {word!r}: {found['detail'][:200]}"
        elif case.expect and found["outcome"] in ("accepted", "refused"):
            wanted = {"accept": "accepted", "refuse": "refused"}[case.expect]
            if found["outcome"] != wanted:
                found["unexpected"] = (
                    f"expected {wanted}, got {found['outcome']}: {found['detail'][:200]}"
                )
        return found
    except Exception as exc:
        return verdict("harness", f"fuzz driver: {type(exc).__name__}: {exc}")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _serve(conn: Any) -> None:
    """The worker's loop: receive (case, timeout), send the verdict."""
    _limit_memory()
    os.environ.setdefault("MPLBACKEND", "Agg")
    while True:
        try:
            item = conn.recv_bytes()
        except EOFError:
            return
        if item == b"":
            return
        case, timeout_s = pickle.loads(item)
        conn.send(run_case(case, timeout_s))


class Worker:
    """A process that runs cases one at a time, replaced when one hangs or kills it."""

    def __init__(self, timeout_s: float = 60.0) -> None:
        self.timeout_s = timeout_s
        self._context = multiprocessing.get_context("spawn")
        self._start()

    def _start(self) -> None:
        self._conn, child = self._context.Pipe()
        # not a daemon: the commands it runs start figure workers of their own; it ends when the
        # pipe closes (its parent gone) or on close()
        self._proc = self._context.Process(target=_serve, args=(child,), daemon=False)
        self._proc.start()
        child.close()

    def _restart(self) -> None:
        self._proc.kill()
        self._proc.join(5)
        self._conn.close()
        self._start()

    def run(self, case: hostile.Case, timeout_s: float | None = None) -> dict[str, Any]:
        """The verdict on ``case``; ``hang`` when it ran past the time limit (s), ``traceback``
        when it killed the worker (memory, a signal)."""
        limit = timeout_s or self.timeout_s
        depth = sys.getrecursionlimit()
        sys.setrecursionlimit(max(depth, 50_000))  # values nested thousands deep pickle too
        try:
            payload = pickle.dumps((case, limit))
        finally:
            sys.setrecursionlimit(depth)
        try:
            self._conn.send_bytes(payload)
        except (BrokenPipeError, OSError):
            self._restart()
            self._conn.send_bytes(payload)
        if self._conn.poll(limit + 15.0):
            try:
                return self._conn.recv()
            except EOFError:
                pass
            code = self._proc.exitcode
            self._restart()
            return verdict(
                "traceback",
                f"the worker died (exit code {code}, a memory limit of {MEMORY_LIMIT_BYTES >> 30} GiB)",
            )
        self._restart()
        return verdict("hang", f"ran past {limit:.0f} s")

    def warm(self) -> dict[str, Any]:
        """Fly the base scenario once (loads or compiles the loop)."""
        text = hostile.toml_document(hostile.BASE_SCENARIO)
        return self.run(hostile.scenario_case("warm-up", text=text), 600.0)

    def close(self) -> None:
        """Stop the worker."""
        with contextlib.suppress(Exception):
            self._conn.send_bytes(b"")
        self._proc.join(5)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(5)
