"""How a run ended: its status and the event that decided it (design §12).

The loop decides both. The first event decides the status: a run that collides and then
diverges ends ``collided``, and ``stopped_by`` says what stopped it. A collision or an
implausible state flags the run and it goes on; a singularity, a divergence (the position
beyond ``limits.divergence_m``, any state ``DIVERGENCE_FACTOR`` times beyond its
plausibility limit, or a non-finite number), a lack of progress or an interruption stops
it. Every stored row is finite: a row that is not is not stored, and the run stops there.
"""

from __future__ import annotations

import math
from enum import IntEnum, StrEnum

from quadfield.sim.signals import TRAJECTORY_COLUMNS


class Status(IntEnum):
    """The status of a run (the ``status`` metric is its lower-case name)."""

    COMPLETED = 0
    """Ran its whole duration (reached the goal or not) without any event below."""
    COLLIDED = 1
    """The bounding sphere touched an obstacle (rho <= 0) at some time."""
    SINGULAR = 2
    """Feedback linearization hit a singularity guard (U1, cos(phi), cos(theta)); stopped."""
    DIVERGED = 3
    """The state left the finite numbers or the divergence radius; stopped."""
    TRAPPED = 4
    """Field guidance made no progress toward the goal far from it (a local minimum, a
    circle, an oscillation; stopped), or came to rest away from it at the end."""
    IMPLAUSIBLE = 5
    """The vehicle left physical plausibility (speed, tilt, thrust or body rate beyond the
    scenario's ``[limits]``) before any collision; the run goes on, flagged (and stops,
    diverged, if it goes ``DIVERGENCE_FACTOR`` times beyond)."""
    INTERRUPTED = 6
    """Stopped on request (Ctrl-C) before its duration, with nothing else decided before."""

    @property
    def label(self) -> str:
        """The status as written in metrics and tables ("completed", ...)."""
        return self.name.lower()


class Plant(StrEnum):
    """The plants ``simulate`` can fly."""

    MODEL = "model"
    """Eq. (4) driven by the feedback-linearizing controller."""
    CHAIN = "chain"
    """The ideal integrator chains x^(4) = v, psi'' = v4 (the report's fig. 6)."""
    MUJOCO = "mujoco"
    """The MuJoCo physics engine steps the rigid body; the controller is sampled every
    ``dt_s`` with its inputs held (``physics.mujoco_plant``, design §5.3)."""


class Reason(IntEnum):
    """The event that stopped a run (or decided its status), with a value and a time."""

    NONE = 0
    """Nothing: the run lasted its duration."""
    THRUST_GUARD = 1
    """U1 fell to the guard ``limits.min_thrust_N`` (value: U1 in N)."""
    ROLL_GUARD = 2
    """|cos(phi)| fell to the guard ``limits.min_cos`` (value: cos(phi))."""
    PITCH_GUARD = 3
    """|cos(theta)| fell to the guard ``limits.min_cos`` (value: cos(theta))."""
    NOT_FINITE = 4
    """A state became NaN or infinite."""
    TOO_FAR = 5
    """The position left ``limits.divergence_m`` (value: distance from the origin, m)."""
    SPEED = 6
    """The speed passed ``limits.max_speed_mps`` (value: m/s)."""
    TILT = 7
    """|roll| or |pitch| passed ``limits.max_tilt_rad`` (value: rad)."""
    THRUST = 8
    """U1 passed ``limits.max_thrust_N`` (value: N)."""
    RATE = 9
    """A body rate passed ``limits.max_rate_radps`` (value: rad/s)."""
    NO_PROGRESS = 10
    """No approach of ``limits.min_progress_m`` toward the goal over a progress window
    (value: distance to the goal, m)."""
    STOPPED_AWAY = 11
    """Came to rest away from the goal at the end (value: distance to the goal, m)."""
    COLLISION = 12
    """The bounding sphere touched an obstacle (value: rho, m)."""
    SPEED_DIVERGED = 13
    """The speed passed ``DIVERGENCE_FACTOR`` times ``limits.max_speed_mps`` (m/s)."""
    TILT_DIVERGED = 14
    """|roll| or |pitch| passed ``DIVERGENCE_FACTOR`` times ``limits.max_tilt_rad`` (rad)."""
    THRUST_DIVERGED = 15
    """|U1| passed ``DIVERGENCE_FACTOR`` times ``limits.max_thrust_N`` (N)."""
    RATE_DIVERGED = 16
    """A body rate passed ``DIVERGENCE_FACTOR`` times ``limits.max_rate_radps`` (rad/s)."""
    INTERRUPTED = 17
    """Stopped on request (Ctrl-C; value: the time reached, s)."""
    NOT_FINITE_OUTPUT = 18
    """A stored signal (an input, a rotor force) became NaN or infinite; the row was not
    stored (value: the column index)."""


DIVERGENCE_FACTOR = 1000.0
"""A state this many times beyond its plausibility limit (speed, tilt, thrust, body rate;
the larger of the scenario's limit and its default) has diverged: the run stops there,
before the numbers overflow."""


_REASON_TEXT = {
    Reason.THRUST_GUARD: "thrust U1 = {v:.4g} N at the singularity guard limits.min_thrust_N",
    Reason.ROLL_GUARD: "cos(roll) = {v:.4g} at the singularity guard limits.min_cos",
    Reason.PITCH_GUARD: "cos(pitch) = {v:.4g} at the singularity guard limits.min_cos",
    Reason.NOT_FINITE: "the state became non-finite",
    Reason.TOO_FAR: "{v:.4g} m from the origin, beyond limits.divergence_m",
    Reason.SPEED: "speed {v:.4g} m/s beyond limits.max_speed_mps",
    Reason.TILT: "tilt {v:.4g} rad beyond limits.max_tilt_rad",
    Reason.THRUST: "thrust {v:.4g} N beyond limits.max_thrust_N",
    Reason.RATE: "body rate {v:.4g} rad/s beyond limits.max_rate_radps",
    Reason.NO_PROGRESS: "no progress toward the goal over limits.progress_window_s, "
    "{v:.4g} m from it",
    Reason.STOPPED_AWAY: "came to rest {v:.4g} m from the goal",
    Reason.COLLISION: "the bounding sphere touched an obstacle (rho = {v:.4g} m)",
    Reason.SPEED_DIVERGED: "speed {v:.4g} m/s, past its divergence bound (design §12)",
    Reason.TILT_DIVERGED: "tilt {v:.4g} rad, past its divergence bound (design §12)",
    Reason.THRUST_DIVERGED: "thrust {v:.4g} N, past its divergence bound (design §12)",
    Reason.RATE_DIVERGED: "body rate {v:.4g} rad/s, past its divergence bound (design §12)",
    Reason.INTERRUPTED: "interrupted",
    Reason.NOT_FINITE_OUTPUT: "the signal {name} became non-finite (that row is not stored)",
}


def describe_reason(reason: int, value: float, t_s: float) -> str | None:
    """One line for a stop reason with its value and time (s); None for ``Reason.NONE``."""
    if reason == Reason.NONE:
        return None
    name = ""
    if reason == Reason.NOT_FINITE_OUTPUT and 0 <= value < len(TRAJECTORY_COLUMNS):
        name = TRAJECTORY_COLUMNS[int(value)]
    text = _REASON_TEXT[Reason(reason)].format(v=value, name=name)
    when = f"t = {t_s:.3f} s" if math.isfinite(t_s) else "the end"
    return f"{text} at {when}"
