"""Scenario files: the pydantic models that validate them (unknown keys are errors).

Every length is in m, angle in rad, time in s. A scenario is the whole description of one run:
vehicle, start and goal, gains, obstacles, sensing, guidance, duration and steps.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, create_model, model_validator

from quadfield.vehicles.params import FIELDS as VEHICLE_FIELDS

Num = Annotated[float, Field(strict=True)]
"""A number: int or float in the file, never a string or a bool."""
Vec3 = tuple[Num, Num, Num]
Vec2 = tuple[Num, Num]
Positive = Annotated[float, Field(gt=0, strict=True)]
NonNegative = Annotated[float, Field(ge=0, strict=True)]
Yaw = Annotated[float, Field(ge=-100.0, le=100.0, strict=True)]
"""A yaw angle (rad); within +-100 rad so that wrapping stays exact."""


class Sensing(StrEnum):
    """How the guidance perceives obstacles."""

    EXACT = "exact"
    """The world's exact signed distances."""
    LASER = "laser"
    """The body-mounted laser scanner (``[laser]``)."""


class Guidance(StrEnum):
    """What commands the controller."""

    FIELD = "field"
    """The artificial potential field (eqs. 32–33)."""
    TRACKING = "tracking"
    """Tracking of a reference (eq. 21, ``[tracking]``)."""


class Strict(BaseModel):
    """Base of every scenario table: unknown keys and NaN/inf are errors; numbers are ``Num``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class Pose(Strict):
    """A configuration p = [x, y, z, psi] of the vehicle."""

    position_m: Vec3
    yaw_rad: Yaw = 0.0


VehicleOverrides = create_model(
    "VehicleOverrides",
    __doc__="Optional per-parameter overrides of a vehicle preset (SI units, VehicleParams).",
    __base__=Strict,
    **{name: (Num | None, None) for name in VEHICLE_FIELDS},  # type: ignore[call-overload]
)


class Vehicle(VehicleOverrides):  # type: ignore[misc,valid-type]
    """A vehicle preset (shipped name or TOML path) with optional per-parameter overrides."""

    preset: str = "report"


class Gains(Strict):
    """Potential-field and damping gains (report §5 table; design §4 names)."""

    k_a: NonNegative = 3.0
    k_r: NonNegative = 5.0
    k_y: NonNegative = 3.0
    k_vel: NonNegative = 40.0
    k_acc: NonNegative = 20.0
    k_jerk: NonNegative = 10.0
    k_psi: NonNegative = 8.0


class Navigation(Strict):
    """Repulsion settings: influence distance, vehicle bounding sphere, obstacle rule."""

    rho_max_m: Positive = 3.0
    radius_m: NonNegative = 0.5
    repulsion: Literal["nearest", "sum"] = "nearest"
    rho_floor_m: Positive = 1e-3


class Sphere(Strict):
    """A sphere obstacle."""

    type: Literal["sphere"]
    center_m: Vec3
    radius_m: Positive


class Cylinder(Strict):
    """A cylinder: infinite and vertical through (x, y) by default; give ``center_m`` in 3D,
    an ``axis`` and a ``length_m`` for a finite (capped) one along any axis."""

    type: Literal["cylinder"]
    center_m: Vec2 | Vec3
    radius_m: Positive
    axis: Vec3 = (0.0, 0.0, 1.0)
    length_m: Positive | None = None


class Box(Strict):
    """An oriented box: full sizes along its own axes, turned by yaw or by roll-pitch-yaw."""

    type: Literal["box"]
    center_m: Vec3
    size_m: tuple[Positive, Positive, Positive]
    yaw_rad: Num = 0.0
    rotation_rpy_rad: Vec3 | None = None


class HalfSpace(Strict):
    """A half-space (wall, floor, ceiling): the solid lies opposite the normal."""

    type: Literal["halfspace"]
    point_m: Vec3
    normal: Vec3


class Capsule(Strict):
    """A capsule: the points within ``radius_m`` of the segment from ``a_m`` to ``b_m``."""

    type: Literal["capsule"]
    a_m: Vec3
    b_m: Vec3
    radius_m: Positive


Obstacle = Annotated[Sphere | Cylinder | Box | HalfSpace | Capsule, Field(discriminator="type")]


class Laser(Strict):
    """The body-mounted laser scanner (used when ``sensing = "laser"``).

    ``preset = "authors"`` starts from the report authors' Gazebo sensor (design §6): a block of
    45 x 90 rays over 2 pi x pi, range 1-4 m, 10 Hz, noise 0.005 m; any key given overrides it.
    """

    preset: Literal["none", "authors"] = "none"
    pattern: Literal["ring", "block"] = "ring"
    horizontal_rays: Annotated[int, Field(ge=1, le=100_000, strict=True)] = 360
    vertical_rays: Annotated[int, Field(ge=1, le=10_000, strict=True)] = 1
    horizontal_fov_rad: Annotated[float, Field(gt=0, le=6.283185307179586 + 1e-12, strict=True)] = (
        6.283185307179586
    )
    vertical_fov_rad: Annotated[float, Field(ge=0, le=3.141592653589793 + 1e-12, strict=True)] = 0.0
    min_range_m: NonNegative = 0.1
    max_range_m: Positive = 10.0
    noise_std_m: NonNegative = 0.0
    dropout_probability: Annotated[float, Field(ge=0, lt=1, strict=True)] = 0.0
    rate_hz: Positive = 10.0
    seed: Annotated[int, Field(ge=0, lt=2**32, strict=True)] = 0
    below_min_range: Literal["ignore", "contact"] = "ignore"
    keep_scans: Annotated[int, Field(ge=0, le=100_000, strict=True)] = 200


class Tolerances(Strict):
    """Goal tolerances for time_to_goal_s and yaw_settle_time_s."""

    goal_m: Positive = 0.1
    goal_yaw_rad: Positive = 0.05


class Limits(Strict):
    """Run guards (design §12): singularity thresholds (design E4), divergence, physical
    plausibility, and the progress window of the trapped test (field guidance)."""

    min_thrust_N: Positive = 1e-3
    min_cos: Annotated[float, Field(gt=0, lt=1, strict=True)] = 1e-3
    divergence_m: Positive = 1e4
    max_speed_mps: Positive = 50.0
    max_tilt_rad: Annotated[float, Field(gt=0, le=3.141592653589793, strict=True)] = 1.5
    max_thrust_to_weight: Positive = 20.0
    max_rate_radps: Positive = 100.0
    progress_window_s: NonNegative = 20.0
    min_progress_m: NonNegative = 0.5
    trap_distance_m: NonNegative = 1.0


class RotorLimits(Strict):
    """Rotor forces clamped to [min_force_N, max_force_N] before the plant (N)."""

    min_force_N: Num = 0.0
    max_force_N: Positive


class HoldReference(Strict):
    """Hold a point."""

    type: Literal["hold"]
    position_m: Vec3
    yaw_rad: Num = 0.0


class LineReference(Strict):
    """A straight line with smooth (snap-continuous) timing."""

    type: Literal["line"]
    start_m: Vec3
    end_m: Vec3
    start_yaw_rad: Num = 0.0
    end_yaw_rad: Num | None = None
    t_start_s: NonNegative = 0.0
    duration_s: Positive


class CircleReference(Strict):
    """A horizontal circle at constant yaw."""

    type: Literal["circle"]
    center_m: Vec3
    radius_m: Positive
    period_s: Positive
    yaw_rad: Num = 0.0
    phase_rad: Num = 0.0
    t_start_s: NonNegative = 0.0


class WaypointsReference(Strict):
    """A C4 piecewise polynomial through waypoints [x, y, z, psi] at given times."""

    type: Literal["waypoints"]
    points: list[tuple[Num, Num, Num, Num]] = Field(min_length=2)
    times_s: list[Num] = Field(min_length=2)


ReferenceSpec = Annotated[
    HoldReference | LineReference | CircleReference | WaypointsReference,
    Field(discriminator="type"),
]
Pole = Num | tuple[Num, Num]


class Tracking(Strict):
    """Tracking mode (eqs. 18–21): a reference and the desired closed-loop poles.

    A pole is a real number or ``[re, im]``; complex poles come in conjugate pairs.
    """

    reference: ReferenceSpec
    poles_position: list[Pole] = Field(default=[-1.0, -1.5, -2.0, -2.5], min_length=4, max_length=4)
    poles_yaw: list[Pole] = Field(default=[-2.0, -3.0], min_length=2, max_length=2)


class Scenario(Strict):
    """One run: see the README's scenario format section."""

    name: str = "custom"
    description: str = ""
    duration_s: Positive = 60.0
    dt_s: Positive = 1e-3
    output_dt_s: Positive = 1e-2
    sensing: Sensing = Sensing.EXACT
    guidance: Guidance = Guidance.FIELD
    vehicle: Vehicle = Vehicle()
    start: Pose
    goal: Pose
    gains: Gains = Gains()
    navigation: Navigation = Navigation()
    obstacles: list[Obstacle] = []
    laser: Laser = Laser()
    tracking: Tracking | None = None
    tolerances: Tolerances = Tolerances()
    limits: Limits = Limits()
    rotor_limits: RotorLimits | None = None

    _vehicle: Any = PrivateAttr(default=None)
    _checked: int = PrivateAttr(default=0)

    def __eq__(self, other: object) -> bool:
        """Equal when every field is (what validation cached is not compared)."""
        return type(other) is type(self) and self.__dict__ == other.__dict__

    __hash__ = Strict.__hash__

    @model_validator(mode="after")
    def _check(self) -> Scenario:
        """The semantic checks (``scenario.checks``), run by every validation."""
        from quadfield.scenario.checks import check_scenario

        self._vehicle = check_scenario(self)
        self._checked = id(self)
        return self

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A new scenario: this one with ``overrides`` applied and validated like ``--set``.

        ``overrides`` maps dotted keys (``"gains.k_a"``, ``"obstacles.0.radius_m"``) to values
        (SI units); raises ``InputError`` naming the key and the problem."""
        from quadfield.scenario.loader import derive

        return derive(self, overrides)


def steps_ratio(numerator: float, denominator: float) -> int | None:
    """``numerator / denominator`` when it is an integer to 1e-9, else None."""
    ratio = numerator / denominator
    if not math.isfinite(ratio):
        return None
    k = round(ratio)
    return k if k >= 1 and math.isclose(ratio, k, rel_tol=1e-9, abs_tol=1e-9) else None
