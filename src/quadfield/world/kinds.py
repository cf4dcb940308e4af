"""Obstacle shape codes and the world-array row width (see ``quadfield.world.shapes`` for the
row layouts). Plain constants: importing them loads nothing else."""

SPHERE = 0
CYLINDER = 1
BOX = 2
HALFSPACE = 3
CAPSULE = 4
ROW = 16
"""Columns of one obstacle row in a world array ``data`` (n, ROW)."""
KIND_NAMES = {
    SPHERE: "sphere",
    CYLINDER: "cylinder",
    BOX: "box",
    HALFSPACE: "halfspace",
    CAPSULE: "capsule",
}
"""Shape name of each kind code."""
