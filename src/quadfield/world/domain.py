"""The world's numeric domain (design §9): the bounds every length, size, direction, time and
rate of a scenario, a generator or an imported world must respect. Plain constants.

The shape kernels (``world.shapes``) compute in float64. Their error, measured against 60-digit
arithmetic, is about 6e-16 times the magnitude of the coordinates involved, and they overflow
(an obstacle's distance becomes inf or NaN, so it vanishes) from about 1e153 m. Within
``WORLD_LIMIT_M`` every distance, gradient and ray is accurate to about 1e-9 m, so no obstacle
can vanish and no start is taken for "inside" by rounding.
"""

WORLD_LIMIT_M = 1e6
"""Largest absolute value of any coordinate (obstacle centres, points, ends, start, goal,
reference points, generator regions) and of any size (radius, full size, length) (m)."""
MIN_SIZE_M = 1e-6
"""Smallest obstacle size (radius, full size, length) (m): its square stays far above the
rounding of a coordinate at the limit, so a ray can still hit it."""
MIN_DIRECTION = 1e-6
"""Smallest length of an axis or normal vector (it is normalised; dimensionless)."""
MAX_DIRECTION = WORLD_LIMIT_M
"""Largest length of an axis or normal vector (dimensionless)."""
MAX_DIVERGENCE_M = 10 * WORLD_LIMIT_M
"""Largest ``limits.divergence_m`` (m): a run stops before its position leaves the domain by
more than this."""
MAX_TIME_S = 1e7
"""Longest time of a scenario (durations, steps, periods, windows) (s): ``MAX_STEPS`` steps of
the largest ``dt_s``."""
MAX_RATE = 1e6
"""Largest gain, pole (rad/s), speed (m/s), angular rate (rad/s), force (N), sample rate (Hz)
and thrust-to-weight ratio: products of a few of them stay far below float64's range."""
MAX_FORCE_N = 1e12
"""Largest rotor force of a clamp (N): far above what any run asks of its rotors (the report's
vehicle asks for about 1e6 N, erratum E2), so a loose clamp stays possible."""
MIN_RATE_HZ = 1e-6
"""Smallest sample rate (Hz): one scan in about eleven days."""
MAX_ANGLE_RAD = 100.0
"""Largest absolute angle (rad) (yaw, roll-pitch-yaw, phase): wrapping stays exact."""
