"""Scenario obstacles as world rows: models and plain dicts agree, and impossible geometry is an
``ObstacleError`` that carries the obstacle's index and the problem."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import quadfield
from quadfield.world import ObstacleError, world_arrays
from quadfield.world.obstacles import describe
from quadfield.world.shapes import distance_to

DICTS = [
    {"type": "sphere", "center_m": [4.0, 4.0, 8.0], "radius_m": 1.0},
    {"type": "cylinder", "center_m": [3.0, 5.0], "radius_m": 1.0},
    {
        "type": "cylinder",
        "center_m": [10.0, 2.0, 6.0],
        "radius_m": 0.3,
        "axis": [1.0, 0.0, 0.0],
        "length_m": 4.0,
    },
    {"type": "box", "center_m": [12.0, 9.0, 7.0], "size_m": [2.0, 1.0, 3.0], "yaw_rad": 0.3},
    {
        "type": "box",
        "center_m": [-3.0, 9.0, 7.0],
        "size_m": [2.0, 1.0, 3.0],
        "rotation_rpy_rad": [0.1, -0.2, 0.3],
    },
    {"type": "halfspace", "point_m": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
    {"type": "capsule", "a_m": [15.0, 15.0, 5.0], "b_m": [15.0, 17.0, 9.0], "radius_m": 0.4},
]


def scenario_with(obstacles):
    return quadfield.load_scenario(
        "report-sim1", [f"obstacles={_toml(obstacles)}", "start.position_m=[0, -5, 20]"]
    )


def _toml(value) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def test_dicts_give_the_rows_of_the_scenario_models():
    models = scenario_with(DICTS).obstacles
    kinds_m, data_m = world_arrays(models)
    kinds_d, data_d = world_arrays(DICTS)
    np.testing.assert_array_equal(kinds_d, kinds_m)
    assert data_d.tobytes() == data_m.tobytes()


def test_dict_rows_measure_the_distances_of_the_shapes():
    """Independent closed forms at one point for the simple shapes."""
    kinds, data = world_arrays(DICTS)
    p = np.array([1.0, 2.0, 3.0])
    dist = distance_to.py_func
    assert dist(kinds, data, 0, *p)[0] == pytest.approx(np.linalg.norm(p - [4, 4, 8]) - 1.0)
    assert dist(kinds, data, 1, *p)[0] == pytest.approx(math.hypot(1 - 3, 2 - 5) - 1.0)
    assert dist(kinds, data, 5, *p)[0] == pytest.approx(3.0)
    # the yawed box seen from a point straight out along its own x axis: 5 m past the face
    c, psi = np.array([12.0, 9.0, 7.0]), 0.3
    out = c + (1.0 + 5.0) * np.array([math.cos(psi), math.sin(psi), 0.0])
    assert dist(kinds, data, 3, *out)[0] == pytest.approx(5.0)


def test_describe_reads_dicts_like_models():
    models = scenario_with(DICTS[:2]).obstacles
    assert (
        describe(DICTS[0]) == describe(models[0]) == "sphere center_m [4.0, 4.0, 8.0], radius_m 1.0"
    )
    assert describe(DICTS[1]).startswith("cylinder center_m [3.0, 5.0], radius_m 1.0")


@pytest.mark.parametrize(
    ("index", "bad", "problem"),
    [
        (1, {"type": "sphere", "center_m": [0, 0, 0], "radius_m": -1.0}, "sphere radius"),
        (2, {"type": "box", "center_m": [0, 0, 0], "size_m": [1, 0, 1]}, "half_extents"),
        (0, {"type": "halfspace", "point_m": [0, 0, 0], "normal": [0, 0, 0]}, "non-zero"),
        (3, {"type": "cone", "center_m": [0, 0, 0]}, "unknown obstacle type 'cone'"),
        (1, {"type": "sphere", "center_m": [0, 0, 0]}, "a sphere needs 'radius_m'"),
        (1, {"center_m": [0, 0, 0]}, "no 'type'"),
        (
            2,
            {"type": "cylinder", "center_m": [1, 2], "radius_m": 1, "length_m": 2},
            "needs a 3D center_m",
        ),
        (
            1,
            {
                "type": "box",
                "center_m": [0, 0, 0],
                "size_m": [1, 1, 1],
                "yaw_rad": 0.1,
                "rotation_rpy_rad": [0, 0, 0.1],
            },
            "not both",
        ),
    ],
)
def test_impossible_geometry_is_an_obstacle_error_with_index_and_problem(index, bad, problem):
    obstacles = [*DICTS[:index], bad, *DICTS[:2]]
    with pytest.raises(ObstacleError) as info:
        world_arrays(obstacles)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.index == index and type(err.index) is int
    assert problem in err.problem
    assert str(err) == f"obstacle {index}: {err.problem}"
    again = pickle.loads(pickle.dumps(err))
    assert (type(again), again.index, again.problem, str(again)) == (
        ObstacleError,
        err.index,
        err.problem,
        str(err),
    )


def test_the_first_bad_obstacle_is_named():
    bad = {"type": "sphere", "center_m": [0, 0, 0], "radius_m": 0.0}
    with pytest.raises(ObstacleError) as info:
        world_arrays([DICTS[0], bad, bad])
    assert info.value.index == 1


def test_empty_list():
    kinds, data = world_arrays([])
    assert kinds.shape == (0,) and data.shape == (0, 16)
