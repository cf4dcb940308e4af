"""Simulation: the compiled closed loop, its result and metrics."""

from quadfield.sim.result import Result, read_csv
from quadfield.sim.simulate import simulate

__all__ = ["Result", "read_csv", "simulate"]
