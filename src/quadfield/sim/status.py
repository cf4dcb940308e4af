"""How a run ended: its status and the event that decided it (design §12).

The loop decides both. The first event decides the status: a run that collides and then
diverges ends ``collided``, and ``stopped_by`` says what stopped it. A collision or an
implausible state flags the run and it goes on; a singularity, a divergence or a lack of
progress stops it.
"""

from __future__ import annotations

import math
from enum import IntEnum, StrEnum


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
    scenario's ``[limits]``) before any collision; the run goes on, flagged."""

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
}


def describe_reason(reason: int, value: float, t_s: float) -> str | None:
    """One line for a stop reason with its value and time (s); None for ``Reason.NONE``."""
    if reason == Reason.NONE:
        return None
    text = _REASON_TEXT[Reason(reason)].format(v=value)
    when = f"t = {t_s:.3f} s" if math.isfinite(t_s) else "the end"
    return f"{text} at {when}"
