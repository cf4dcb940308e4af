"""Analysis of results: path geometry, comparisons between runs, noise bands."""

from quadfield.analysis.noise import band, fast_part, yaw_rate
from quadfield.analysis.paths import acceleration, curvature, deviation, sharpest_turn, value_at

__all__ = [
    "acceleration",
    "band",
    "curvature",
    "deviation",
    "fast_part",
    "sharpest_turn",
    "value_at",
    "yaw_rate",
]
