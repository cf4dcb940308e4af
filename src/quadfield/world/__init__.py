"""Obstacles and worlds."""

from quadfield.world.obstacles import (
    SPHERE,
    VERTICAL_CYLINDER,
    empty_world,
    nearest_obstacle,
    signed_distance,
)

__all__ = ["SPHERE", "VERTICAL_CYLINDER", "empty_world", "nearest_obstacle", "signed_distance"]
