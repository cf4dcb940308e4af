"""RotorPy JSON worlds: blocks become boxes, bounds become halfspaces, bad files are refused
with a message naming the file and the JSON path."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadfield.scenario import toml_writer
from quadfield.world.rotorpy import bounds_as_halfspaces, box_from_extents, load_rotorpy_world

DATA = Path(__file__).resolve().parent.parent / "data"
PROPERTY = settings(
    max_examples=80,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def corners(box: dict) -> list[float]:
    """[xmin, xmax, ymin, ymax, zmin, zmax] (m) of an axis-aligned box dict."""
    assert box["yaw_rad"] == 0.0
    out = []
    for c, s in zip(box["center_m"], box["size_m"], strict=True):
        out += [c - 0.5 * s, c + 0.5 * s]
    return out


def inside_halfspace_solid(plane: dict, point) -> bool:
    """Whether ``point`` is strictly in the solid side (opposite the normal)."""
    offset = np.asarray(point, dtype=float) - np.asarray(plane["point_m"])
    return float(np.dot(offset, plane["normal"])) < 0.0


def write(tmp_path: Path, data, name: str = "world.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


# --- good files ------------------------------------------------------------------------------


def test_blocks_become_boxes():
    boxes = load_rotorpy_world(DATA / "rotorpy_small.json")
    assert boxes == [
        {
            "type": "box",
            "center_m": [1.5, -1.0, 2.0],
            "size_m": [1.0, 4.0, 4.0],
            "yaw_rad": 0.0,
        },
        {
            "type": "box",
            "center_m": [4.75, 1.0, 1.5],
            "size_m": [1.5, 2.0, 3.0],
            "yaw_rad": 0.0,
        },
        {
            "type": "box",
            "center_m": [6.5, -0.75, 3.75],
            "size_m": [1.0, 0.5, 2.5],
            "yaw_rad": 0.0,
        },
    ]
    for box in boxes:
        assert all(type(v) is float for v in (*box["center_m"], *box["size_m"], box["yaw_rad"]))


def test_string_path_and_path_object_agree():
    path = DATA / "rotorpy_small.json"
    assert load_rotorpy_world(str(path)) == load_rotorpy_world(path)


def test_a_world_without_blocks_has_no_obstacles():
    assert load_rotorpy_world(DATA / "rotorpy_empty.json") == []
    assert len(load_rotorpy_world(DATA / "rotorpy_empty.json", include_bounds=True)) == 6


def test_include_bounds_appends_six_halfspaces():
    obstacles = load_rotorpy_world(DATA / "rotorpy_small.json", include_bounds=True)
    assert [o["type"] for o in obstacles] == ["box"] * 3 + ["halfspace"] * 6
    assert obstacles[3:] == bounds_as_halfspaces({"extents": [-2.0, 8.0, -4.0, 4.0, 0.0, 5.0]})


def test_obstacles_round_trip_through_toml():
    obstacles = load_rotorpy_world(DATA / "rotorpy_small.json", include_bounds=True)
    data = {"name": "rotorpy", "obstacles": obstacles}
    assert tomllib.loads(toml_writer.dumps(data)) == data


def test_obstacles_load_as_a_scenario(tmp_path):
    """An imported world, boxes and bounding halfspaces, is a valid scenario."""
    import quadfield

    obstacles = load_rotorpy_world(DATA / "rotorpy_small.json", include_bounds=True)
    data = {
        "name": "rotorpy-small",
        "start": {"position_m": [-1.0, 3.0, 2.5]},
        "goal": {"position_m": [7.0, 3.0, 2.5]},
        "obstacles": obstacles,
    }
    path = tmp_path / "rotorpy.toml"
    path.write_text(toml_writer.dumps(data))
    scenario = quadfield.load_scenario(str(path))
    assert [o.type for o in scenario.obstacles] == ["box"] * 3 + ["halfspace"] * 6


# --- bounds as halfspaces --------------------------------------------------------------------


def test_bounds_halfspaces_face_the_free_space():
    extents = [-2.0, 8.0, -4.0, 4.0, 0.0, 5.0]
    planes = bounds_as_halfspaces({"extents": extents})
    assert len(planes) == 6
    normals = [p["normal"] for p in planes]
    assert normals == [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],  # the floor at zmin: solid below, normal up
        [0.0, 0.0, -1.0],  # the ceiling at zmax: solid above, normal down
    ]
    floor, ceiling = planes[4], planes[5]
    assert floor["point_m"] == [3.0, 0.0, 0.0]
    assert ceiling["point_m"] == [3.0, 0.0, 5.0]
    for plane in planes:
        assert set(plane) == {"type", "point_m", "normal"} and plane["type"] == "halfspace"
        assert not inside_halfspace_solid(plane, [3.0, 0.0, 2.5])  # the centre is free
    # just outside each face lies in that face's solid, and only that one
    outside = [(-2.1, 0, 2), (8.1, 0, 2), (3, -4.1, 2), (3, 4.1, 2), (3, 0, -0.1), (3, 0, 5.1)]
    for i, point in enumerate(outside):
        solid = [inside_halfspace_solid(p, point) for p in planes]
        assert solid == [j == i for j in range(6)]


def test_bounds_accept_the_bare_extents_list():
    extents = [0, 10, 0, 10, 0, 4]
    assert bounds_as_halfspaces(extents) == bounds_as_halfspaces({"extents": extents})


@pytest.mark.parametrize(
    ("bounds", "match"),
    [
        ({"extents": [0, 1, 0, 1, 0]}, "bounds.extents.*expected 6 numbers"),
        ({"extent": [0, 1, 0, 1, 0, 1]}, "bounds.extents.*missing"),
        ([0, 1, 1, 0, 0, 1], "bounds.extents.*ymin 1.0 m is greater than ymax 0.0 m"),
        ([0, 1, 0, 1, 0, math.inf], r"bounds.extents\[5\].*not finite"),
        ("0 1 0 1 0 1", "bounds.extents.*expected a list"),
    ],
)
def test_bad_bounds(bounds, match):
    with pytest.raises(ValueError, match=match):
        bounds_as_halfspaces(bounds)


# --- malformed files -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("fixture", "key", "problem"),
    [
        ("rotorpy_bad_length.json", "blocks[3].extents", "expected 6 numbers, got 5"),
        ("rotorpy_min_above_max.json", "blocks[1].extents", "ymin 5.0 m is greater than ymax"),
        ("rotorpy_nan.json", "blocks[0].extents[4]", "nan is not finite"),
        ("rotorpy_missing_extents.json", "blocks[1].extents", "missing"),
        ("rotorpy_no_bounds.json", "bounds", "missing"),
        ("rotorpy_bad_bounds.json", "bounds.extents", "zero size along z"),
        ("rotorpy_not_json.json", None, "not JSON"),
    ],
)
def test_malformed_fixtures(fixture, key, problem):
    path = DATA / fixture
    with pytest.raises(ValueError) as info:
        load_rotorpy_world(path)
    message = str(info.value)
    assert message.startswith(f"RotorPy world '{path}'")
    if key is not None:
        assert f"key '{key}'" in message
    assert problem in message
    assert "\n" not in message


@pytest.mark.parametrize(
    ("data", "key", "problem"),
    [
        ([], None, "expected a JSON object at the top, got a list"),
        ("", None, "not JSON"),
        ({"bounds": None}, "bounds", "expected an object"),
        ({"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "blocks": {}}, "blocks", "expected a list"),
        ({"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "blocks": None}, "blocks", "got null"),
        ({"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "blocks": [3]}, "blocks[0]", "expected an"),
        (
            {"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "blocks": [{"extents": "0 1 0 1 0 1"}]},
            "blocks[0].extents",
            "expected a list",
        ),
        (
            {
                "bounds": {"extents": [0, 9, 0, 9, 0, 9]},
                "blocks": [{"extents": [0, 1, 0, 1, 0, True]}],
            },
            "blocks[0].extents[5]",
            "expected a number, got a boolean",
        ),
        (
            {
                "bounds": {"extents": [0, 9, 0, 9, 0, 9]},
                "blocks": [{"extents": [0, 1, 0, "1", 0, 1]}],
            },
            "blocks[0].extents[3]",
            "expected a number, got a string",
        ),
        (
            {
                "bounds": {"extents": [0, 9, 0, 9, 0, 9]},
                "blocks": [{"extents": [2, 2, 0, 1, 0, 1]}],
            },
            "blocks[0].extents",
            "zero size along x",
        ),
        (
            '{"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "blocks": [{"extents": [0, 1, 0, 1, 0, Infinity]}]}',
            "blocks[0].extents[5]",
            "inf is not finite",
        ),
        (
            '{"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "blocks": [{"extents": [0, 1e400, 0, 1, 0, 1]}]}',
            "blocks[0].extents[1]",
            "not finite",
        ),
        (
            '{"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "blocks": [{"extents": [0, 1%s, 0, 1, 0, 1]}]}'
            % ("0" * 400),
            "blocks[0].extents[1]",
            "too large",
        ),
        (
            '{"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "blocks": [{"extents": [-1e308, 1e308, 0, 1, 0, 1]}]}',
            "blocks[0].extents[0]",
            "beyond the world's limit",
        ),
        (
            '{"bounds": {"extents": [0, 9, 0, 9, 0, 9]}, "bounds": {}}',
            None,
            "duplicate key 'bounds'",
        ),
    ],
)
def test_malformed_inputs(tmp_path, data, key, problem):
    path = write(tmp_path, data)
    with pytest.raises(ValueError) as info:
        load_rotorpy_world(path)
    message = str(info.value)
    assert message.startswith(f"RotorPy world '{path}'")
    assert (f": key '{key}': " in message) if key else (": key '" not in message)
    assert problem in message
    assert "\n" not in message


def test_unreadable_files(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        load_rotorpy_world(tmp_path / "absent.json")
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00{")
    with pytest.raises(ValueError, match="not UTF-8"):
        load_rotorpy_world(binary)
    with pytest.raises(ValueError, match="cannot read"):
        load_rotorpy_world(tmp_path)  # a directory


def test_extra_keys_are_ignored(tmp_path):
    data = {
        "bounds": {"extents": [0, 9, 0, 9, 0, 9], "note": "x"},
        "blocks": [{"extents": [0, 1, 0, 1, 0, 1], "color": "green", "name": "b0"}],
        "start": [0, 0, 0],
        "goal": [9, 9, 9],
    }
    assert load_rotorpy_world(write(tmp_path, data)) == [box_from_extents([0, 1, 0, 1, 0, 1])]


# --- properties ------------------------------------------------------------------------------


coordinate = st.floats(-1e3, 1e3)
axis = st.tuples(coordinate, st.floats(1e-3, 1e3)).map(lambda t: [t[0], t[0] + t[1]])
block_extents = st.tuples(axis, axis, axis).map(lambda t: [*t[0], *t[1], *t[2]])


@PROPERTY
@given(blocks=st.lists(block_extents, max_size=8), bounds=block_extents)
def test_boxes_reproduce_the_extents(tmp_path, blocks, bounds):
    data = {"bounds": {"extents": bounds}, "blocks": [{"extents": e} for e in blocks]}
    boxes = load_rotorpy_world(write(tmp_path, data))
    assert len(boxes) == len(blocks)
    for box, extents in zip(boxes, blocks, strict=True):
        assert corners(box) == pytest.approx(extents, rel=1e-12, abs=1e-9)
        assert all(s > 0 for s in box["size_m"])
    planes = bounds_as_halfspaces(data["bounds"])
    centre = [bounds[0] + 0.5 * (bounds[1] - bounds[0]), 0.0, 0.0]
    centre[1] = bounds[2] + 0.5 * (bounds[3] - bounds[2])
    centre[2] = bounds[4] + 0.5 * (bounds[5] - bounds[4])
    assert not any(inside_halfspace_solid(p, centre) for p in planes)


json_value = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-10, 10)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=4),
    lambda children: (
        st.lists(children, max_size=7)
        | st.dictionaries(st.sampled_from(["bounds", "blocks", "extents", "color"]), children)
    ),
    max_leaves=30,
)


@PROPERTY
@given(data=json_value)
def test_any_json_gives_obstacles_or_a_value_error(tmp_path, data):
    path = write(tmp_path, json.dumps(data))
    try:
        obstacles = load_rotorpy_world(path, include_bounds=True)
    except ValueError as exc:
        assert str(exc).startswith(f"RotorPy world '{path}'")
        return
    assert all(o["type"] in ("box", "halfspace") for o in obstacles)
