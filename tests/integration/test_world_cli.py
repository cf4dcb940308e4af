"""`quadfield world` end to end, and the figures of a laser run."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import quadfield
from quadfield.viz.figures import draw_run_figures
from quadfield.world.generators import PARAMETERS, generate, world_to_scenario_dict

DATA = Path(__file__).parent.parent / "data"


def cli(*args):
    exe = Path(sys.executable).with_name("quadfield")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "quadfield.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=300)


def test_world_lists_the_generators_each_with_its_whole_summary():
    proc = cli("world")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for name in (
        "poisson_forest",
        "random_spheres",
        "concave_trap",
        "narrow_passage",
        "goal_near_obstacle",
    ):
        (line,) = [line for line in lines if line.split()[:1] == [name]]
        # one line per generator, the model's summary whole (a sentence, up to its full stop)
        assert " ".join(line.split()[1:]) == " ".join(PARAMETERS[name].summary.split())
        assert line.endswith(".")
    assert "quadfield world NAME --describe" in proc.stdout


def test_world_describe_shows_each_parameter_default_and_unit():
    proc = cli("world", "random_spheres", "--describe")
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert text.startswith(f"random_spheres: {PARAMETERS['random_spheres'].summary}\n")
    # the defaults as the generator's signature has them, written as TOML
    assert "\n  count = 20\n" in text
    assert "\n  radius_range_m = [0.3, 1.0]  (m)\n" in text
    assert "\n  region_m = [[0.0, 20.0], [0.0, 20.0], [2.0, 12.0]]  (m)\n" in text
    assert "\n  clearance_m = 1.0  (m)\n" in text
    assert "accepts an integer >= 0, <= 100000" in text
    every = cli("world", "--describe")
    assert every.returncode == 0
    assert every.stdout.count("parameters (--param KEY=VALUE") == 5
    assert text in every.stdout


def test_world_describe_refuses_what_is_not_a_generator():
    for args, needle in (
        (("world", "maze", "--describe"), "no such generator"),
        (("world", str(DATA / "rotorpy_small.json"), "--describe"), "generator name"),
    ):
        proc = cli(*args)
        assert proc.returncode == 2 and needle in proc.stderr and proc.stdout == ""
        assert len(proc.stderr.strip().splitlines()) == 1


def test_world_random_heading_from_the_command_line():
    proc = cli("world", "narrow_passage", "--seed", "3", "--param", "heading_rad=random")
    assert proc.returncode == 0, proc.stderr
    world = generate("narrow_passage", 3, heading_rad=None)
    assert tomllib.loads(proc.stdout)["obstacles"] == world_to_scenario_dict(world)["obstacles"]


def test_world_help_shows_the_position_format():
    proc = cli("world", "--help")
    assert proc.returncode == 0
    assert proc.stdout.count("[x, y, z]") == 2  # not swallowed as console markup


@pytest.mark.parametrize("name", ["poisson_forest", "concave_trap", "narrow_passage"])
def test_world_prints_a_scenario_run_accepts(tmp_path, name):
    proc = cli("world", name, "--seed", "4", "--duration", "2")
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "w.toml"
    path.write_text(proc.stdout)
    again = cli("world", name, "--seed", "4", "--duration", "2")
    assert again.stdout == proc.stdout, "the same seed must give the same world"
    scenario = quadfield.load_scenario(path)
    assert scenario.duration_s == 2.0 and scenario.obstacles
    run = cli("run", str(path), "--no-figures", "--out", str(tmp_path / "out"))
    assert run.returncode == 0, run.stderr


def test_world_params_and_positions(tmp_path):
    proc = cli("world", "poisson_forest", "--param", "density_per_m2=0.02", "--goal", "[25, 10, 7]")
    assert proc.returncode == 0, proc.stderr
    data = tomllib.loads(proc.stdout)
    assert data["goal"]["position_m"] == [25.0, 10.0, 7.0]


def test_world_imports_a_rotorpy_file(tmp_path):
    proc = cli(
        "world",
        str(DATA / "rotorpy_small.json"),
        "--start",
        "[-1.5, 0.5, 2.5]",
        "--goal",
        "[7.5, 3, 2]",
    )
    assert proc.returncode == 0, proc.stderr
    data = tomllib.loads(proc.stdout)
    assert data["obstacles"] and all(o["type"] == "box" for o in data["obstacles"])


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("world", "no_such_world"), "no such generator"),
        (("world", "poisson_forest", "--param", "density_per_m2=-1"), "density_per_m2"),
        (("world", "poisson_forest", "--param", "nonsense"), "key=value"),
        (("world", "poisson_forest", "--param", "=3"), "key=value"),
        (
            ("world", "poisson_forest", "--duration", "inf"),
            "'duration_s': Input should be a finite",
        ),
        (("world", "poisson_forest", "--goal", "[1, 2]"), "--goal"),
        (("world", str(DATA / "rotorpy_small.json")), "--start"),
        (
            (
                "world",
                str(DATA / "rotorpy_bad_length.json"),
                "--start",
                "[0,0,0]",
                "--goal",
                "[1,1,1]",
            ),
            "extents",
        ),
    ],
)
def test_world_bad_input_is_one_line_exit_2(args, needle):
    proc = cli(*args)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("name", "param", "key", "problem"),
    [
        ("poisson_forest", "density_per_m2=nan", "density_per_m2", "finite number (got nan)"),
        ("poisson_forest", "density_per_m2=1e308", "density_per_m2", "less than or equal to 1e+12"),
        ("poisson_forest", "density_per_m2=1e9", "density_per_m2", "more than 100000"),
        ("poisson_forest", "density_per_m2=fast", "density_per_m2", "valid number (got 'fast')"),
        ("poisson_forest", "region_m=[]", "region_m", "expected [[xmin, xmax], [ymin, ymax]]"),
        ("poisson_forest", "region_m=[[0, 1], [2, 1]]", "region_m[1]", "empty"),
        ("poisson_forest", "radius_range_m={low=1}", "radius_range_m", "expected [low, high]"),
        ("random_spheres", "count=100000000000", "count", "less than or equal to 100000"),
        ("random_spheres", "count=2.5", "count", "valid integer"),
        ("concave_trap", "start_m=[0, 0]", "start_m", "expected [x, y, z] (m)"),
        ("concave_trap", "heading_rad=inf", "heading_rad", "finite number"),
        ("goal_near_obstacle", "obstacle=box", "obstacle", "'cylinder' or 'sphere'"),
        ("goal_near_obstacle", "offset_m=[[[1]]]", "offset_m", "valid number"),
        ("narrow_passage", "gaps_m=1", "gaps_m", "unknown parameter; narrow_passage takes: gap_m"),
    ],
)
def test_world_bad_param_names_generator_key_and_problem(name, param, key, problem):
    proc = cli("world", name, "--param", param)
    assert proc.returncode == 2 and proc.stdout == ""
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: generator '{name}': key '{key}': ")
    assert problem in lines[0]


def test_laser_run_draws_the_scan_figures(tmp_path):
    scenario = quadfield.load_scenario(
        "report-sim1", ['sensing="laser"', "duration_s=12", "laser.keep_scans=20"]
    )
    result = quadfield.simulate(scenario)
    assert result.scans is not None and len(result.scans.t) >= 10
    names = sorted(p.name for p in draw_run_figures(result, tmp_path))
    assert names == sorted(
        ["xy.png", "xz_yz.png", "outputs.png", "scans.png", "scan_polar.png", "clearance.png"]
    )
    for name in names:
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_shape_is_drawn(tmp_path):
    scenario = quadfield.load_scenario(
        "report-sim1",
        [
            "duration_s=1",
            'obstacles=[{type="box", center_m=[3, 5, 7], size_m=[1, 2, 3], yaw_rad=0.4},'
            ' {type="capsule", a_m=[6, 1, 6], b_m=[6, 3, 8], radius_m=0.4},'
            ' {type="cylinder", center_m=[1, 5, 7], radius_m=0.3, axis=[1, 1, 0], length_m=2},'
            ' {type="halfspace", point_m=[0, 0, 0], normal=[0, 0, 1]},'
            ' {type="halfspace", point_m=[0, 12, 0], normal=[0, -1, 0]},'
            ' {type="sphere", center_m=[5, 5, 9], radius_m=0.5}]',
        ],
    )
    paths = draw_run_figures(quadfield.simulate(scenario), tmp_path)
    assert len(paths) == 3 and all(p.stat().st_size > 10_000 for p in paths)


HOSTILE_PARAMS = [
    ("random_spheres", "region_m=[[0, 1e308], [0, 1], [0, 1]]", "region_m[0][1]"),
    ("random_spheres", "count=" + "9" * 400, "count"),
    ("random_spheres", "count=" + "9" * 5000, None),
    ("random_spheres", "count=" + "[" * 450 + "]" * 450, None),
    ("random_spheres", "radius_range_m=[1e-9, 1e-8]", "radius_range_m[0]"),
    ("poisson_forest", "region_m=[[-1e6, 1e6], [-1e6, 1e6]]", "density_per_m2"),
    ("poisson_forest", "standoff_m=1e6", None),
    ("concave_trap", "start_m=[1e6, 0, 7]", None),
    ("narrow_passage", "wall_length_m=5e-324", "wall_length_m"),
    ("goal_near_obstacle", "rho_max_m=1e300", "rho_max_m"),
]


@pytest.mark.parametrize(
    ("name", "param", "key"), HOSTILE_PARAMS, ids=[p[:30] for _, p, _ in HOSTILE_PARAMS]
)
def test_world_hostile_params_are_one_line_exit_2(name, param, key):
    """Values past the world's domain (design §9), huge integers and deep nesting: one line,
    exit 2, the key named where there is one; nothing printed on stdout."""
    proc = cli("world", name, "--param", param)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr and len(lines[0]) < 3000
    if key is not None:
        assert f"key '{key}'" in lines[0]
