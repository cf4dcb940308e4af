"""quadfield: quadrotor navigation with feedback linearization and artificial potential fields.

The public API::

    import quadfield
    scenario = quadfield.load_scenario("report-sim1")
    result = quadfield.simulate(scenario, plant="model")
    result.metrics["final_position_error_m"], result.t, result.x
    quadfield.plot_xy(result)
"""

from typing import TYPE_CHECKING

from quadfield import _jit_cache
from quadfield._lazy import lazy_exports

_jit_cache.configure()  # before any kernel is defined

if TYPE_CHECKING:
    from quadfield.errors import InputError
    from quadfield.scenario import Scenario, builtin_names, load_scenario, scenario_to_toml
    from quadfield.sim import Result, read_csv, simulate
    from quadfield.vehicles import VehicleParams, load_preset
    from quadfield.viz.figures import (
        plot_clearance,
        plot_outputs,
        plot_scan_polar,
        plot_scans_xy,
        plot_xy,
        plot_xz_yz,
    )

__version__ = "0.1.0"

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
    "read_csv": "quadfield.sim",
    "simulate": "quadfield.sim",
    "VehicleParams": "quadfield.vehicles",
    "load_preset": "quadfield.vehicles",
    **dict.fromkeys(_PLOTS, "quadfield.viz.figures"),
}
"""Where each public name lives. They are imported on first use, so ``import quadfield`` (and
the command line) starts without loading the compiler, the validation or matplotlib."""


__getattr__, __dir__ = lazy_exports(globals(), _HOMES)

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
