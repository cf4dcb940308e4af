"""Worlds: obstacle shapes with exact distance, gradient and ray kernels; generators; importers.

The public names are imported on first use: the shape codes (``quadfield.world.kinds``) come
without the compiler."""

from typing import TYPE_CHECKING

from quadfield._lazy import lazy_exports
from quadfield.world.kinds import BOX, CAPSULE, CYLINDER, HALFSPACE, SPHERE

if TYPE_CHECKING:
    from quadfield.world.obstacles import ObstacleError, empty_world, world_arrays
    from quadfield.world.shapes import cast_ray, distance_to, nearest

__all__ = [
    "BOX",
    "CAPSULE",
    "CYLINDER",
    "HALFSPACE",
    "SPHERE",
    "ObstacleError",
    "cast_ray",
    "distance_to",
    "empty_world",
    "nearest",
    "world_arrays",
]
__getattr__, __dir__ = lazy_exports(
    globals(),
    {
        "cast_ray": "quadfield.world.shapes",
        "distance_to": "quadfield.world.shapes",
        "nearest": "quadfield.world.shapes",
        "ObstacleError": "quadfield.world.obstacles",
        "empty_world": "quadfield.world.obstacles",
        "world_arrays": "quadfield.world.obstacles",
    },
)
