"""The quadrotor model: state layout, frames, eq. (4) dynamics and rotor algebra."""

from quadfield.model.allocation import forces_from_inputs, inputs_from_forces, rotor_speeds
from quadfield.model.dynamics import plant_derivative
from quadfield.model.frames import euler_rates, rotation_WB, wrap_angle

__all__ = [
    "euler_rates",
    "forces_from_inputs",
    "inputs_from_forces",
    "plant_derivative",
    "rotation_WB",
    "rotor_speeds",
    "wrap_angle",
]
