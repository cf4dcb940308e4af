"""The ``quadfield`` command line: a thin layer over the library API.

Exit codes: 0 done; 1 the outputs (or standard output) could not be written, or a figure
failed; 2 bad input (a scenario, a key, a value, an option, a busy or unfit ``--out``); 130
interrupted (Ctrl-C). Every failure prints one line on standard error, never a traceback.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import sys
import tomllib
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from quadfield.errors import InputError, printable

if TYPE_CHECKING:
    from quadfield.io.outputs import OutputFolder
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
    """Print ``text`` on standard output as it is (control characters shown as escapes)."""
    console.print(Text(printable(text)), soft_wrap=True)


def _complain(label: str, text: str, style: str = "bold red") -> None:
    """One line on standard error: ``label`` then ``text`` (control characters escaped)."""
    err_console.print(
        Text.assemble((label, style), " ", " ".join(printable(t) for t in text.splitlines())),
        soft_wrap=True,
    )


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


SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        help="Override a scenario key: --set gains.k_a=5 (dotted for tables, TOML values).",
        metavar="KEY=VALUE",
    ),
]


ForceOption = Annotated[
    bool,
    typer.Option(
        "--force",
        help="Replace a previous command's outputs in --out (other files there are kept).",
    ),
]


@contextlib.contextmanager
def _output_unit(out: Path, force: bool, writes: str, command: str) -> Iterator[OutputFolder]:
    """The folder ``out`` as one unit for the block (``io.outputs.OutputFolder``; ``writes``
    says what the command writes, ``command`` names it): bad input is one line, exit 2; a
    failure writing the outputs one line, exit 1, the folder keeping its previous outputs."""
    from quadfield.io.outputs import OutputFolder

    try:
        with OutputFolder(out, force=force, writes=writes, command=command) as unit:
            yield unit
    except InputError as exc:
        _fail(exc)
    except OSError as exc:
        _complain("error:", _write_failure(exc, out))
        raise typer.Exit(code=1) from None


@app.command()
def run(
    scenario: Annotated[
        str, typer.Argument(help="A built-in name (see `scenarios`) or a TOML file.")
    ],
    plant: Annotated[
        str | None,
        typer.Option(
            help="model: eq. (4) + FL; chain: ideal integrators; mujoco: the MuJoCo engine "
            "[default: the scenario's plant, model unless it names another].",
            metavar="model|chain|mujoco",
            show_default=False,
        ),
    ] = None,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/run"),
    set_: SetOption = None,
    figures: Annotated[bool, typer.Option(help="Write the PNG figures.")] = True,
    view_3d: Annotated[
        bool, typer.Option("--3d", help="Also draw view_3d.png: path and obstacles in 3D.")
    ] = False,
    force: ForceOption = False,
    bag: Annotated[
        Path | None,
        typer.Option(
            help="Also write the run as a ROS 2 bag (MCAP; an existing FILE only with --force).",
            metavar="FILE.mcap",
        ),
    ] = None,
) -> None:
    """Run one scenario: writes metrics.json, trajectory.csv, scenario.toml, the figures and
    manifest.json into --out, as one unit (the folder holds this run whole, or the previous
    one whole); --bag also writes a ROS 2 bag of the run."""
    from quadfield.sim.compile import as_plant

    try:
        if view_3d and not figures:
            raise InputError("--3d", None, "draws a figure: give --3d or --no-figures, not both")
        if plant is not None:
            as_plant(plant, "--plant", None)
        if bag is not None:
            from quadfield.io.bag import check_target

            check_target(bag, force, "--bag")  # before the flight
    except InputError as exc:
        _fail(exc)
    from quadfield.viz.background import FigureWorker

    # First thing: the worker imports matplotlib while this process imports the compiler.
    worker = FigureWorker() if figures else None
    try:
        _run(scenario, plant, out, set_ or [], worker, view_3d, force, bag)
    finally:  # never leave a worker behind, however the command ends (Ctrl-C included)
        if worker:
            worker.close()


RUN_WRITES = "metrics.json, trajectory.csv, scenario.toml and the figures"


def _run(
    scenario: str,
    plant: str | None,
    out: Path,
    sets: list[str],
    worker: FigureWorker | None,
    view_3d: bool,
    force: bool,
    bag: Path | None = None,
) -> None:
    from quadfield.scenario.loader import load_scenario

    with _output_unit(out, force, RUN_WRITES, "run") as unit:
        sc = load_scenario(scenario, sets)
        plant = plant or sc.plant
        result, names, interrupted, figure_error = _fly_and_write(sc, plant, unit, worker, view_3d)
    paths = [out / name for name in names]
    if bag is not None:
        paths.append(_write_run_bag(result, bag, force, out))
        if interrupted:
            _say(f"wrote {bag}")
    if interrupted:
        _complain(
            "interrupted:",
            f"at t = {result.metrics['end_time_s']:.3f} s of {sc.duration_s:g} s; "
            f"{', '.join(names)} up to then written into {out}",
            "yellow",
        )
        raise typer.Exit(code=130)
    if figure_error is not None:
        for path in paths:
            _say(f"wrote {path}")
        _complain("error:", figure_error)
        raise typer.Exit(code=1)
    _print_metrics(result.metrics, f"{sc.name} ({plant})")
    for path in paths:
        _say(f"wrote {path}")
    warning = _status_warning(result.metrics)
    if warning is not None:
        _complain("warning:", warning, "yellow")


def _fly_and_write(
    sc: Any, plant: str, unit: Any, worker: FigureWorker | None, view_3d: bool
) -> tuple[Any, list[str], bool, str | None]:
    """Simulate ``sc`` and write its outputs into the staging folder ``unit.path``, then
    commit them. Returns (result, the names written, interrupted?, the figure error or
    None). Ctrl-C during the run keeps what was computed (status ``interrupted``); before
    the first step, or before anything was written, nothing replaces the previous outputs."""
    from quadfield.io.outputs import MANIFEST
    from quadfield.scenario.loader import scenario_to_toml
    from quadfield.sim.result import atomic_write
    from quadfield.sim.simulation import RunInterrupted, simulate
    from quadfield.viz.background import FigureError

    interrupted, figure_error = False, None
    try:
        result = _simulate_with_progress(sc, plant, simulate)
    except RunInterrupted as exc:
        if not exc.result.rows.shape[0]:
            raise KeyboardInterrupt from None
        interrupted, result = True, exc.result
    written: list[Path] = []
    try:
        if worker and not interrupted:
            worker.start_drawing(result, unit.path, view_3d=view_3d)
        written.append(result.write_metrics(unit.path / "metrics.json"))
        written.append(result.to_csv(unit.path / "trajectory.csv"))
        text = scenario_to_toml(sc)  # what was flown, --set included: `run` takes it back
        written.append(atomic_write(unit.path / "scenario.toml", lambda f: f.write(text)))
        if worker and not interrupted:
            try:
                written += worker.finish()
            except FigureError as exc:  # the CSV and JSON are written: keep them
                figure_error = str(exc)
    except KeyboardInterrupt:  # while writing: keep what is whole (the run is)
        if len(written) < 2:
            raise
        interrupted = True
    unit.commit({"scenario": sc.name, "plant": str(plant), "status": result.metrics["status"]})
    names = [path.name for path in written] + [MANIFEST]
    return result, names, interrupted, figure_error


def _write_run_bag(result: Any, bag: Path, force: bool, out: Path) -> Path:
    """Write ``result`` as the ROS 2 bag ``bag`` (``io.bag.write_bag``; ``force`` replaces
    an existing file) and return its path. Bad input: one line, exit 2; a failed write one
    line, exit 1; Ctrl-C one line, exit 130: no bag, ``out`` keeps the run."""
    from quadfield.io.bag import write_bag

    try:
        write_bag(result, bag, overwrite=force, where="--bag")
    except InputError as exc:
        _fail(exc)
    except KeyboardInterrupt:
        _complain("interrupted:", f"the bag was not written; {out} holds the run", "yellow")
        raise typer.Exit(code=130) from None
    except OSError as exc:
        _complain("error:", f"cannot write the bag '{bag}': {exc.strerror or exc}")
        raise typer.Exit(code=1) from None
    return bag


def _simulate_with_progress(sc: Any, plant: str, simulate: Any) -> Any:
    """``simulate(sc, plant)`` with a progress bar on a terminal (simulated time over the
    duration, s); none when standard error is not a terminal."""
    if not err_console.is_terminal:
        return simulate(sc, plant)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("[bold]flying"),
        BarColumn(),
        TextColumn("{task.completed:.1f} / {task.total:g} s"),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task("flying", total=sc.duration_s)
        return simulate(sc, plant, lambda t: bar.update(task, completed=t))


def _write_failure(exc: OSError, out: Path) -> str:
    """One line for outputs that could not be written (the folder keeps the previous ones)."""
    reason = exc.strerror or str(exc)
    return f"cannot write the outputs into '{out}': {reason}; it holds its previous outputs"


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
    table = Table(title=Text(printable(title)), show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in metrics.items():
        text = "—" if value is None else f"{value:.6g}" if isinstance(value, float) else str(value)
        table.add_row(key, Text(printable(text)))
    console.print(table)


@app.command()
def paper(
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/paper"),
    force: ForceOption = False,
    video: Annotated[
        bool, typer.Option(help="Render one video per Gazebo run (about 30 s each here).")
    ] = True,
) -> None:
    """Reproduce the report: its MATLAB half (Sim 1–3 on the model and chain plants, the k_a
    study) and its Gazebo half on MuJoCo (Sim 1–3 with the authors' set-up, fig. 5's yaw-rate
    noise, a video of each), figures, metrics.json and report.md."""
    if video:
        _check_renderer()
    writes = "the figures, videos, metrics.json and report.md"
    with _output_unit(out, force, writes, "paper") as unit:
        paths = _reproduce(unit.path, video)
        unit.commit()
    _say(
        f"wrote {len(paths) + 1} files into {out}/, manifest.json included (see {out / 'report.md'})"
    )


def _check_renderer() -> None:
    """Before any work: an offscreen OpenGL for the videos, or one line and exit 1."""
    from quadfield.viz.video import RenderBackendError, gl_backend

    try:
        gl_backend()
    except RenderBackendError as exc:
        _complain("error:", f"{exc} (or give --no-video)")
        raise typer.Exit(code=1) from None


def _reproduce(folder: Path, videos: bool = False) -> list[Path]:
    """Fly the report's runs with a progress bar; write the outputs (and the Gazebo runs'
    videos when ``videos``) into ``folder``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from quadfield import paper as reproduction
    from quadfield import paper_gazebo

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
        frames = None
        if videos:
            total = paper_gazebo.video_frames(runs.gazebo)
            frames = progress.add_task("videos", total=total)
        paths = reproduction.write_outputs(
            runs,
            folder,
            videos=videos,
            progress=(lambda done, n: progress.advance(frames)) if frames is not None else None,
        )
        progress.update(task, advance=1, description="done")
    return paths


COMPARED = ("position_m", "x", "y", "z", "phi", "theta", "psi", "vx", "vy", "vz", "p", "q",
            "r", "U1", "rho")  # fmt: skip
"""The signals ``compare`` prints (every one is in comparison.json)."""


@app.command()
def compare(
    scenario: Annotated[str, typer.Argument(help="A built-in name or a TOML file.")],
    plants: Annotated[
        str, typer.Option(help="Plants to fly, comma-separated; the first is the reference.")
    ] = "model,chain,mujoco",
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/compare"),
    set_: SetOption = None,
    force: ForceOption = False,
) -> None:
    """Fly one scenario on several plants: overlays (xy.png, xz_yz.png, outputs.png),
    metrics.json per plant, comparison.json, and each signal's largest deviation printed."""
    from quadfield.analysis.paths import deviation
    from quadfield.scenario.loader import load_scenario
    from quadfield.sim.compile import as_plant
    from quadfield.sim.result import atomic_write, json_safe
    from quadfield.sim.simulation import simulate

    try:
        names = [name.strip() for name in plants.split(",") if name.strip()]
        chosen = [as_plant(name, "--plants", None).value for name in names]
        if len(chosen) < 2 or len(set(chosen)) != len(chosen):
            raise InputError("--plants", None, f"'{plants}': give two plants or more, each once")
    except InputError as exc:
        _fail(exc)
    writes = "the overlays, metrics.json and comparison.json"
    with _output_unit(out, force, writes, "compare") as unit:
        sc = load_scenario(scenario, set_ or [])
        results = [simulate(sc, plant) for plant in chosen]
        table = {
            plant: deviation(results[0], r)
            for plant, r in zip(chosen[1:], results[1:], strict=True)
        }
        metrics = {r.plant: r.metrics for r in results}
        for name, data in (("metrics.json", metrics), ("comparison.json", table)):
            text = json.dumps(json_safe({"reference": chosen[0], name[:-5]: data}), indent=2)
            atomic_write(unit.path / name, lambda f, text=text: f.write(text + "\n"))
        _compare_figures(results, unit.path)
        unit.commit({"scenario": sc.name, "plants": chosen})
    grid = Table(title=Text(printable(f"{sc.name}: largest deviation from {chosen[0]}")))
    grid.add_column("signal")
    for plant in chosen[1:]:
        grid.add_column(plant, justify="right")
    for signal in COMPARED:
        grid.add_row(signal, *(f"{table[plant][signal]:.3g}" for plant in chosen[1:]))
    console.print(grid)
    for r in results:
        if r.metrics["status"] != "completed":
            _complain("warning:", f"{r.plant}: {_status_warning(r.metrics)}", "yellow")
    _say(f"wrote the overlays, metrics.json and comparison.json into {out}")


def _compare_figures(results: list, folder: Path) -> None:
    """The overlays of ``results`` (one Result per plant) into ``folder``: xy, xz/yz, outputs."""
    from quadfield.viz.figures import plot_outputs, plot_xy, plot_xz_yz, save

    for name, plot in (
        ("xy.png", plot_xy),
        ("xz_yz.png", plot_xz_yz),
        ("outputs.png", plot_outputs),
    ):
        save(plot(results), folder / name)


ROBUSTNESS_WRITES = "robustness.csv, robustness.json and robustness.png"


@app.command()
def robustness(
    scenario: Annotated[str, typer.Argument(help="A built-in name or a TOML file.")],
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/robustness"),
    set_: SetOption = None,
    plant: Annotated[
        str | None,
        typer.Option(
            help="model: eq. (4) + FL; mujoco: the MuJoCo engine [default: the scenario's].",
            metavar="model|mujoco",
            show_default=False,
        ),
    ] = None,
    force: ForceOption = False,
    quick: Annotated[bool, typer.Option(help="Three values per family instead of five.")] = False,
) -> None:
    """Vary one disturbance at a time around a scenario (model mass and inertia errors, wind,
    state noise, input delay; design §17): robustness.csv, robustness.json (one row per run)
    and robustness.png in --out, the rows printed as a table. Ctrl-C keeps the rows done."""
    from quadfield.analysis import robustness as R
    from quadfield.scenario.loader import load_scenario
    from quadfield.sim.compile import as_plant

    try:
        if plant is not None and as_plant(plant, "--plant", None).value == "chain":
            raise InputError("--plant", None, "the chain plant has no physics to disturb")
    except InputError as exc:
        _fail(exc)
    interrupted = False
    with _output_unit(out, force, ROBUSTNESS_WRITES, "robustness") as unit:
        sc = load_scenario(scenario, set_ or [])
        total = len(R.study_plan(sc, quick, plant))  # every variant checked before any run
        write = _robustness_writer(unit.path, sc.name, R)
        try:
            rows = _study_with_progress(sc, plant, quick, total, write, R)
        except R.StudyInterrupted as exc:
            if not exc.rows:
                raise KeyboardInterrupt from None
            interrupted, rows = True, exc.rows
        write(rows, final=True)
        unit.commit({"scenario": sc.name, "plant": str(plant or sc.plant), "runs": len(rows)})
    _print_robustness(rows, f"{sc.name}: robustness ({plant or sc.plant})", R)
    if interrupted:
        _complain(
            "interrupted:",
            f"after {len(rows)} of {total} runs; their rows written into {out}",
            "yellow",
        )
        raise typer.Exit(code=130)
    _say(f"wrote {ROBUSTNESS_WRITES} into {out}")


def _robustness_writer(folder: Path, name: str, R: Any) -> Any:
    """``write(rows, final=False)``: robustness.csv (and, ``final``, robustness.json and
    robustness.png) of ``rows`` into ``folder``, each file atomically."""
    from quadfield.sim.result import atomic_write, json_safe

    def write(rows: list[dict], final: bool = False) -> None:
        text = R.csv_text(rows)
        atomic_write(folder / "robustness.csv", lambda f: f.write(text))
        if not final:
            return
        data = json.dumps(json_safe({"scenario": name, "rows": rows}), indent=2) + "\n"
        atomic_write(folder / "robustness.json", lambda f: f.write(data))
        from quadfield.viz.figures import save

        save(R.plot_robustness(rows, printable(f"{name}: one disturbance at a time")),
             folder / "robustness.png")  # fmt: skip

    return write


def _study_with_progress(
    sc: Any, plant: str | None, quick: bool, total: int, write: Any, R: Any
) -> list[dict]:
    """``R.robustness_study`` with robustness.csv rewritten after every run and a progress
    bar over the runs on a terminal (none when standard error is not a terminal)."""
    done: list[dict] = []

    def after(count: int, n: int, row: dict) -> None:
        done.append(row)
        write(done)

    if not err_console.is_terminal:
        return R.robustness_study(sc, plant=plant, quick=quick, progress=after)
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    with Progress(
        TextColumn("[bold]robustness"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task("", total=total)

        def shown(count: int, n: int, row: dict) -> None:
            after(count, n, row)
            label = printable(f"{row['family']} {R.shown_value(row)}")
            bar.update(task, completed=count, description=label)

        return R.robustness_study(sc, plant=plant, quick=quick, progress=shown)


def _print_robustness(rows: list[dict], title: str, R: Any) -> None:
    """The study's rows as a table: error is the final position error, clear the least
    clearance (m), ok whether it reached the goal, sat the saturated fraction of the steps,
    excess the largest demand beyond the limits (N), wall the run's wall time (s)."""

    def cell(value: Any, digits: str = ".4g") -> str:
        return "—" if value is None else format(value, digits)

    grid = Table(
        title=Text(printable(title)),
        header_style="bold",
        caption="error: final position error (m); clear: least clearance (m); ok: reached the "
        "goal; sat: saturated share of the steps; excess: largest demand beyond the limits "
        "(N); wall: run time (s)",
    )
    for name in ("family", "value", "error", "clear", "status", "ok", "sat", "excess", "wall"):
        left = name in ("family", "status")
        grid.add_column(name, justify="left" if left else "right", no_wrap=left)
    for r in rows:
        grid.add_row(
            r["family"],
            R.shown_value(r),
            cell(r["final_position_error_m"]),
            cell(r["min_clearance_m"]),
            Text(printable(r["status"])),
            "yes" if r["success"] else "no",
            cell(r["saturated_fraction"], ".2g"),
            cell(r["max_infeasible_demand_N"], ".3g"),
            f"{r['wall_s']:.2f}",
        )
    console.print(grid)
    drag = next((r["overrides"].get("disturbances.drag_m2") for r in rows if r["family"] == "wind"
                 and "disturbances.drag_m2" in r["overrides"]), None)  # fmt: skip
    if drag is not None:
        _say(
            f"wind: the vehicle has no drag; the wind acts through the estimate "
            f"disturbances.drag_m2 = {drag[0]:.4g} m^2 per axis (C_d = 1 on (2 l)^2 / 2), "
            f"unknown to the controller"
        )


@app.command()
def video(
    source: Annotated[
        str,
        typer.Argument(
            help="A built-in scenario, a TOML file, or a folder written by `run`.",
            metavar="SCENARIO|RESULT_DIR",
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option(help="The video file, .mp4 or .gif (default: out/video/NAME.mp4)."),
    ] = None,
    camera: Annotated[
        str, typer.Option(help="follow: chase the vehicle; overview: fixed, the whole scene.")
    ] = "follow",
    speed: Annotated[
        float, typer.Option(help="Flight seconds per video second (2: twice real time).")
    ] = 1.0,
    plant: Annotated[
        str,
        typer.Option(help="The plant a scenario is flown on first.", metavar="model|chain|mujoco"),
    ] = "mujoco",
    set_: SetOption = None,
    fps: Annotated[float, typer.Option(help="Frames per second.")] = 30.0,
    width: Annotated[int, typer.Option(help="Frame width (pixels, even).")] = 1280,
    height: Annotated[int, typer.Option(help="Frame height (pixels, even).")] = 720,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing --out file.")] = False,
) -> None:
    """Render a flight in 3D into an MP4 or GIF (MuJoCo's renderer, offscreen): the vehicle,
    the obstacles, the path so far, the goal and the laser rays of the run's scans. A scenario
    is flown first (--plant); a folder of `run` is shown as it was flown (no laser rays)."""
    from quadfield.sim.compile import as_plant
    from quadfield.viz import video as renderer

    try:
        renderer.check_camera(camera)
        limits = (("--speed", speed, renderer.MAX_SPEED), ("--fps", fps, renderer.MAX_FPS))
        for name, value, most in limits:
            renderer.check_positive(value, name, most)
        renderer.check_side(width, "--width"), renderer.check_side(height, "--height")
        as_plant(plant, "--plant", None)
        if out is not None:
            _video_target(out, force)
        renderer.gl_backend()  # before MuJoCo is imported, and before a long flight
        result = _video_source(source, plant, set_ or [])
        target = _video_target(out or Path("out/video") / renderer.default_name(result), force)
        info = _render_with_progress(
            lambda progress: renderer.render_video(
                result, target, camera, speed, fps, width, height, progress
            )
        )
    except InputError as exc:
        _fail(exc)
    except renderer.RenderBackendError as exc:
        _complain("error:", str(exc))
        raise typer.Exit(code=1) from None
    except OSError as exc:
        _complain("error:", f"cannot write '{exc.filename or out}': {exc.strerror or exc}")
        raise typer.Exit(code=1) from None
    _say(
        f"wrote {info.path}: {info.frames} frames, {info.duration_s:.2f} s at {info.fps:g} fps, "
        f"{info.width}x{info.height}, camera {info.camera}, speed {info.speed:g}"
    )


def _video_target(out: Path, force: bool) -> Path:
    """``out`` when ``video`` may write it: a .mp4 or .gif file that is absent, or present
    and ``force`` given; else ``InputError``."""
    from quadfield.viz.video import check_target

    target = check_target(out)
    if os.path.lexists(target) and not force:
        raise InputError("--out", None, f"'{out}' exists: give --force to replace it")
    return target


def _video_source(source: str, plant: str, sets: list[str]) -> Any:
    """The Result ``video`` shows: a folder of ``run`` read back, or the scenario flown."""
    from quadfield.viz.video import check_scene, result_from_folder

    if Path(source).is_dir():
        if sets:
            raise InputError("--set", None, "changes a scenario: a run folder is shown as flown")
        return result_from_folder(source)
    looks_like_folder = source.endswith(os.sep) or (
        os.sep in source and not source.endswith(".toml")
    )
    if looks_like_folder and not os.path.lexists(source):
        raise InputError(f"run folder '{source}'", None, "no such folder")
    from quadfield.scenario.loader import load_scenario
    from quadfield.sim.simulation import RunInterrupted, simulate

    sc = load_scenario(source, sets)
    check_scene(sc)  # before the flight: a scene MuJoCo cannot build is refused at once
    try:
        return _simulate_with_progress(sc, plant, simulate)
    except RunInterrupted:
        raise KeyboardInterrupt from None


def _render_with_progress(render: Any) -> Any:
    """``render(progress)`` with a progress bar of the frames on a terminal (none when
    standard error is not one)."""
    if not err_console.is_terminal:
        return render(None)
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(
        TextColumn("[bold]rendering"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task("rendering", total=None)
        return render(lambda done, total: bar.update(task, completed=done, total=total))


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
def presets() -> None:
    """List the shipped vehicle presets: physical or not, mass, thrust/weight, source."""
    from quadfield.vehicles.derived import derived_figures, format_figure
    from quadfield.vehicles.params import load_preset, preset_names

    table = Table(show_header=True, header_style="bold")
    for column in ("name", "physical", "mass (kg)", "thrust/weight", "source"):
        table.add_column(column)
    for name in preset_names():
        preset = load_preset(name)
        figures = derived_figures(preset.params)
        table.add_row(
            name,
            "yes" if preset.physical else "no",
            f"{preset.params.mass_kg:g}",
            format_figure(figures.thrust_to_weight),
            Text(_short_source(preset.source)),
        )
    console.print(table)


def _short_source(source: str, limit: int = 60) -> str:
    """The first reference of a preset's ``source`` (up to its first ';'), cut to ``limit``."""
    head = printable(source.split(";")[0])
    return head if len(head) <= limit else head[: limit - 3] + "..."


@app.command()
def preset(
    name: Annotated[str, typer.Argument(help="A shipped preset name or a TOML file.")],
) -> None:
    """Print a vehicle preset: every parameter with its unit and whether it is guessed, then
    the figures derived from it (hover, thrust/weight, tilt, angular accelerations)."""
    from quadfield.vehicles.derived import UNITS as FIGURE_UNITS
    from quadfield.vehicles.derived import derived_figures, format_figure
    from quadfield.vehicles.params import UNITS, load_preset

    try:
        vehicle = load_preset(name)
    except InputError as exc:
        _fail(exc)
    kind = "physical" if vehicle.physical else "not physical (plausibility checks skipped)"
    _say(f"{vehicle.name}: {kind}")
    if vehicle.source:
        _say(f"source: {vehicle.source}")
    table = Table(title="parameters", show_header=True, header_style="bold")
    for column in ("parameter", "value", "unit", "guessed"):
        table.add_column(column)
    for field, value in vehicle.params._asdict().items():
        guessed = "guessed" if field in vehicle.guessed else ""
        table.add_row(field, f"{value:.7g}", UNITS[field], guessed)
    for field in ("max_torque_roll_pitch_N_m", "max_torque_yaw_N_m"):
        value = getattr(vehicle, field)
        if value is not None:
            table.add_row(field, f"{value:.7g}", "N m", "published")
    console.print(table)
    figures = Table(title="derived figures", show_header=True, header_style="bold")
    for column in ("figure", "value", "unit"):
        figures.add_column(column)
    for field, value in derived_figures(vehicle.params)._asdict().items():
        figures.add_row(field, format_figure(value), FIGURE_UNITS[field])
    console.print(figures)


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


@app.command("bag-info")
def bag_info(
    path: Annotated[Path, typer.Argument(help="A ROS 2 bag's MCAP file.", metavar="FILE.mcap")],
) -> None:
    """Summarise a ROS 2 bag: each topic's type, message count, first and last stamp (s),
    span and rate."""
    from quadfield.io import bag

    try:
        info = bag.bag_info(path)
    except InputError as exc:
        _fail(exc)

    def seconds(value: float) -> str:
        return "—" if value != value else f"{value:.3f}"

    _say(
        f"{path}: {info.message_count} messages, {len(info.topics)} topics, "
        f"{info.duration_s:.3f} s (t = {seconds(info.start_s)} to {seconds(info.end_s)} s)"
    )
    rows = [("topic", "type", "messages", "first (s)", "last (s)", "span (s)", "rate (Hz)")]
    for t in info.topics:
        rate = t.frequency_hz
        rows.append(
            (t.topic, t.type, str(t.messages), seconds(t.first_s), seconds(t.last_s),
             seconds(t.last_s - t.first_s), "—" if rate != rate else f"{rate:.4g}")
        )  # fmt: skip
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:  # plain columns: whole names on any terminal, easy to read by scripts
        cells = [row[0].ljust(widths[0]), row[1].ljust(widths[1])]
        cells += [cell.rjust(width) for cell, width in zip(row[2:], widths[2:], strict=True)]
        _say("  ".join(cells).rstrip())


@app.command()
def world(
    name: Annotated[
        str | None,
        typer.Argument(help="A generator (omit to list them) or a RotorPy JSON world file."),
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of the generator (default 0).")] = None,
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
    name: str,
    seed: int | None,
    params: list[str],
    start: str | None,
    goal: str | None,
    duration: float,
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
            overrides[key.strip()] = parse_value(text.strip(), "--param")
        if name.endswith(".json"):
            given = [o for o, v in (("--param", params), ("--seed", seed)) if v not in (None, [])]
            if given:
                what = " and ".join(given) + (" are" if len(given) > 1 else " is a")
                raise InputError(
                    f"world '{name}'",
                    None,
                    f"{what} generator option{'s' if len(given) > 1 else ''}: a RotorPy world "
                    f"file takes only --start, --goal and --duration",
                )
            data = _rotorpy_scenario(Path(name), start, goal, duration)
        else:
            data = generators.world_to_scenario_dict(
                generators.generate(name, 0 if seed is None else seed, **overrides),
                duration_s=duration,
            )
            for key, position in (("start", start), ("goal", goal)):
                if position is not None:
                    data[key]["position_m"] = _vector(position, f"--{key}")
        text = toml_writer.dumps(data)
        scenario_from_dict(tomllib.loads(text), f"world '{name}'")  # what is printed must load
    except InputError as exc:
        _fail(exc)
    except ValueError as exc:
        _fail(InputError(f"world '{name}'", None, str(exc)))
    sys.stdout.write(text)


def _vector(text: str, where: str) -> list[float]:
    from quadfield.scenario.loader import parse_position

    return parse_position(text, where)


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


class _ClosedStream:
    """Stands for a standard stream the shell closed (``>&-``): every write fails."""

    closed = True
    encoding = "utf-8"

    def write(self, text: str) -> int:
        raise OSError(errno.EBADF, "standard output is closed")

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False

    def fileno(self) -> int:
        raise OSError(errno.EBADF, "standard output is closed")


def _usage_line(exc: Any) -> str:
    """A usage error (an unknown option, a missing argument, a bad value) as one line."""
    ctx = getattr(exc, "ctx", None)
    where = ctx.command_path if ctx is not None else "quadfield"
    hint = f" (see '{where} --help')" if ctx is not None else ""
    message = " ".join(line.strip() for line in exc.format_message().splitlines() if line.strip())
    return f"{where}: {message}{hint}"


FOXGLOVE_DEFAULT = "127.0.0.1:8765"
"""Where ``shell --foxglove`` serves without an address: loopback, Foxglove's usual port."""


def _foxglove_default(args: list[str]) -> list[str]:
    """``--foxglove`` takes an optional HOST:PORT: given bare, its default is put after it."""
    import re

    for i, arg in enumerate(args):
        if arg == "--foxglove":
            nxt = args[i + 1] if i + 1 < len(args) else ""
            if not re.fullmatch(r"[\w.\-\[\]:]*:\d+|\d+", nxt):
                return [*args[: i + 1], FOXGLOVE_DEFAULT, *args[i + 1 :]]
    return args


@app.command()
def shell(
    scenario: Annotated[
        str, typer.Argument(help="A built-in name or a TOML file.")
    ] = "report-sim1",
    plant: Annotated[
        str | None,
        typer.Option(
            help="model, chain or mujoco [default: the scenario's plant].",
            metavar="model|chain|mujoco",
            show_default=False,
        ),
    ] = None,
    set_: SetOption = None,
    speed: Annotated[
        str, typer.Option(help="Simulated seconds per wall second (0.1-1000) or max.")
    ] = "1",
    duration: Annotated[
        float, typer.Option(help="Length of the live run (s of simulated time).", min=0.01)
    ] = 600.0,
    foxglove: Annotated[
        str | None,
        typer.Option(
            "--foxglove",
            help=f"Serve a Foxglove live view at HOST:PORT (bare: {FOXGLOVE_DEFAULT}).",
            metavar="[HOST:PORT]",
        ),
    ] = None,
    paused: Annotated[bool, typer.Option(help="Start paused (then: resume, step N).")] = False,
) -> None:
    """Fly a scenario live, paced to the wall clock, and steer it from a prompt: goal,
    obstacle add|remove|list, pause, resume, step, speed, status, record, save, help, quit."""
    from quadfield.live.runner import LiveRun, Pacer, parse_speed
    from quadfield.live.shell import Shell, interact
    from quadfield.scenario.loader import load_scenario

    try:
        factor = parse_speed(speed)
        sc = load_scenario(scenario, set_ or [])
        live = LiveRun(sc, plant, duration)
        pacer = Pacer(live)
        pacer.set_speed(factor)
        view = None
        if foxglove is not None:
            view = _live_view(foxglove, pacer)
            pacer.viewers.append(view.publish)
    except InputError as exc:
        _fail(exc)
    session = Shell(live, pacer, _say)
    session.view = view
    pacer.paused = paused
    _say(
        f"flying {sc.name} on the {live.plant.value} plant, {duration:g} s, "
        f"tick {live.tick_s * 1e3:g} ms"
        + (f"; Foxglove at ws://{foxglove}" if view else "")
        + "; type help"
    )
    pacer.start()
    try:
        interact(session)
    finally:
        session.close()
    _say(session.status_line())


@app.command()
def sweep(
    file: Annotated[str, typer.Argument(help="A sweep file (TOML): base scenario, grid, draws.")],
    out: Annotated[Path, typer.Option(help="The results folder (created; --resume to go on).")],
    workers: Annotated[
        int,
        typer.Option(
            help="Worker processes (local: 1 flies here on every core; dask: the "
            "LocalCluster's size)."
        ),
    ] = 1,
    backend: Annotated[str, typer.Option(help="local or dask.", metavar="local|dask")] = "local",
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="A Dask scheduler's address (tcp://HOST:8786); without it, a LocalCluster.",
            metavar="ADDRESS",
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option(help="Continue the interrupted sweep the folder holds.")
    ] = False,
) -> None:
    """Fly every run of a sweep file and write one row per run (swept values, metrics,
    status) to OUT/results.parquet and OUT/results.csv, chunk by chunk."""
    from quadfield.errors import read_text
    from quadfield.sweep.runner import run_sweep
    from quadfield.sweep.spec import load_sweep

    try:
        plan = load_sweep(file)
        text = read_text(file, file, what="sweep file")
        if workers < 1 or workers > 4096:
            raise InputError("--workers", None, f"{workers}: use an integer in [1, 4096]")
    except InputError as exc:
        _fail(exc)
    _say(
        f"sweep {plan.name}: {plan.n_runs} runs in {plan.n_chunks} chunks of "
        f"{plan.chunk_runs}, {backend} backend"
        + (f" at {scheduler}" if scheduler else f", {workers} worker{'s' * (workers > 1)}")
    )
    try:
        report = _sweep_with_progress(
            plan, out, workers=workers, backend=backend, scheduler=scheduler, resume=resume,
            source_text=text, run_sweep=run_sweep,
        )  # fmt: skip
    except InputError as exc:
        _fail(exc)
    except KeyboardInterrupt:
        _complain(
            "interrupted:",
            f"the finished chunks are kept in '{out}'; `quadfield sweep {file} --out {out} "
            "--resume` flies the rest",
            "yellow",
        )
        raise typer.Exit(code=130) from None
    rate = report.steps / report.wall_s if report.wall_s > 0 else 0.0
    _say(
        f"{report.runs_done} of {report.runs_total} runs in '{out}' "
        f"({report.chunks_flown} chunks flown now in {report.wall_s:.1f} s, "
        f"{rate / 1e6:.2f} M vehicle-steps/s); quadfield report {out} draws them"
    )


def _sweep_with_progress(plan: Any, out: Path, *, run_sweep: Any, **options: Any) -> Any:
    """``run_sweep`` with a progress bar (runs done, runs/s, ETA) on a terminal."""
    if not err_console.is_terminal:
        return run_sweep(plan, out, **options)
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    started: dict[str, float] = {}

    with Progress(
        TextColumn("[bold]sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TaskProgressColumn(),
        TextColumn("{task.fields[rate]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task("sweep", total=plan.n_runs, rate="")

        def update(done: int, total: int) -> None:
            import time

            now = time.perf_counter()
            if "t" not in started:
                started["t"], started["n"] = now, done
            elapsed = now - started["t"]
            rate = (done - started["n"]) / elapsed if elapsed > 0 else 0.0
            bar.update(task, completed=done, total=total, rate=f"{rate:.1f} runs/s")

        return run_sweep(plan, out, progress=update, **options)


@app.command()
def report(
    folder: Annotated[
        Path, typer.Argument(help="A sweep's results folder (quadfield sweep --out).")
    ],
    out: Annotated[
        Path | None, typer.Option(help="Where the report goes [default: FOLDER/report].")
    ] = None,
    gallery: Annotated[
        int,
        typer.Option(help="Trapped and collided runs to rerun and draw (0: none).", min=0, max=36),
    ] = 6,
) -> None:
    """Write a sweep's report: success rates with Wilson intervals, distributions, heat maps
    over two swept keys, success against forest density, a gallery of failed runs."""
    from quadfield.analysis.sweep_report import write_report

    try:
        files = write_report(folder, out, gallery=gallery)
    except InputError as exc:
        _fail(exc)
    for path in files:
        _say(str(path))


def _live_view(address: str, pacer: Any) -> Any:
    """The Foxglove live view serving at ``address`` (HOST:PORT), its goals checked as the
    shell's are (a goal taken while the run is paused is shown at once)."""
    from quadfield.live.foxglove_view import LiveView, parse_address

    host, port = parse_address(address)
    return LiveView(host=host, port=port, on_goal=pacer.offer_goal)


def run_cli(argv: list[str] | None = None) -> int:
    """Run one ``quadfield`` command in this process (``argv`` without the program name;
    default ``sys.argv[1:]``) and return its exit code: 0 done, 1 an output or standard
    output could not be written (or a figure failed), 2 bad input, 130 interrupted. Every
    failure is one line on standard error. ``QUADFIELD_DEBUG=1`` shows the traceback of an
    unexpected error instead."""
    from typer._click.exceptions import ClickException, NoArgsIsHelpError
    from typer.exceptions import Abort, Exit
    from typer.main import get_command

    args = _foxglove_default(list(sys.argv[1:] if argv is None else argv))
    if sys.stdout is None:
        sys.stdout = _ClosedStream()  # type: ignore[assignment]
    code = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the command says what went wrong
        try:
            command = get_command(app)
            with command.make_context("quadfield", args) as ctx:
                command.invoke(ctx)
        except Exit as exc:
            code = exc.exit_code
        except NoArgsIsHelpError as exc:
            _say(exc.format_message())
        except ClickException as exc:
            _complain("error:", _usage_line(exc))
            code = getattr(exc, "exit_code", 2)
        except InputError as exc:
            _complain("error:", exc.message)
            code = 2
        except (KeyboardInterrupt, Abort):
            _complain("interrupted:", "nothing was written", "yellow")
            code = 130
        except OSError as exc:
            code = _stream_failure(exc)
        except Exception as exc:
            if os.environ.get("QUADFIELD_DEBUG"):
                raise
            _complain(
                "error:",
                f"unexpected {type(exc).__name__}: {exc} (a defect: please report it with the "
                f"command; QUADFIELD_DEBUG=1 shows where)",
            )
            code = 1
    try:
        sys.stdout.flush()
    except OSError as exc:
        code = _stream_failure(exc) or code
    return code


def _stream_failure(exc: OSError) -> int:
    """Report an error writing standard output (or a file) in one line; returns 1. A closed
    pipe (``| head``) is not reported: the reader has what it wanted."""
    if exc.errno == errno.EPIPE:
        with contextlib.suppress(OSError, ValueError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - nothing more to say there
        return 1
    target = f"'{exc.filename}'" if exc.filename else "standard output"
    with contextlib.suppress(OSError, ValueError):
        _complain("error:", f"cannot write {target}: {exc.strerror or exc}")
    return 1


def main() -> None:
    """Entry point of the ``quadfield`` command (see ``run_cli`` for the exit codes).

    Every output is written (atomically) and every worker joined before a command returns,
    so the process then leaves at once: tearing down the compiler and plotting modules would
    add about a fifth of a second to each command, for nothing."""
    code = run_cli()
    with contextlib.suppress(OSError, ValueError, AttributeError):
        sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
