"""The ``quadfield`` command line: a thin layer over the library API.

Bad input (a scenario, a key, a value) prints one line naming the file, the key and the
problem, and exits with code 2; no traceback.
"""

from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, NoReturn

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from quadfield.errors import InputError

if TYPE_CHECKING:
    from quadfield.viz.background import FigureWorker

app = typer.Typer(
    name="quadfield",
    help="Quadrotor navigation: feedback linearization and artificial potential fields.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


def _fail(exc: InputError) -> NoReturn:
    """Print the one-line message verbatim (no markup, no emoji) and exit with code 2."""
    err_console.print(Text.assemble(("error:", "bold red"), " ", exc.message), soft_wrap=True)
    raise typer.Exit(code=2)


def _say(text: str) -> None:
    console.print(Text(text), soft_wrap=True)


def _print_version(value: bool) -> None:
    """``--version``: print ``quadfield <version>`` from the package metadata and exit 0."""
    if not value:
        return
    import quadfield

    _say(f"quadfield {quadfield.__version__}")
    raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Quadrotor navigation: feedback linearization and artificial potential fields."""


def _check_out(out: Path, force: bool, writes: str) -> None:
    """Refuse, before any work and without creating anything, an output folder that cannot
    be one, that cannot be written, or that holds files already (unless ``force``: then the
    files the command writes are replaced and the others left). ``writes`` says what the
    command writes, for the message."""
    if out.is_symlink() and not out.exists():
        raise InputError("--out", None, f"'{out}' is a symbolic link to nothing")
    if out.exists() and not out.is_dir():
        raise InputError("--out", None, f"'{out}' exists and is not a folder")
    if not out.is_dir():
        return
    try:
        with os.scandir(out) as entries:
            taken = next(entries, None) is not None
    except OSError as exc:
        raise InputError("--out", None, f"cannot read '{out}': {exc.strerror}") from None
    if taken and not force:
        raise InputError(
            "--out",
            None,
            f"'{out}' exists and is not empty: choose another folder, or give --force to "
            f"replace {writes} there (other files are left)",
        )
    probe = out / f".quadfield-write-test-{os.getpid()}"
    try:  # a real write: permissions, a read-only file system, a folder one cannot enter
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        probe.unlink()
    except OSError as exc:
        raise InputError("--out", None, f"cannot write into '{out}': {exc.strerror}") from None


def _make_out(out: Path) -> None:
    """Create the output folder (and its parents); one-line InputError when it cannot be."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", None, f"cannot create '{out}': {exc.strerror}") from None


SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        help="Override a scenario key: --set gains.k_a=5 (dotted for tables, TOML values).",
        metavar="KEY=VALUE",
    ),
]


@app.command()
def run(
    scenario: Annotated[
        str, typer.Argument(help="A built-in name (see `scenarios`) or a TOML file.")
    ],
    plant: Annotated[
        str,
        typer.Option(help="model: eq. (4) + FL; chain: ideal integrators.", metavar="model|chain"),
    ] = "model",
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/run"),
    set_: SetOption = None,
    figures: Annotated[bool, typer.Option(help="Write the PNG figures.")] = True,
    view_3d: Annotated[
        bool, typer.Option("--3d", help="Also draw view_3d.png: path and obstacles in 3D.")
    ] = False,
    force: Annotated[
        bool,
        typer.Option(
            "--force", help="Write into a non-empty --out, replacing the files run writes."
        ),
    ] = False,
) -> None:
    """Run one scenario: writes metrics.json, trajectory.csv and figures into --out."""
    try:
        if view_3d and not figures:
            raise InputError("--3d", None, "draws a figure: give --3d or --no-figures, not both")
        _check_out(out, force, "metrics.json, trajectory.csv and the figures")
    except InputError as exc:
        _fail(exc)
    from quadfield.viz.background import FigureWorker

    # First thing: the worker imports matplotlib while this process imports the compiler.
    worker = FigureWorker() if figures else None
    try:
        _run(scenario, plant, out, set_ or [], worker, view_3d)
    finally:  # never leave a worker behind, however the command ends (Ctrl-C included)
        if worker:
            worker.close()


def _run(
    scenario: str,
    plant: str,
    out: Path,
    sets: list[str],
    worker: FigureWorker | None,
    view_3d: bool,
) -> None:
    from quadfield.scenario.loader import load_scenario
    from quadfield.sim.compile import as_plant
    from quadfield.sim.simulation import simulate
    from quadfield.viz.background import FigureError

    try:
        as_plant(plant, "--plant", None)
        sc = load_scenario(scenario, sets)
        _make_out(out)
    except InputError as exc:
        _fail(exc)
    result = simulate(sc, plant)
    if worker:
        worker.start_drawing(result, out, view_3d=view_3d)
    written = [result.write_metrics(out / "metrics.json"), result.to_csv(out / "trajectory.csv")]
    if worker:
        try:
            written += worker.finish()
        except FigureError as exc:  # the CSV and JSON are written already
            for path in written:
                _say(f"wrote {path}")
            err_console.print(Text.assemble(("error:", "bold red"), f" {exc}"), soft_wrap=True)
            raise typer.Exit(code=1) from None
    _print_metrics(result.metrics, f"{sc.name} ({plant})")
    for path in written:
        _say(f"wrote {path}")
    warning = _status_warning(result.metrics)
    if warning is not None:
        err_console.print(Text.assemble(("warning:", "yellow"), f" {warning}"), soft_wrap=True)


def _status_warning(metrics: dict) -> str | None:
    """What ``run`` says after ``warning:`` when a run's ``status`` is not "completed": the
    status, what decided it (``status_reason``, with its time in s) and, when the run stopped
    before its duration, what stopped it (``stopped_by``); None for a completed run."""
    status = metrics["status"]
    if status == "completed":
        return None
    reason, stopped_by = metrics.get("status_reason"), metrics.get("stopped_by")
    parts = [f"{status}: {reason}" if reason else str(status)]
    if stopped_by is None:
        parts.append("the outputs were written")
    else:
        parts.append(
            "the run stopped early there"
            if stopped_by == reason
            else f"the run stopped early: {stopped_by}"
        )
        parts.append("outputs up to then were written")
    return "; ".join(parts)


def _print_metrics(metrics: dict, title: str) -> None:
    table = Table(title=Text(title), show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in metrics.items():
        text = "—" if value is None else f"{value:.6g}" if isinstance(value, float) else str(value)
        table.add_row(key, Text(text))
    console.print(table)


@app.command()
def paper(
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/paper"),
    force: Annotated[
        bool,
        typer.Option(
            "--force", help="Write into a non-empty --out, replacing the files paper writes."
        ),
    ] = False,
) -> None:
    """Reproduce the report's MATLAB part: Sim 1–3 on both plants, the k_a study, figures, report.md."""
    try:
        _check_out(out, force, "the figures, metrics.json and report.md")
        _make_out(out)
    except InputError as exc:
        _fail(exc)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from quadfield import paper as reproduction

    plan = reproduction.planned_runs()
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    ) as progress:
        task = progress.add_task("simulating", total=len(plan) + 1)
        runs = reproduction.run_all(
            lambda label: progress.update(task, advance=1, description=label)
        )
        progress.update(task, description="figures and report")
        paths = reproduction.write_outputs(runs, out)
        progress.update(task, advance=1, description="done")
    _say(f"wrote {len(paths)} files into {out}/ (see {out / 'report.md'})")


@app.command()
def scenarios() -> None:
    """List the built-in scenarios."""
    from quadfield.scenario.loader import builtin_names, load_scenario

    table = Table(show_header=True, header_style="bold")
    table.add_column("name")
    table.add_column("description")
    for name in builtin_names():
        table.add_row(name, Text(load_scenario(name).description))
    console.print(table)


@app.command()
def show(
    scenario: Annotated[str, typer.Argument(help="A built-in name or a TOML file.")],
    set_: SetOption = None,
) -> None:
    """Print a scenario as complete TOML (every default filled in) that `run` accepts."""
    from quadfield.scenario.loader import load_scenario, scenario_to_toml

    try:
        sc = load_scenario(scenario, set_ or [])
    except InputError as exc:
        _fail(exc)
    sys.stdout.write(scenario_to_toml(sc))


@app.command()
def world(
    name: Annotated[
        str | None,
        typer.Argument(help="A generator (omit to list them) or a RotorPy JSON world file."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the generator.")] = 0,
    param: Annotated[
        list[str] | None,
        typer.Option(
            "--param",
            help="A generator parameter: --param density_per_m2=0.2 (see --describe).",
            metavar="KEY=VALUE",
        ),
    ] = None,
    start: Annotated[str | None, typer.Option(help="Start position '\\[x, y, z]' (m).")] = None,
    goal: Annotated[str | None, typer.Option(help="Goal position '\\[x, y, z]' (m).")] = None,
    duration: Annotated[float, typer.Option(help="duration_s of the scenario (s).")] = 60.0,
    describe: Annotated[
        bool,
        typer.Option(
            "--describe",
            help="Print the generator's parameters (default, unit, meaning) instead of a world; "
            "without NAME, every generator's.",
        ),
    ] = False,
) -> None:
    """Print a generated world (or an imported RotorPy world) as a scenario TOML that `run` accepts.

    Without NAME, lists the generators; NAME --describe shows one's parameters and defaults.
    """
    from quadfield.world import generators

    if describe:
        try:
            if name is not None and name.endswith(".json"):
                raise InputError(
                    "--describe", None, "takes a generator name, not a RotorPy world file"
                )
            names = sorted(generators.GENERATORS) if name is None else [name]
            texts = [generators.describe_generator(key) for key in names]
        except InputError as exc:
            _fail(exc)
        sys.stdout.write("\n".join(texts))
        return
    if name is None:
        width = max(len(key) for key in generators.GENERATORS)
        for key in sorted(generators.GENERATORS):
            _say(f"{key:<{width}}  {generators.summary(key)}")
        _say("")
        _say("Parameters, defaults and units of one: quadfield world NAME --describe")
        return
    _world(name, seed, param or [], start, goal, duration)


def _world(
    name: str, seed: int, params: list[str], start: str | None, goal: str | None, duration: float
) -> None:
    from quadfield.scenario import toml_writer
    from quadfield.scenario.loader import parse_value, scenario_from_dict
    from quadfield.world import generators

    try:
        overrides = {}
        for item in params:
            key, sep, text = item.partition("=")
            if not sep or not key.strip():
                raise InputError("--param", None, f"'{item}' is not key=value")
            overrides[key.strip()] = parse_value(text.strip())
        if name.endswith(".json"):
            data = _rotorpy_scenario(Path(name), start, goal, duration)
        else:
            data = generators.world_to_scenario_dict(
                generators.generate(name, seed, **overrides), duration_s=duration
            )
            for key, given in (("start", start), ("goal", goal)):
                if given is not None:
                    data[key]["position_m"] = _vector(given, f"--{key}")
        text = toml_writer.dumps(data)
        scenario_from_dict(tomllib.loads(text), f"world '{name}'")  # what is printed must load
    except InputError as exc:
        _fail(exc)
    except ValueError as exc:
        _fail(InputError(f"world '{name}'", None, str(exc)))
    sys.stdout.write(text)


def _vector(text: str, where: str) -> list[float]:
    from quadfield.scenario.loader import parse_value

    value = parse_value(text)
    if not (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(v, int | float) for v in value)
    ):
        raise InputError(where, None, f"'{text}' is not a position [x, y, z] in m")
    return [float(v) for v in value]


def _rotorpy_scenario(path: Path, start: str | None, goal: str | None, duration: float) -> dict:
    from quadfield.world.rotorpy import load_rotorpy_world

    if start is None or goal is None:
        raise InputError(
            str(path), None, "a RotorPy world has no start or goal: give --start and --goal"
        )
    return {
        "name": path.stem,
        "description": f"RotorPy world {path.name}",
        "duration_s": duration,
        "start": {"position_m": _vector(start, "--start")},
        "goal": {"position_m": _vector(goal, "--goal")},
        "obstacles": load_rotorpy_world(path),
    }


def main() -> None:
    """Entry point of the ``quadfield`` command.

    Every output is written (atomically) and every worker joined before a command returns,
    so the process then leaves at once: tearing down the compiler and plotting modules would
    add about a fifth of a second to each command, for nothing."""
    try:
        app()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, int | None):
            print(exc.code, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
