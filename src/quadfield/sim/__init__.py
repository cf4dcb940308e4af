"""Simulation: the compiled closed loop, its result and metrics.

The public names are imported on first use: ``Result`` and ``read_csv`` without the compiler."""

from typing import TYPE_CHECKING

from quadfield._lazy import lazy_exports

if TYPE_CHECKING:
    from quadfield.sim.result import Result, read_csv
    from quadfield.sim.simulation import RunInterrupted, simulate

__all__ = ["Result", "RunInterrupted", "read_csv", "simulate"]
__getattr__, __dir__ = lazy_exports(
    globals(),
    {
        "Result": "quadfield.sim.result",
        "read_csv": "quadfield.sim.result",
        "RunInterrupted": "quadfield.sim.simulation",
        "simulate": "quadfield.sim.simulation",
    },
)
