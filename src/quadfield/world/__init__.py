"""Worlds: obstacle shapes with exact distance, gradient and ray kernels; generators; importers."""

from quadfield.world.obstacles import (
    BOX,
    CAPSULE,
    CYLINDER,
    HALFSPACE,
    SPHERE,
    cast_ray,
    distance_to,
    empty_world,
    nearest,
    world_arrays,
)

__all__ = [
    "BOX",
    "CAPSULE",
    "CYLINDER",
    "HALFSPACE",
    "SPHERE",
    "cast_ray",
    "distance_to",
    "empty_world",
    "nearest",
    "world_arrays",
]
