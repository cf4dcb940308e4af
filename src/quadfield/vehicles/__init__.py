"""Vehicle parameter records and presets."""

from quadfield.vehicles.params import VehicleParams, VehiclePreset, load_preset, preset_names

__all__ = ["VehicleParams", "VehiclePreset", "load_preset", "preset_names"]
