"""The fuzz suite's own truth, checked: the decimal signed distances against closed forms and
against float64 at ordinary sizes, exact at extreme ones; the output checks catch what they
must."""

from __future__ import annotations

import math

import numpy as np
import oracle
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ORDINARY = st.floats(-50, 50, allow_nan=False)
POINTS = st.tuples(ORDINARY, ORDINARY, ORDINARY)
SIZES = st.floats(0.05, 20)
PROPERTY = settings(max_examples=60, deadline=None, derandomize=True, database=None)


def float_distance(obs: dict, p) -> float:
    """A float64 signed distance written the plain way (ordinary sizes only)."""
    p = np.asarray(p, dtype=float)
    kind = obs["type"]
    if kind == "sphere":
        return float(np.linalg.norm(p - obs["center_m"]) - obs["radius_m"])
    if kind == "capsule":
        a, b = np.asarray(obs["a_m"]), np.asarray(obs["b_m"])
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
        return float(np.linalg.norm(p - (a + t * (b - a))) - obs["radius_m"])
    if kind == "halfspace":
        n = np.asarray(obs["normal"])
        return float(np.dot(p - obs["point_m"], n) / np.linalg.norm(n))
    if kind == "box":
        r = np.asarray(oracle.rotation(0.0, 0.0, obs.get("yaw_rad", 0.0)))
        q = np.abs(r.T @ (p - obs["center_m"])) - 0.5 * np.asarray(obs["size_m"])
        return float(np.linalg.norm(np.maximum(q, 0)) + min(q.max(), 0))
    c = np.asarray(obs["center_m"])
    u = np.asarray(obs["axis"]) / np.linalg.norm(obs["axis"])
    w = p - c
    along = float(np.dot(w, u))
    radial = float(np.linalg.norm(w - along * u))
    q = np.array([radial - obs["radius_m"], abs(along) - 0.5 * obs["length_m"]])
    return float(np.linalg.norm(np.maximum(q, 0)) + min(q.max(), 0))


@st.composite
def obstacles(draw):
    kind = draw(st.sampled_from(["sphere", "capsule", "halfspace", "box", "cylinder"]))
    c = list(draw(POINTS))
    if kind == "sphere":
        return {"type": kind, "center_m": c, "radius_m": draw(SIZES)}
    if kind == "capsule":
        b = list(draw(POINTS))
        if np.linalg.norm(np.subtract(b, c)) < 1e-3:
            b[0] += 1.0
        return {"type": kind, "a_m": c, "b_m": b, "radius_m": draw(SIZES)}
    if kind == "halfspace":
        n = list(draw(POINTS))
        if np.linalg.norm(n) < 1e-3:
            n = [0.0, 0.0, 1.0]
        return {"type": kind, "point_m": c, "normal": n}
    if kind == "box":
        return {
            "type": kind,
            "center_m": c,
            "size_m": [draw(SIZES), draw(SIZES), draw(SIZES)],
            "yaw_rad": draw(st.floats(-3, 3)),
        }
    axis = list(draw(POINTS))
    if np.linalg.norm(axis) < 1e-3:
        axis = [0.0, 1.0, 0.0]
    return {
        "type": kind,
        "center_m": c,
        "axis": axis,
        "radius_m": draw(SIZES),
        "length_m": draw(SIZES),
    }


@PROPERTY
@given(obs=obstacles(), p=POINTS)
def test_decimal_distance_matches_float64_at_ordinary_sizes(obs, p):
    distance, spread = oracle.signed_distance(obs, p)
    assert float(distance) == pytest.approx(float_distance(obs, p), abs=1e-9)
    assert float(spread) < 1e-12


@PROPERTY
@given(obs=obstacles(), rows=st.lists(POINTS, min_size=1, max_size=8), limit=st.floats(-2, 5))
def test_float_screening_never_hides_a_close_row(obs, rows, limit):
    """A row the float64 screen lets pass is one the exact decision finds far enough."""
    screened = oracle.screen_rows(obs, np.array(rows, dtype=float), limit)
    assert screened is not None
    for row, maybe in zip(rows, screened, strict=True):
        if not maybe:
            assert oracle.closer_than(obs, row, limit) is False


def test_float_screening_declines_huge_numbers():
    capsule = {
        "type": "capsule",
        "a_m": [1.5, -1e154, 7.0],
        "b_m": [1.5, 1e154, 7.0],
        "radius_m": 0.5,
    }
    assert oracle.screen_rows(capsule, np.zeros((2, 3)), 0.5) is None


def test_capsule_of_1e154_across_the_way_contains_its_axis():
    capsule = {
        "type": "capsule",
        "a_m": [-1e154, 3.5, 7.0],
        "b_m": [1e154, 3.5, 7.0],
        "radius_m": 0.5,
    }
    assert oracle.closer_than(capsule, [1.0, 3.5, 7.0], 0.0) is True
    assert oracle.closer_than(capsule, [1.0, 3.9, 7.0], 0.0) is True
    assert oracle.closer_than(capsule, [1.0, 4.1, 7.0], 0.0) is False
    distance, _ = oracle.signed_distance(capsule, [0.0, 0.0, 7.0])
    assert float(distance) == pytest.approx(3.0)  # float64 overflows squaring 2e154


def test_huge_sphere_is_decided_exactly():
    r = 2.0**515
    sphere = {"type": "sphere", "center_m": [0.0, 0.0, -r], "radius_m": r}
    distance, _ = oracle.signed_distance(sphere, [0.0, 0.0, 7.0])
    assert distance == 7  # the top is exactly 7 m below
    assert oracle.closer_than(sphere, [0.0, 0.0, -1e-100], 0.0) is True
    assert oracle.closer_than(sphere, [3.0, 0.0, 1e-300], 0.0) is False
    assert (
        oracle.closer_than(
            {"type": "sphere", "center_m": [1e308, 0.0, 0.0], "radius_m": 1e308},
            [5e-324, 0.0, 0.0],
            0.0,
        )
        is True
    )


def test_halfspace_with_a_subnormal_normal():
    wall = {"type": "halfspace", "point_m": [3.0, 0.0, 7.0], "normal": [-5e-324, 0.0, 0.0]}
    assert oracle.closer_than(wall, [3.5, 0.0, 7.0], 0.0) is True
    assert oracle.closer_than(wall, [2.5, 0.0, 7.0], 0.0) is False
    assert (
        oracle.signed_distance(
            {"type": "halfspace", "point_m": [0, 0, 0], "normal": [0.0, 0.0, 0.0]}, [1, 1, 1]
        )
        is None
    )


def test_slab_box_and_cylinders():
    slab = {
        "type": "box",
        "center_m": [1.5, 0.0, 7.0],
        "size_m": [0.5, 1e308, 1.7976931348623157e308],
    }
    assert oracle.closer_than(slab, [1.5, 1e300, -1e300], 0.0) is True
    assert oracle.closer_than(slab, [1.8, 0.0, 7.0], 0.0) is False
    turned = dict(slab, yaw_rad=math.pi / 2)
    assert oracle.closer_than(turned, [1e10, 0.1, 7.0], 0.0) is True
    assert oracle.closer_than(turned, [1e200, 0.1, 7.0], 0.0) is None  # the rotation rounds
    assert oracle.closer_than(turned, [0.0, 1.9, 7.0], 0.0) is False
    vertical = {"type": "cylinder", "center_m": [1.5, 0.0], "radius_m": 0.4}
    assert oracle.closer_than(vertical, [1.5, 0.3, -1e308], 0.0) is True
    across = {
        "type": "cylinder",
        "center_m": [1.5, 0.0, 7.0],
        "radius_m": 0.4,
        "axis": [0.0, 5e-324, 0.0],
        "length_m": 1e200,
    }
    assert oracle.closer_than(across, [1.5, 1e199, 7.3], 0.0) is True
    assert oracle.closer_than(across, [1.5, 1e201, 7.0], 0.0) is False


def test_integrity_flags_a_crossing_that_says_completed():
    capsule = {
        "type": "capsule",
        "a_m": [1.5, -1e154, 7.0],
        "b_m": [1.5, 1e154, 7.0],
        "radius_m": 0.5,
    }
    path = np.column_stack([np.linspace(0, 3, 31), np.zeros(31), np.full(31, 7.0)])
    metrics = {"status": "completed", "collided": False, "min_clearance_m": None}
    lies = oracle.integrity_violations([capsule], path, metrics, 0.5)
    assert lies and "collided is false" in lies[0]
    honest = {"status": "collided", "collided": True, "min_clearance_m": -1.0}
    assert oracle.integrity_violations([capsule], path, honest, 0.5) == []
    clear = {"status": "completed", "collided": False, "min_clearance_m": 1e300}
    far = path + np.array([0.0, 10.0, 0.0])
    assert (
        "min_clearance_m"
        in oracle.integrity_violations([dict(capsule, a_m=[1.5, 5.0, 7.0])], far, clear, 0.5)[0]
    )


def test_output_checks():
    assert oracle.message_problem("file.toml: key 'a': bad") is None
    assert oracle.message_problem("a\nb") == "2 lines"
    assert "characters" in oracle.message_problem("x" * 1001)
    assert "control" in oracle.message_problem("name \x1b[31m")
    assert "placeholder" in oracle.message_problem("its length {norm:.3g} must lie in [{low:g}, 1]")
    assert oracle.message_problem("scenario '{name}{0}': got {'a': 1}") is None
    assert oracle.nonfinite_json('{"a": 1.0, "b": null}') is None
    assert oracle.nonfinite_json('{"a": NaN}')
    assert oracle.nonfinite_json('{"a": [1e999]}')
    csv = "t,x,rho\n0,1,inf\n"
    assert oracle.nonfinite_csv(csv, {"rho"}) is None
    assert "rho" in oracle.nonfinite_csv(csv, set())
    assert "x" in oracle.nonfinite_csv("t,x,rho\n0,nan,1\n", {"rho"})
