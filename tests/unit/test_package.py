"""Importing the package is cheap; public names resolve to the documented objects."""

import inspect
import os
import pickle
import subprocess
import sys

import quadfield


def _modules_after(code: str, stdin: bytes = b"") -> set[str]:
    probe = code + "\nimport sys; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe], input=stdin, capture_output=True, check=True
    ).stdout
    return set(out.decode().split())


HEAVY = ("numba", "llvmlite", "matplotlib", "pydantic")


def test_import_quadfield_and_its_command_line_load_no_compiler_or_plotting() -> None:
    for code in ("import quadfield", "import quadfield.cli", "import quadfield.world.kinds"):
        loaded = _modules_after(code)
        assert not [m for m in loaded if m.split(".")[0] in HEAVY], code


def test_drawing_a_result_needs_no_compiler() -> None:
    result = quadfield.simulate(quadfield.load_scenario("report-sim1", ["duration_s=0.5"]))
    code = (
        "import pickle, sys\n"
        "from quadfield.viz import figures\n"
        "result = pickle.loads(sys.stdin.buffer.read())\n"
        "for name, plot, _ in figures.run_figures(result):\n"
        "    plot(result)\n"
    )
    loaded = _modules_after(code, pickle.dumps(result))
    assert "matplotlib" in loaded
    assert not [m for m in loaded if m.split(".")[0] in ("numba", "llvmlite")]


def test_public_names_resolve_to_functions_and_classes() -> None:
    from quadfield.sim import simulate
    from quadfield.sim.result import Result
    from quadfield.sim.simulation import simulate as defined

    assert quadfield.simulate is simulate is defined
    assert inspect.isfunction(quadfield.load_scenario)
    assert quadfield.Result is Result
    assert {"simulate", "plot_xy", "Scenario"} <= set(dir(quadfield))
    for name in quadfield.__all__:
        assert getattr(quadfield, name) is not None
    try:
        quadfield.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("an unknown name must raise AttributeError")


def test_cache_folder_set_by_a_parent_is_replaced_but_a_users_is_kept(tmp_path) -> None:
    code = "import os, quadfield; print(os.environ['NUMBA_CACHE_DIR'])"
    env = {k: v for k, v in os.environ.items() if "NUMBA_CACHE_DIR" not in k}
    own = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert "numba-" in own
    inherited = {
        **env,
        "NUMBA_CACHE_DIR": "/elsewhere",
        "QUADFIELD_NUMBA_CACHE_DIR_AUTO": "/elsewhere",
    }
    replaced = subprocess.run(
        [sys.executable, "-c", code], env=inherited, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert replaced == own
    users = {**env, "NUMBA_CACHE_DIR": str(tmp_path)}
    kept = subprocess.run(
        [sys.executable, "-c", code], env=users, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert kept == str(tmp_path)


def test_every_lazy_name_is_public_and_every_public_name_lazy() -> None:
    assert set(quadfield.__all__) - {"__version__"} == set(quadfield._HOMES)


def test_version_is_the_installed_metadata_and_costs_nothing_until_read() -> None:
    from importlib.metadata import version

    assert quadfield.__version__ == version("quadfield")
    assert "__version__" in dir(quadfield)
    loaded = _modules_after("import quadfield")
    assert "importlib.metadata" not in loaded
    assert "importlib.metadata" in _modules_after("import quadfield; quadfield.__version__")


def test_plot_3d_is_the_3d_view() -> None:
    from quadfield.viz.view3d import plot_3d

    assert quadfield.plot_3d is plot_3d
