"""The ``quadfield`` command, run as a user runs it (a subprocess of the console script).

``run`` writes metrics.json, trajectory.csv and three PNGs that agree with the library API;
``--plant``, ``--set``, ``--no-figures`` and ``--3d`` do what they say; a non-empty ``--out``
is refused unless ``--force``; a run that does not complete says why on one warning line;
``scenarios`` and ``show`` list and print the built-ins; bad input exits 2 with one line on
stderr and no traceback; ``paper`` writes the report.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import quadfield

DESIGN_METRICS = (
    "final_position_error_m",
    "final_yaw_error_rad",
    "time_to_goal_s",
    "yaw_settle_time_s",
    "min_clearance_m",
    "collided",
    "path_length_m",
    "max_speed_mps",
    "max_abs_roll_rad",
    "max_abs_pitch_rad",
    "thrust_min_N",
    "thrust_max_N",
    "min_rotor_force_N",
    "infeasible_fraction",
    "status",
)
"""design §8: the metric names are part of the interface."""
LEADING_COLUMNS = [
    "t", "x", "y", "z", "phi", "theta", "psi", "vx", "vy", "vz", "p", "q", "r",
    "U1", "eta", "U2", "U3", "U4", "rho",
]  # fmt: skip
"""The first trajectory.csv columns, in this order (README, Outputs)."""
FIGURES = ("xy.png", "xz_yz.png", "outputs.png")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CSV_RTOL = 1e-9
"""trajectory.csv keeps 10 significant digits: a relative error below 5e-10 per value."""


def _command() -> list[str]:
    script = Path(sys.executable).with_name("quadfield")
    return [str(script)] if script.exists() else [sys.executable, "-m", "quadfield.cli"]


def quadfield_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(
        [*_command(), *args], capture_output=True, text=True, timeout=timeout, env=env
    )


def assert_one_line_error(proc: subprocess.CompletedProcess, *words: str) -> str:
    """Exit code 2, no traceback, exactly one line on stderr containing ``words``."""
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk, after checking the signature."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    assert data[12:16] == b"IHDR", path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@pytest.fixture(scope="module")
def sim1_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim1")
    proc = quadfield_cli("run", "report-sim1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out, proc


@pytest.fixture(scope="module")
def sim1_result():
    return quadfield.simulate(quadfield.load_scenario("report-sim1"), "model")


def read_trajectory(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


# --- run ---------------------------------------------------------------------------------------


def test_run_writes_the_outputs_and_reports_them(sim1_run):
    out, proc = sim1_run
    for name in ("metrics.json", "trajectory.csv", "scenario.toml", *FIGURES):
        assert (out / name).is_file(), name
        assert f"wrote {out / name}" in proc.stdout
    # what was flown, --set included, and `run` flies it back to the same metrics
    again = quadfield.load_scenario(str(out / "scenario.toml"))
    assert quadfield.simulate(again).metrics == json.loads((out / "metrics.json").read_text())
    assert "Traceback" not in proc.stderr
    assert "stopped early" not in proc.stderr


def test_metrics_json_has_every_spec_name(sim1_run, sim1_result):
    metrics = json.loads((sim1_run[0] / "metrics.json").read_text())
    missing = [name for name in DESIGN_METRICS if name not in metrics]
    assert not missing
    assert metrics["status"] == "completed"
    assert metrics["collided"] is False
    assert metrics["min_clearance_m"] > 0
    assert metrics == sim1_result.metrics  # floats survive JSON exactly; None is null


def test_trajectory_header_and_time_grid(sim1_run):
    header, rows = read_trajectory(sim1_run[0] / "trajectory.csv")
    assert header[: len(LEADING_COLUMNS)] == LEADING_COLUMNS
    assert len(set(header)) == len(header)
    assert rows.shape == (6001, len(header))  # 60 s at 10 ms, both ends included
    t = rows[:, 0]
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(60.0, abs=1e-9)
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)


def test_trajectory_matches_the_library(sim1_run, sim1_result):
    csv = quadfield.read_csv(sim1_run[0] / "trajectory.csv")
    header, _ = read_trajectory(sim1_run[0] / "trajectory.csv")
    assert list(csv) == header
    for name in header:
        np.testing.assert_allclose(
            csv[name], sim1_result.signal(name), rtol=CSV_RTOL, atol=1e-300, err_msg=name
        )
    for name in ("t", "x", "y", "z", "psi"):  # |values| < 10 here: 10 digits are 1e-9 absolute
        np.testing.assert_allclose(csv[name], sim1_result.signal(name), rtol=0, atol=1e-9)


def test_figures_are_pngs(sim1_run):
    for name in FIGURES:
        width, height = png_size(sim1_run[0] / name)
        assert width >= 200 and height >= 200, name


def test_plant_chain_is_the_chain(tmp_path):
    """With drag the model leaves the ideal chain, so the two outputs tell the plants apart."""
    scenario = quadfield.load_scenario("report-sim1", ["vehicle.drag_x=0.5", "duration_s=10"])
    expected = {plant: quadfield.simulate(scenario, plant) for plant in ("model", "chain")}
    got = {}
    for plant in ("model", "chain"):
        out = tmp_path / plant
        proc = quadfield_cli(
            "run", "report-sim1", "--plant", plant, "--no-figures", "--out", str(out),
            "--set", "vehicle.drag_x=0.5", "--set", "duration_s=10",
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        got[plant] = quadfield.read_csv(out / "trajectory.csv")
        assert not any((out / name).exists() for name in FIGURES)
        assert json.loads((out / "metrics.json").read_text()) == expected[plant].metrics
    for plant in ("model", "chain"):
        for name in ("x", "y", "z", "psi", "U1"):
            np.testing.assert_allclose(
                got[plant][name], expected[plant].signal(name), rtol=CSV_RTOL
            )
    assert np.max(np.abs(got["model"]["x"] - got["chain"]["x"])) > 0.1


def test_plant_chain_agrees_with_the_model_without_drag(tmp_path, sim1_result):
    proc = quadfield_cli(
        "run", "report-sim1", "--plant", "chain", "--no-figures", "--out", str(tmp_path)
    )
    assert proc.returncode == 0, proc.stderr
    assert "report-sim1 (chain)" in proc.stdout
    csv = quadfield.read_csv(tmp_path / "trajectory.csv")
    for name in ("x", "y", "z", "psi"):  # design §5.1: the plants agree to integration error
        np.testing.assert_allclose(csv[name], sim1_result.signal(name), rtol=0, atol=1e-8)


def test_set_duration(tmp_path):
    proc = quadfield_cli(
        "run", "report-sim1", "--set", "duration_s=5", "--no-figures", "--out", str(tmp_path)
    )
    assert proc.returncode == 0, proc.stderr
    _, rows = read_trajectory(tmp_path / "trajectory.csv")
    assert rows.shape[0] == 501
    assert rows[-1, 0] == pytest.approx(5.0, abs=1e-9)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["end_time_s"] == pytest.approx(5.0)
    expected = quadfield.simulate(quadfield.load_scenario("report-sim1", ["duration_s=5"]), "model")
    assert metrics == expected.metrics


# --- scenarios and show ---------------------------------------------------------------------


def test_scenarios_lists_every_builtin():
    proc = quadfield_cli("scenarios")
    assert proc.returncode == 0, proc.stderr
    names = quadfield.builtin_names()
    assert len(names) >= 6
    for name in names:
        assert name in proc.stdout, name
        assert quadfield.load_scenario(name).description.split()[0] in proc.stdout


def test_show_prints_toml_that_run_accepts(tmp_path):
    proc = quadfield_cli("show", "report-sim2")
    assert proc.returncode == 0, proc.stderr
    data = tomllib.loads(proc.stdout)
    assert data["name"] == "report-sim2"
    assert data["obstacles"][0]["type"] == "sphere"
    path = tmp_path / "mine.toml"
    path.write_text(proc.stdout)
    run = quadfield_cli(
        "run", str(path), "--no-figures", "--set", "duration_s=5", "--out", str(tmp_path / "out")
    )
    assert run.returncode == 0, run.stderr
    expected = quadfield.simulate(quadfield.load_scenario("report-sim2", ["duration_s=5"]), "model")
    assert json.loads((tmp_path / "out" / "metrics.json").read_text()) == expected.metrics


def test_show_with_set(tmp_path):
    proc = quadfield_cli(
        "show", "report-sim1", "--set", "gains.k_a=4", "--set", "obstacles.0.radius_m=1.5"
    )
    assert proc.returncode == 0, proc.stderr
    data = tomllib.loads(proc.stdout)
    assert data["gains"]["k_a"] == 4.0
    assert data["obstacles"][0]["radius_m"] == 1.5


# --- bad input ----------------------------------------------------------------------------------


def test_unknown_scenario(tmp_path):
    proc = quadfield_cli("run", "report-sim9", "--out", str(tmp_path / "out"))
    line = assert_one_line_error(proc, "report-sim9", "report-sim1")
    assert line.startswith("error: ")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("assignment", "key"),
    [
        ("gains.k_z=1", "gains.k_z"),
        ("dt_s=0.05", "dt_s"),
        ("dt_s=fast", "dt_s"),
        ("obstacles.4.radius_m=1", "obstacles.4.radius_m"),
        ("obstacles.0.radius_m=-1", "obstacles.0.radius_m"),
    ],
)
def test_bad_set_names_the_key(tmp_path, assignment, key):
    proc = quadfield_cli("run", "report-sim1", "--set", assignment, "--out", str(tmp_path / "out"))
    line = assert_one_line_error(proc, "report-sim1", f"'{key}'")
    with pytest.raises(quadfield.InputError) as info:
        quadfield.load_scenario("report-sim1", [assignment])
    assert line == f"error: {info.value.message}"
    assert not (tmp_path / "out").exists()


def test_set_without_equals(tmp_path):
    assert_one_line_error(
        quadfield_cli("run", "report-sim1", "--set", "noequals"), "noequals", "key=value"
    )


def test_show_with_bad_set():
    assert_one_line_error(
        quadfield_cli("show", "report-sim1", "--set", "bogus=1"), "'bogus'", "unknown key"
    )


def test_missing_file_names_the_path(tmp_path):
    path = tmp_path / "nowhere.toml"
    assert_one_line_error(
        quadfield_cli("run", str(path), "--out", str(tmp_path / "out")), str(path)
    )


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[start\nposition_m = [0, 0, 7]\n")
    assert_one_line_error(quadfield_cli("run", str(path)), str(path), "invalid TOML")


def test_bad_key_in_a_file_names_file_and_key(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        quadfield.scenario_to_toml(quadfield.load_scenario("report-sim1")).replace("k_a", "k_aa")
    )
    assert_one_line_error(quadfield_cli("run", str(path)), str(path), "'gains.k_aa'", "unknown key")


def test_bad_plant_exits_2_without_traceback(tmp_path):
    proc = quadfield_cli("run", "report-sim1", "--plant", "rocket", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr
    assert "rocket" in proc.stderr
    assert "--plant" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_bad_plant_is_one_line():
    assert_one_line_error(
        quadfield_cli("run", "report-sim1", "--plant", "rocket"), "--plant", "rocket"
    )


@pytest.mark.parametrize("value", ["'[/red]'", "'[red]x'", "':cat:'"])
def test_error_message_is_printed_verbatim(value):
    proc = quadfield_cli("run", "report-sim1", "--no-figures", "--set", f"dt_s={value}")
    line = assert_one_line_error(proc, "'dt_s'")
    assert line.endswith(f"(got {value})")


def test_out_that_is_a_file(tmp_path):
    path = tmp_path / "taken"
    path.write_text("")
    proc = quadfield_cli(
        "run", "report-sim1", "--no-figures", "--set", "duration_s=1", "--out", str(path)
    )
    assert_one_line_error(proc, str(path))


@pytest.mark.parametrize("duration", ["1e12", "1e300"])
def test_duration_too_long_to_store(tmp_path, duration):
    proc = quadfield_cli(
        "run",
        "report-sim1",
        "--no-figures",
        "--set",
        f"duration_s={duration}",
        "--out",
        str(tmp_path),
    )
    assert_one_line_error(proc, "duration_s")


# --- the output folder ------------------------------------------------------------------------

RUN_WRITES = "metrics.json, trajectory.csv, scenario.toml and the figures"


def not_empty_line(out: Path, writes: str = RUN_WRITES) -> str:
    return (
        f"error: --out: '{out}' exists and is not empty: choose another folder, or give --force "
        f"to replace {writes} there (other files are kept)"
    )


def test_a_non_empty_out_is_refused_before_any_work(tmp_path):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    # refused before the scenario is even read: an unknown one does not get that far
    for scenario in ("report-sim1", "report-sim9"):
        proc = quadfield_cli("run", scenario, "--out", str(out))
        assert assert_one_line_error(proc) == not_empty_line(out)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert (out / "notes.txt").read_text() == "mine"


def test_force_replaces_what_run_writes_and_leaves_the_rest(tmp_path):
    out = tmp_path / "again"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "metrics.json").write_text("{not json")
    (out / "xy.png").write_bytes(b"old")
    sets = ("--set", "duration_s=2")
    proc = quadfield_cli("run", "report-sim1", "--out", str(out), "--force", *sets)
    assert proc.returncode == 0, proc.stderr
    expected = quadfield.simulate(quadfield.load_scenario("report-sim1", ["duration_s=2"]))
    assert json.loads((out / "metrics.json").read_text()) == expected.metrics
    png_size(out / "xy.png")
    assert (out / "notes.txt").read_text() == "mine"
    written = {"metrics.json", "trajectory.csv", "scenario.toml", "manifest.json", *FIGURES}
    assert {p.name for p in out.iterdir()} == written | {"notes.txt"}  # no temporary left


def test_an_empty_existing_out_needs_no_force(tmp_path):
    proc = quadfield_cli(
        "run", "report-sim1", "--no-figures", "--set", "duration_s=1", "--out", str(tmp_path)
    )
    assert proc.returncode == 0, proc.stderr
    assert {p.name for p in tmp_path.iterdir()} == {
        "metrics.json",
        "trajectory.csv",
        "scenario.toml",
        "manifest.json",
    }


def test_out_through_a_symbolic_link(tmp_path):
    target = tmp_path / "target"
    target.mkdir()
    (target / "notes.txt").write_text("mine")
    link = tmp_path / "link"
    link.symlink_to(target)
    args = ("run", "report-sim1", "--no-figures", "--set", "duration_s=1", "--out", str(link))
    assert assert_one_line_error(quadfield_cli(*args)) == not_empty_line(link)
    proc = quadfield_cli(*args, "--force")
    assert proc.returncode == 0, proc.stderr
    assert (target / "metrics.json").is_file() and (target / "notes.txt").read_text() == "mine"
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    line = assert_one_line_error(
        quadfield_cli("run", "report-sim1", "--no-figures", "--out", str(dangling))
    )
    assert line == f"error: --out: '{dangling}' is a symbolic link to nothing"
    assert not (tmp_path / "nowhere").exists()


def test_out_below_a_file_is_one_line(tmp_path):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "sub"
    line = assert_one_line_error(quadfield_cli("run", "report-sim1", "--out", str(out)))
    assert line == f"error: --out: cannot create '{out}': Not a directory"


@pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="needs a Linux /sys")
def test_an_out_that_cannot_be_written_is_one_line():
    """/sys refuses new folders even to root: the folder is checked by making it, not by
    mode; a folder holding other folders is refused even with --force."""
    out = "/sys/kernel/quadfield-out"
    proc = quadfield_cli("run", "report-sim1", "--no-figures", "--out", out)
    assert assert_one_line_error(proc).startswith(f"error: --out: cannot create '{out}': ")
    proc = quadfield_cli("run", "report-sim1", "--no-figures", "--out", "/sys/kernel", "--force")
    line = assert_one_line_error(proc)
    assert line.startswith("error: --out: '/sys/kernel' holds folders or special files (")


def test_two_runs_at_once_into_different_folders(tmp_path):
    """Each run's worker, drawer and files stay its own."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    durations = {"a": 3, "b": 4}
    procs = {
        key: subprocess.Popen(
            [
                *_command(),
                "run",
                "report-sim1",
                "--out",
                str(tmp_path / key),
                "--set",
                f"duration_s={duration}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for key, duration in durations.items()
    }
    for proc in procs.values():
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    for key, duration in durations.items():
        out = tmp_path / key
        assert {p.name for p in out.iterdir()} == {
            "metrics.json",
            "trajectory.csv",
            "scenario.toml",
            "manifest.json",
            *FIGURES,
        }
        expected = quadfield.simulate(
            quadfield.load_scenario("report-sim1", [f"duration_s={duration}"])
        )
        assert json.loads((out / "metrics.json").read_text()) == expected.metrics
        for name in FIGURES:
            png_size(out / name)


def test_paper_refuses_a_non_empty_out(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    line = assert_one_line_error(quadfield_cli("paper", "--out", str(tmp_path)))
    assert line == not_empty_line(tmp_path, "the figures, videos, metrics.json and report.md")
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_paper_out_that_is_a_file(tmp_path):
    path = tmp_path / "taken"
    path.write_text("")
    line = assert_one_line_error(quadfield_cli("paper", "--out", str(path), "--force"))
    assert line == f"error: --out: '{path}' exists and is not a folder"


# --- how a run ended -----------------------------------------------------------------------------


def run_metrics(out: Path, *args: str) -> tuple[subprocess.CompletedProcess, dict]:
    proc = quadfield_cli("run", *args, "--no-figures", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return proc, json.loads((out / "metrics.json").read_text())


def test_a_completed_run_has_no_warning(sim1_run):
    assert "warning" not in sim1_run[1].stderr


def test_an_implausible_run_says_which_limit_and_when(tmp_path):
    proc, metrics = run_metrics(tmp_path, "report-sim3-figures")
    assert metrics["status"] == "implausible" and metrics["stopped_by"] is None
    reason = metrics["status_reason"]
    assert reason.startswith("tilt ") and "beyond limits.max_tilt_rad at t = " in reason
    assert proc.stderr == f"warning: implausible: {reason}; the outputs were written\n"


def test_a_singular_run_says_which_guard_and_that_it_stopped(tmp_path):
    proc, metrics = run_metrics(tmp_path, "report-sim1", "--set", "limits.min_thrust_N=7")
    assert metrics["status"] == "singular"
    reason = metrics["status_reason"]
    assert "limits.min_thrust_N" in reason and metrics["stopped_by"] == reason
    assert proc.stderr == (
        f"warning: singular: {reason}; the run stopped early there; "
        "outputs up to then were written\n"
    )
    _, rows = read_trajectory(tmp_path / "trajectory.csv")
    assert rows[-1, 0] <= metrics["end_time_s"] < 60.0


@pytest.mark.slow
def test_a_run_stopped_by_another_event_than_its_status_says_both(tmp_path):
    """The laser forest run of seed 3 collides at 16.3 s, then leaves the divergence radius."""
    world = quadfield_cli("world", "poisson_forest", "--seed", "3")
    assert world.returncode == 0, world.stderr
    path = tmp_path / "forest.toml"
    path.write_text(world.stdout)
    proc, metrics = run_metrics(tmp_path / "out", str(path), "--set", 'sensing="laser"')
    assert metrics["status"] == "collided"
    reason, stopped_by = metrics["status_reason"], metrics["stopped_by"]
    assert "divergence bound" in stopped_by and stopped_by != reason
    assert proc.stderr == (
        f"warning: collided: {reason}; the run stopped early: {stopped_by}; "
        "outputs up to then were written\n"
    )


# --- the 3D view ---------------------------------------------------------------------------------


def test_run_3d_also_writes_the_3d_view(tmp_path):
    proc = quadfield_cli(
        "run", "report-sim2", "--3d", "--set", "duration_s=5", "--out", str(tmp_path)
    )
    assert proc.returncode == 0, proc.stderr
    names = {*FIGURES, "view_3d.png"}
    assert {p.name for p in tmp_path.iterdir()} == {
        "metrics.json",
        "trajectory.csv",
        "scenario.toml",
        "manifest.json",
        *names,
    }
    width, height = png_size(tmp_path / "view_3d.png")
    assert width >= 400 and height >= 300
    assert f"wrote {tmp_path / 'view_3d.png'}" in proc.stdout


def test_run_3d_without_figures_is_refused(tmp_path):
    proc = quadfield_cli("run", "report-sim1", "--3d", "--no-figures", "--out", str(tmp_path / "o"))
    line = assert_one_line_error(proc)
    assert line == "error: --3d: draws a figure: give --3d or --no-figures, not both"
    assert not (tmp_path / "o").exists()


# --- paper --------------------------------------------------------------------------------------


@pytest.mark.slow
def test_paper_writes_the_report(tmp_path):
    """Into a folder that holds files already, with --force: its own files replaced, the
    others left."""
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "report.md").write_text("old report")
    proc = quadfield_cli("paper", "--out", str(tmp_path), "--force", "--no-video", timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert (tmp_path / "notes.txt").read_text() == "mine"
    report = (tmp_path / "report.md").read_text()
    assert "### Metrics" in report
    assert "| run | plant | status |" in report
    for name in ("report-sim1", "report-sim2", "report-sim3", "report-sim1-figures"):
        assert f"| {name} | model |" in report
        assert f"| {name} | chain |" in report
    assert "### The report's claims" in report
    assert "Sharp turn near (3, 3)" in report
    assert "x(t) = y(t) in Sim 2" in report
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    sim1 = metrics["report-sim1/model"]
    assert all(name in sim1 for name in DESIGN_METRICS)
    assert sim1 == quadfield.simulate(quadfield.load_scenario("report-sim1"), "model").metrics
    for fig in ("fig06", "fig07", "fig11", "fig12"):
        pngs = sorted(tmp_path.glob(f"{fig}_*.png"))
        assert len(pngs) == 2, fig  # the table and the figures gain sets
        for png in pngs:
            png_size(png)
            assert f"({png.name})" in report
    # the Gazebo half: its figures, its runs' metrics, fig. 5's bands, no video asked for
    assert (
        "## The Gazebo half, on MuJoCo" in report and "### The yaw-rate noise of fig. 5" in report
    )
    for stem in ("fig05_yaw_rate_noise", "fig08_sim1_xy_gazebo", "fig09_sim2_xz_yz_gazebo",
                 "fig10_sim3_xy_gazebo", "fig13_sim1_outputs_gazebo",
                 "fig14_sim2_outputs_gazebo", "fig15_sim3_outputs_gazebo"):  # fmt: skip
        png_size(tmp_path / f"{stem}.png")
        assert f"({stem}.png)" in report
    for sim in (1, 2, 3):
        gazebo = metrics[f"report-gazebo-sim{sim}/mujoco"]
        assert gazebo["status"] == "completed" and gazebo["min_clearance_m"] > 0
    bands = metrics["fig. 5"]["yaw_rate_band_radps"]
    assert (
        bands["finite differences, velocity noise"]
        > 100 * bands["state derivatives, velocity noise"]
    )
    assert not list(tmp_path.glob("*.mp4")) and ".mp4" not in report


@pytest.mark.slow
def test_paper_writes_one_video_per_gazebo_run(tmp_path):
    """``paper_gazebo.write_videos`` on short runs: one MP4 each, its frames as counted."""
    import imageio.v3 as iio

    from quadfield import paper_gazebo
    from quadfield.viz.video import frame_times

    runs = {
        f"report-gazebo-sim{sim}": quadfield.simulate(
            quadfield.load_scenario(f"report-gazebo-sim{sim}", ["duration_s=2"])
        )
        for sim in (1, 2, 3)
    }
    paths = paper_gazebo.write_videos(runs, tmp_path)
    assert [p.name for p in paths] == [f"video_sim{sim}_gazebo.mp4" for sim in (1, 2, 3)]
    expected = len(frame_times(0.0, 2.0, 30.0, paper_gazebo.VIDEO_SPEED))
    assert paper_gazebo.video_frames(runs) == 3 * expected
    for path in paths:
        assert sum(1 for _ in iio.imiter(path)) == expected, path


def test_run_flies_the_plant_the_scenario_names(tmp_path):
    """The Gazebo built-ins name the mujoco plant; --plant overrides it."""
    for plant, args in (("mujoco", []), ("model", ["--plant", "model"])):
        out = tmp_path / plant
        proc = quadfield_cli(
            "run", "report-gazebo-sim1", "--no-figures", "--set", "duration_s=0.5",
            "--out", str(out), *args,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        assert json.loads((out / "manifest.json").read_text())["plant"] == plant
        assert f"report-gazebo-sim1 ({plant})" in proc.stdout
