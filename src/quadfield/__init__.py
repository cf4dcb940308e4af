"""quadfield: quadrotor navigation with feedback linearization and artificial potential fields.

The public API::

    import quadfield
    scenario = quadfield.load_scenario("report-sim1")
    result = quadfield.simulate(scenario, plant="model")
    result.metrics["final_position_error_m"], result.t, result.x
    quadfield.plot_xy(result)
"""

from typing import TYPE_CHECKING, Any

from quadfield import _jit_cache
from quadfield._lazy import lazy_exports

_jit_cache.configure()  # before any kernel is defined

if TYPE_CHECKING:
    from quadfield.errors import InputError
    from quadfield.scenario import Scenario, builtin_names, load_scenario, scenario_to_toml
    from quadfield.sim import Result, RunInterrupted, read_csv, simulate
    from quadfield.vehicles import VehicleParams, load_preset
    from quadfield.viz.figures import (
        plot_clearance,
        plot_outputs,
        plot_scan_polar,
        plot_scans_xy,
        plot_xy,
        plot_xz_yz,
    )
    from quadfield.viz.view3d import plot_3d

    __version__: str

_PLOTS = (
    "plot_clearance",
    "plot_outputs",
    "plot_scan_polar",
    "plot_scans_xy",
    "plot_xy",
    "plot_xz_yz",
)
_HOMES = {
    "InputError": "quadfield.errors",
    "Scenario": "quadfield.scenario",
    "builtin_names": "quadfield.scenario",
    "load_scenario": "quadfield.scenario",
    "scenario_to_toml": "quadfield.scenario",
    "Result": "quadfield.sim",
    "RunInterrupted": "quadfield.sim",
    "read_csv": "quadfield.sim",
    "simulate": "quadfield.sim",
    "VehicleParams": "quadfield.vehicles",
    "load_preset": "quadfield.vehicles",
    **dict.fromkeys(_PLOTS, "quadfield.viz.figures"),
    "plot_3d": "quadfield.viz.view3d",
}
"""Where each public name lives. They are imported on first use, so ``import quadfield`` (and
the command line) starts without loading the compiler, the validation or matplotlib."""


_lazy_getattr, _lazy_dir = lazy_exports(globals(), _HOMES)


def _package_version() -> str:
    """The installed distribution's version (its metadata); from ``pyproject.toml`` beside
    the source tree when it was never installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadfield")
    except PackageNotFoundError:
        import tomllib
        from pathlib import Path

        pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
        try:
            project = tomllib.loads(pyproject.read_text())["project"]
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            project = {}
        return str(project["version"]) if project.get("name") == "quadfield" else "0+unknown"


def __getattr__(name: str) -> Any:
    """The public names on first use; ``__version__`` read from the package metadata then
    (importing ``importlib.metadata`` costs more than the rest of ``import quadfield``)."""
    if name == "__version__":
        value = globals()["__version__"] = _package_version()
        return value
    return _lazy_getattr(name)


def __dir__() -> list[str]:
    """The module's names, the public names not imported yet and ``__version__``."""
    return sorted({*_lazy_dir(), "__version__"})


__all__ = [
    "InputError",
    "Result",
    "RunInterrupted",
    "Scenario",
    "VehicleParams",
    "__version__",
    "builtin_names",
    "load_preset",
    "load_scenario",
    "plot_3d",
    "plot_clearance",
    "plot_outputs",
    "plot_scan_polar",
    "plot_scans_xy",
    "plot_xy",
    "plot_xz_yz",
    "read_csv",
    "scenario_to_toml",
    "simulate",
]
