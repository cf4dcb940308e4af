"""Scenario files: schema, built-ins, loading and overrides."""

from quadfield.scenario.loader import builtin_names, load_scenario, scenario_to_toml
from quadfield.scenario.schema import Scenario

__all__ = ["Scenario", "builtin_names", "load_scenario", "scenario_to_toml"]
