"""Scenario files: schema, built-ins, loading and overrides.

The public names are imported on first use: the schema alone does not load the compiler."""

from typing import TYPE_CHECKING

from quadfield._lazy import lazy_exports

if TYPE_CHECKING:
    from quadfield.scenario.loader import builtin_names, load_scenario, scenario_to_toml
    from quadfield.scenario.schema import Scenario

__all__ = ["Scenario", "builtin_names", "load_scenario", "scenario_to_toml"]
__getattr__, __dir__ = lazy_exports(
    globals(),
    {
        "Scenario": "quadfield.scenario.schema",
        "builtin_names": "quadfield.scenario.loader",
        "load_scenario": "quadfield.scenario.loader",
        "scenario_to_toml": "quadfield.scenario.loader",
    },
)
