"""quadfield: quadrotor navigation with feedback linearization and artificial potential fields.

The public API::

    import quadfield
    scenario = quadfield.load_scenario("report-sim1")
    result = quadfield.simulate(scenario, plant="model")
    result.metrics["final_position_error_m"], result.t, result.x
    quadfield.plot_xy(result)
"""

from quadfield import _jit_cache

_jit_cache.configure()  # before any kernel is defined

from quadfield.errors import InputError  # noqa: E402
from quadfield.scenario import Scenario, builtin_names, load_scenario, scenario_to_toml  # noqa: E402
from quadfield.sim import Result, read_csv, simulate  # noqa: E402
from quadfield.vehicles import VehicleParams, load_preset  # noqa: E402

__version__ = "0.1.0"

_PLOTS = (
    "plot_clearance",
    "plot_outputs",
    "plot_scan_polar",
    "plot_scans_xy",
    "plot_xy",
    "plot_xz_yz",
)


def __getattr__(name: str):  # plotting pulls in matplotlib: import it only when asked
    if name in _PLOTS:
        from quadfield.viz import figures

        return getattr(figures, name)
    raise AttributeError(f"module 'quadfield' has no attribute {name!r}")


__all__ = [
    "InputError",
    "Result",
    "Scenario",
    "VehicleParams",
    "__version__",
    "builtin_names",
    "load_preset",
    "load_scenario",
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
