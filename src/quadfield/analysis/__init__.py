"""Analysis of results: path geometry and comparisons between runs."""

from quadfield.analysis.paths import acceleration, curvature, deviation, sharpest_turn, value_at

__all__ = ["acceleration", "curvature", "deviation", "sharpest_turn", "value_at"]
