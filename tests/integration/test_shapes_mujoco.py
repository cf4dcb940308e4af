"""Ray casting (world.shapes) against an independent implementation: MuJoCo's ray functions.

Random spheres, finite cylinders, rotated boxes, capsules and a floor plane go into an MJCF
model (all static geoms of the world body, in the same order as our world, so MuJoCo's geom id
is our index). ``mujoco.mj_multiRay`` and ``mujoco.mj_ray`` then cast thousands of rays from
points outside every obstacle, and their first hits must match ``cast_ray``.

MuJoCo computes in float64 with formulas of its own (``b*b - a*c`` discriminants, face-by-face
box tests, local frames from the compiled quaternions), so the two agree to rounding: within
1e-9 m here (the observed difference is about 1e-13 m). Where the semantics differ on purpose
the tests say so:

- From inside a geom MuJoCo reports the distance to the way out; ``ray_distance`` reports 0.
- A MuJoCo plane only reflects rays arriving at its front (+z) side; from behind it is
  invisible, while our half-space reports 0 (the origin is inside the solid).
- A plane of size ``0 0 s`` is infinite for ray casting, like the half-space.
- ``mj_multiRay``'s cutoff only culls geoms by their bounding volume: a plane is never culled,
  so a returned distance may exceed the cutoff; ``cast_ray`` never returns a hit beyond
  ``max_range``. Filtering MuJoCo's distances to ``<= cutoff`` makes the two agree.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadfield.world.shapes import (
    BOX,
    CAPSULE,
    CYLINDER,
    HALFSPACE,
    SPHERE,
    bounding_sphere,
    cast_ray,
    distance_to,
    nearest,
    ray_distance,
    row_for_box,
    row_for_capsule,
    row_for_cylinder,
    row_for_halfspace,
    row_for_sphere,
    world_from_shapes,
)

mujoco = pytest.importorskip("mujoco")

TOL_M = 1e-9
"""Largest accepted difference between MuJoCo's hit distance and ours (m)."""
NORMAL_TOL = 1e-9
"""Largest accepted difference between MuJoCo's hit normal and our gradient at the hit."""


def numbers(values) -> str:
    """Floats for MJCF, written so that they read back exactly."""
    return " ".join(repr(float(v)) for v in values)


def rotation_from_quat(q) -> np.ndarray:
    """Rotation matrix (3, 3) of the unit quaternion q = (w, x, y, z) (MuJoCo's order)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_scene(rng, n_each: int):
    """Our world and the matching MJCF: n_each of every bounded kind, then the floor z = 0."""
    shapes, geoms = [], []
    for _ in range(n_each):
        for kind in (SPHERE, CYLINDER, BOX, CAPSULE):
            c = np.array([*rng.uniform(-8.0, 8.0, 2), rng.uniform(0.5, 5.0)])
            if kind == SPHERE:
                r = rng.uniform(0.2, 1.2)
                shapes.append(row_for_sphere(c, r))
                geoms.append(f'<geom type="sphere" pos="{numbers(c)}" size="{numbers([r])}"/>')
            elif kind == CYLINDER:
                axis = rng.normal(size=3)
                axis /= np.linalg.norm(axis)
                r, half = rng.uniform(0.1, 0.8), rng.uniform(0.2, 2.0)
                shapes.append(row_for_cylinder(c, axis, r, half))
                geoms.append(
                    f'<geom type="cylinder" pos="{numbers(c)}" zaxis="{numbers(axis)}" '
                    f'size="{numbers([r, half])}"/>'
                )
            elif kind == BOX:
                q = rng.normal(size=4)
                q /= np.linalg.norm(q)
                half = rng.uniform(0.1, 1.5, 3)
                shapes.append(row_for_box(c, half, rotation_from_quat(q)))
                geoms.append(
                    f'<geom type="box" pos="{numbers(c)}" quat="{numbers(q)}" '
                    f'size="{numbers(half)}"/>'
                )
            else:
                b = c + rng.normal(size=3)
                r = rng.uniform(0.1, 0.8)
                shapes.append(row_for_capsule(c, b, r))
                geoms.append(
                    f'<geom type="capsule" fromto="{numbers([*c, *b])}" size="{numbers([r])}"/>'
                )
    shapes.append(row_for_halfspace((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
    geoms.append('<geom type="plane" pos="0 0 0" size="0 0 1"/>')
    xml = "<mujoco><worldbody>" + "".join(geoms) + "</worldbody></mujoco>"
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return world_from_shapes(shapes), model, data


def outside_points(rng, kinds, data, n: int, margin: float = 0.05) -> np.ndarray:
    """n random points in the scene's region, each at least ``margin`` (m) from every
    obstacle."""
    points = []
    while len(points) < n:
        p = np.array([*rng.uniform(-10.0, 10.0, 2), rng.uniform(0.05, 7.0)])
        if nearest(kinds, data, *p)[1] > margin:
            points.append(p)
    return np.array(points)


def unit_vectors(rng, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(2024)
    (kinds, data), model, mj_data = random_scene(rng, n_each=12)
    return kinds, data, model, mj_data


def test_mujoco_model_holds_our_geometry(scene):
    """The compiled model places the geoms where our rows say (same order, same frames)."""
    kinds, data, model, mj_data = scene
    assert model.ngeom == len(kinds)
    for i, kind in enumerate(kinds):
        pos, mat = mj_data.geom_xpos[i], mj_data.geom_xmat[i].reshape(3, 3)
        if kind == SPHERE:
            np.testing.assert_allclose(pos, data[i, 0:3], atol=1e-15)
        elif kind == CYLINDER:
            np.testing.assert_allclose(pos, data[i, 0:3], atol=1e-15)
            np.testing.assert_allclose(mat[:, 2], data[i, 3:6], atol=1e-15)
        elif kind == BOX:
            np.testing.assert_allclose(mat, data[i, 6:15].reshape(3, 3), atol=1e-15)
        elif kind == CAPSULE:
            np.testing.assert_allclose(pos, 0.5 * (data[i, 0:3] + data[i, 3:6]), atol=1e-15)


def test_multi_ray_first_hits_match(scene):
    kinds, data, model, mj_data = scene
    rng = np.random.default_rng(7)
    origins = outside_points(rng, kinds, data, 40)
    n_rays = 250
    geomid = np.zeros(n_rays, dtype=np.int32)
    dist = np.zeros(n_rays)
    normal = np.zeros(3 * n_rays)
    hits = misses = 0
    worst = 0.0
    for o in origins:
        dirs = unit_vectors(rng, n_rays)
        mujoco.mj_multiRay(
            model, mj_data, o, dirs.ravel(), None, 1, -1, geomid, dist, normal, n_rays, 1e10
        )
        for j, d in enumerate(dirs):
            t, index = cast_ray(kinds, data, *o, *d, math.inf)
            if geomid[j] < 0:
                assert dist[j] == -1.0
                assert index == -1 and t == math.inf, (o, d, t, index)
                misses += 1
                continue
            assert index == geomid[j], (o, d, t, index, dist[j], geomid[j])
            assert abs(t - dist[j]) <= TOL_M, (o, d, t, dist[j])
            worst = max(worst, abs(t - dist[j]))
            hit = o + t * d
            g = np.array(distance_to(kinds, data, index, *hit)[1:])
            np.testing.assert_allclose(g, normal[3 * j : 3 * j + 3], atol=NORMAL_TOL)
            hits += 1
    assert hits > 3000 and misses > 1000  # both outcomes well represented
    assert worst < 1e-11  # in practice MuJoCo and we differ only by rounding


def test_single_rays_match(scene):
    kinds, data, model, mj_data = scene
    rng = np.random.default_rng(8)
    origins = outside_points(rng, kinds, data, 1500)
    dirs = unit_vectors(rng, len(origins))
    geomid = np.zeros(1, dtype=np.int32)
    kinds_hit = set()
    for o, d in zip(origins, dirs, strict=True):
        mj_t = mujoco.mj_ray(model, mj_data, o, d, None, 1, -1, geomid)
        t, index = cast_ray(kinds, data, *o, *d, math.inf)
        if mj_t < 0:
            assert index == -1 and geomid[0] == -1
            continue
        assert index == geomid[0]
        assert abs(t - mj_t) <= TOL_M
        kinds_hit.add(int(kinds[index]))
    assert kinds_hit == {SPHERE, CYLINDER, BOX, CAPSULE, HALFSPACE}


def test_per_obstacle_distances_match(scene):
    """Each obstacle alone (the others excluded by geom group), with rays aimed at points in
    and around its bounding sphere: every kind is compared many times, hits and near misses,
    including parts hidden behind other obstacles in the whole scene."""
    kinds, data, model, mj_data = scene
    rng = np.random.default_rng(9)
    origins = outside_points(rng, kinds, data, 60)
    geomid = np.zeros(1, dtype=np.int32)
    groups = np.zeros(6, dtype=np.uint8)
    groups[1] = 1
    hits = {k: 0 for k in (SPHERE, CYLINDER, BOX, CAPSULE, HALFSPACE)}
    misses = dict.fromkeys(hits, 0)
    try:
        for i in range(model.ngeom):
            model.geom_group[:] = 0
            model.geom_group[i] = 1  # only obstacle i is in the enabled group
            cx, cy, cz, radius = bounding_sphere(kinds, data, i)
            if math.isinf(radius):
                dirs = unit_vectors(rng, len(origins))
            else:
                spread = 1.3 * radius * rng.uniform(0, 1, (len(origins), 1)) ** (1 / 3)
                targets = np.array([cx, cy, cz]) + spread * unit_vectors(rng, len(origins))
                dirs = targets - origins
                dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            for o, d in zip(origins, dirs, strict=True):
                mj_t = mujoco.mj_ray(model, mj_data, o, d, groups, 1, -1, geomid)
                t = ray_distance(kinds, data, i, *o, *d)
                if mj_t < 0:
                    assert t == math.inf, (i, o, d, t)
                    misses[int(kinds[i])] += 1
                else:
                    assert geomid[0] == i
                    assert abs(t - mj_t) <= TOL_M, (i, o, d, t, mj_t)
                    hits[int(kinds[i])] += 1
    finally:
        model.geom_group[:] = 0
    assert min(hits.values()) > 25
    assert min(misses[k] for k in (SPHERE, CYLINDER, BOX, CAPSULE)) > 25


def test_cutoff_and_max_range_agree_after_filtering(scene):
    kinds, data, model, mj_data = scene
    rng = np.random.default_rng(10)
    n_rays = 200
    geomid = np.zeros(n_rays, dtype=np.int32)
    dist = np.zeros(n_rays)
    beyond_cutoff = 0
    for o in outside_points(rng, kinds, data, 20):
        dirs = unit_vectors(rng, n_rays)
        for max_range in (1.0, 4.0, 10.0):
            mujoco.mj_multiRay(
                model, mj_data, o, dirs.ravel(), None, 1, -1, geomid, dist, None, n_rays, max_range
            )
            for j, d in enumerate(dirs):
                t, index = cast_ray(kinds, data, *o, *d, max_range)
                if 0.0 <= dist[j] <= max_range:
                    assert index == geomid[j]
                    assert abs(t - dist[j]) <= TOL_M
                else:
                    beyond_cutoff += dist[j] > max_range
                    assert (t, index) == (math.inf, -1)
    assert beyond_cutoff > 0  # MuJoCo does report hits beyond the cutoff (the plane)


def test_documented_differences_from_mujoco():
    (kinds, data), model, mj_data = random_scene(np.random.default_rng(0), n_each=1)
    geomid = np.zeros(1, dtype=np.int32)
    # an infinite plane: hit a million metres away
    o, d = np.array([1e6, -5e5, 2.0]), np.array([0.0, 0.0, -1.0])
    assert mujoco.mj_ray(model, mj_data, o, d, None, 1, -1, geomid) == pytest.approx(2.0)
    assert geomid[0] == len(kinds) - 1
    assert ray_distance(kinds, data, len(kinds) - 1, *o, *d) == pytest.approx(2.0)
    # below the floor: invisible to MuJoCo from behind, inside the half-space for us
    o = np.array([50.0, 50.0, -1.0])
    for d in (np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0])):
        assert mujoco.mj_ray(model, mj_data, o, d, None, 1, -1, geomid) == -1.0
        assert ray_distance(kinds, data, len(kinds) - 1, *o, *d) == 0.0
    # inside a sphere: MuJoCo gives the way out, we give 0
    sphere = int(np.flatnonzero(kinds == SPHERE)[0])
    centre, radius = data[sphere, 0:3], data[sphere, 3]
    d = np.array([1.0, 0.0, 0.0])
    groups = np.zeros(6, dtype=np.uint8)
    groups[1] = 1
    model.geom_group[:] = 0
    model.geom_group[sphere] = 1
    assert mujoco.mj_ray(model, mj_data, centre, d, groups, 1, -1, geomid) == pytest.approx(radius)
    assert ray_distance(kinds, data, sphere, *centre, *d) == 0.0
