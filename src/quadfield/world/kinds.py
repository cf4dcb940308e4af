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

# Column offsets of each kind's row (see ``quadfield.world.shapes``): a vector field starts at
# its offset and fills three columns; a scalar field fills one.
SPHERE_CENTER = 0
"""Sphere: centre (3 columns, m)."""
SPHERE_RADIUS = 3
"""Sphere: radius (m)."""
CYLINDER_CENTER = 0
"""Cylinder: centre on the axis (3 columns, m)."""
CYLINDER_AXIS = 3
"""Cylinder: unit axis (3 columns)."""
CYLINDER_RADIUS = 6
"""Cylinder: radius (m)."""
CYLINDER_HALF_LENGTH = 7
"""Cylinder: half length along the axis (m); inf for an infinite cylinder."""
BOX_CENTER = 0
"""Box: centre (3 columns, m)."""
BOX_HALF = 3
"""Box: half extents along its own axes (3 columns, m)."""
BOX_ROTATION = 6
"""Box: rotation box -> world, row-major (9 columns)."""
HALFSPACE_POINT = 0
"""Half-space: a point on the boundary plane (3 columns, m)."""
HALFSPACE_NORMAL = 3
"""Half-space: unit outward normal (3 columns)."""
CAPSULE_A = 0
"""Capsule: first end of the core segment (3 columns, m)."""
CAPSULE_B = 3
"""Capsule: second end of the core segment (3 columns, m)."""
CAPSULE_RADIUS = 6
"""Capsule: radius (m)."""
