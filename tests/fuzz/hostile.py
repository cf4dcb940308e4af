"""Hostile inputs for quadfield, by class: scenario files, ``--set`` overrides, vehicle presets,
generator parameters, RotorPy world files and CLI command lines.

Every generator here takes a ``random.Random`` (hypothesis hands one over with ``st.randoms()``;
the fuzz benchmark seeds its own) and returns a :class:`Case`: what to feed (files, arguments,
API call), which route (API in-process or the command line) and, when the input is known to be
good or bad, the outcome it must have. The drivers (``drivers.py``) run a case and the oracles
(``oracle.py``) judge what came out.

Lengths are in m, angles in rad, times in s, as in scenarios.
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

CORPUS = Path(__file__).resolve().parent / "corpus"
"""Hand-written hostile inputs: scenarios/, presets/, rotorpy/, overrides.txt, params.txt."""

HOSTILE_NUMBERS: list[Any] = [
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1.7976931348623157e308,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    1e-300,
    0.0,
    -0.0,
    0,
    -1,
    1e154,
    -1e154,
    1e155,
    2**63,
    -(2**63) - 1,
    2**64,
    10**400,
    -(10**400),
    10**5000,
]
"""Numbers that break arithmetic: NaN, infinities, the extremes of float64, subnormals, signed
zeros, integers past 64 bits and past float range (400 and 5000 digits)."""

HOSTILE_TEXT: list[str] = [
    "",
    " ",
    "\x1b[31mred\x1b[0m",
    "\x1b]0;title\x07",
    "$x^$",
    "$\\frac{1}{0}$",
    "a\nb\nc",
    "tab\there\r\nline",
    "\x00nul",
    "\x7fdel\x08back",
    "\u202eright-to-left",
    "\ud7ff\ue000\uffff",
    "名前",
    "x" * 100_000,
    "%s%n%x{0}{name}",
    "../../../../etc/passwd",
    "/dev/zero",
]
"""Strings that break terminals, figures and messages: escape codes, math text, control
characters, bidirectional marks, 100 000 characters."""

OBSTACLE_KINDS = ("sphere", "cylinder", "box", "halfspace", "capsule")

BASE_SCENARIO: dict[str, Any] = {
    "name": "fuzz",
    "description": "hostile input",
    "duration_s": 2.0,
    "dt_s": 0.01,
    "output_dt_s": 0.01,
    "start": {"position_m": [0.0, 0.0, 7.0], "yaw_rad": 0.0},
    "goal": {"position_m": [8.0, 0.0, 7.0], "yaw_rad": 0.0},
    "gains": {"k_a": 10.0, "k_r": 5.0},
}
"""A short run (2 s, 200 steps of 10 ms) flying +x at about 3 m/s: obstacles placed across
x in [0.8, 2.5] m at y = 0, z = 7 m lie on its way."""

FLY_STEPS_MAX = 20_000
"""Accepted scenarios are flown only up to this many steps (duration_s / dt_s)."""
FLY_OBSTACLES_MAX = 3_000
"""... and with at most this many obstacles."""

PRESET_FIELDS: dict[str, float] = {
    "mass_kg": 0.64,
    "gravity_m_per_s2": 9.81,
    "inertia_x_kg_m2": 0.2,
    "inertia_y_kg_m2": 0.2,
    "inertia_z_kg_m2": 0.4,
    "rotor_inertia_kg_m2": 1e-3,
    "arm_length_m": 0.165,
    "yaw_moment_coeff_m": 4.5e-7,
    "thrust_coeff_N_s2_per_rad2": 3.13e-5,
    "rotor_speed_sum_rad_s": 0.0,
    "air_density_kg_per_m3": 1.225,
    "drag_x": 0.0,
    "drag_y": 0.0,
    "drag_z": 0.0,
    "drag_p": 0.0,
    "drag_q": 0.0,
    "drag_r": 0.0,
    "max_rotor_force_N": 0.0,
}
"""The shipped ``report`` preset's parameters (SI units), the base of hostile presets."""

GENERATOR_PARAMS: dict[str, dict[str, Any]] = {
    "concave_trap": {
        "width_m": 4.0,
        "depth_m": 3.0,
        "thickness_m": 0.4,
        "height_m": 10.0,
        "goal_distance_m": 3.0,
        "start_m": [0.0, 0.0, 7.0],
        "heading_rad": 0.0,
        "clearance_m": 1.0,
    },
    "goal_near_obstacle": {
        "offset_m": 0.8,
        "radius_m": 1.0,
        "obstacle": "cylinder",
        "distance_m": 10.0,
        "vehicle_radius_m": 0.5,
        "rho_max_m": 3.0,
        "start_m": [0.0, 0.0, 7.0],
        "heading_rad": 0.0,
        "clearance_m": 1.0,
    },
    "narrow_passage": {
        "gap_m": 1.4,
        "wall_length_m": 10.0,
        "thickness_m": 0.4,
        "height_m": 10.0,
        "gap_offset_m": 0.0,
        "wall_distance_m": 5.0,
        "goal_distance_m": 5.0,
        "start_m": [0.0, 0.0, 7.0],
        "heading_rad": 0.0,
        "clearance_m": 1.0,
    },
    "poisson_forest": {
        "density_per_m2": 0.1,
        "radius_range_m": [0.2, 0.6],
        "region_m": [[0.0, 20.0], [0.0, 20.0]],
        "clearance_m": 1.0,
        "standoff_m": 1.0,
        "altitude_m": 7.0,
    },
    "random_spheres": {
        "count": 20,
        "radius_range_m": [0.3, 1.0],
        "region_m": [[0.0, 20.0], [0.0, 20.0], [2.0, 12.0]],
        "clearance_m": 1.0,
    },
}
"""The generators' parameters and defaults (``quadfield world NAME --describe``)."""


@dataclasses.dataclass
class Case:
    """One hostile input and how to feed it.

    ``cls``: the input class (``"hostile_number"``, ``"preset"`` ...); ``route``: ``"api"`` or
    ``"cli"``; ``op``: the operation (``load``, ``validate``, ``derive``, ``generate``,
    ``rotorpy``, ``cli``); ``args``: its arguments, where the text ``{dir}`` stands for the
    case's own temporary folder; ``files``: file name -> bytes to write there first, or a
    special: ``"@dir"`` (a folder), ``"@fifo"`` (a named pipe), ``"@link:TARGET"`` (a symbolic
    link); ``expect``: ``"accept"`` or ``"refuse"`` when the outcome is known, ``"not: WORD"``
    when a refusal must not say WORD, else None;
    ``subprocess``: run the command line as a separate process even when in-process is possible
    (inputs that can block or eat memory)."""

    cls: str
    route: str
    op: str
    args: dict[str, Any]
    files: dict[str, bytes | str] = dataclasses.field(default_factory=dict)
    expect: str | None = None
    subprocess: bool = False
    label: str = ""

    def short(self, limit: int = 300) -> str:
        """The case in one line of at most ``limit`` characters (for reports)."""
        text = json.dumps(
            {"cls": self.cls, "op": self.op, "args": _abridged(self.args), "label": self.label},
            default=repr,
        )
        return text if len(text) <= limit else text[: limit - 3] + "..."


def _abridged(value: Any, depth: int = 0) -> Any:
    """``value`` with long strings, long lists and deep nesting cut, for reports."""
    if depth > 6:
        return "<deep>"
    if isinstance(value, str):
        return value if len(value) <= 60 else value[:40] + f"...<{len(value)} chars>"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return f"<{len(int_text(abs(value)))}-digit int>"
    if isinstance(value, list | tuple):
        items = [_abridged(v, depth + 1) for v in value[:6]]
        return [*items, f"<{len(value)} items>"] if len(value) > 6 else items
    if isinstance(value, dict):
        return {str(k)[:40]: _abridged(v, depth + 1) for k, v in list(value.items())[:12]}
    return value


# --- TOML text, written independently of the project's writer --------------------------------


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string (control characters escaped, lone surrogates replaced)."""
    out = ['"']
    for ch in text:
        code = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04X}")
        elif 0xD800 <= code <= 0xDFFF:
            out.append("\\uFFFD")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def int_text(value: int) -> str:
    """Every digit of ``value``, past Python's 4 300-digit conversion limit too."""
    limit = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)
    try:
        return str(value)
    finally:
        sys.set_int_max_str_digits(limit)


def toml_key(key: str) -> str:
    """A TOML key: bare when it can be, else quoted."""
    if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key):
        return key
    return toml_string(key)


def toml_value(value: Any) -> str:
    """Any value as TOML inline text: floats keep nan/inf/-0.0, integers every digit."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return int_text(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        return toml_string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return (
            "{" + ", ".join(f"{toml_key(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"
        )
    if isinstance(value, RawToml):
        return value.text
    raise TypeError(f"no TOML for {type(value).__name__}")


@dataclasses.dataclass(frozen=True)
class RawToml:
    """TOML text inserted as it is (a date, a value TOML itself cannot write otherwise)."""

    text: str


def toml_document(data: dict[str, Any]) -> str:
    """A TOML document: one ``key = inline value`` line per top-level key."""
    return "".join(f"{toml_key(str(k))} = {toml_value(v)}\n" for k, v in data.items())


def nested(depth: int, kind: str, leaf: Any = 1.0) -> Any:
    """``leaf`` inside ``depth`` lists (``kind="list"``) or tables (``kind="table"``)."""
    value = leaf
    for _ in range(depth):
        value = [value] if kind == "list" else {"a": value}
    return value


def nested_text(depth: int, kind: str) -> str:
    """The TOML text of ``nested(depth, kind)``, built without recursion."""
    if kind == "list":
        return "[" * depth + "1.0" + "]" * depth
    return "{a = " * depth + "1.0" + "}" * depth


# --- value pools --------------------------------------------------------------------------------


def hostile_number(rng: random.Random) -> Any:
    """A number from ``HOSTILE_NUMBERS``, or a random extreme power of ten with a sign."""
    if rng.random() < 0.8:
        return rng.choice(HOSTILE_NUMBERS)
    return rng.choice([-1, 1]) * 10.0 ** rng.randint(-323, 308)


def wrong_type(rng: random.Random) -> Any:
    """A value of some type no numeric or vector key takes."""
    return rng.choice(
        [
            "3.0",
            "",
            True,
            False,
            [],
            {},
            [1.0, "x"],
            {"x": 1.0},
            [[1.0, 2.0], [3.0]],
            RawToml("1979-05-27T07:32:00Z"),
            RawToml("07:32:00"),
            rng.choice(HOSTILE_TEXT[:8]),
        ]
    )


def hostile_text(rng: random.Random) -> str:
    """A string from ``HOSTILE_TEXT``, or random code points (controls included)."""
    if rng.random() < 0.7:
        return rng.choice(HOSTILE_TEXT)
    return "".join(
        chr(rng.choice([rng.randint(0, 0x7F), rng.randint(0x80, 0x2FFFF)]))
        for _ in range(rng.randint(1, 40))
    )


def any_hostile(rng: random.Random) -> Any:
    """A hostile value of any kind (number, wrong type, text, nesting, empty)."""
    pick = rng.random()
    if pick < 0.45:
        return hostile_number(rng)
    if pick < 0.7:
        return wrong_type(rng)
    if pick < 0.85:
        return hostile_text(rng)
    if pick < 0.95:
        return nested(rng.choice([2, 20, 100]), rng.choice(["list", "table"]))
    return rng.choice(["", [], {}])


# --- obstacles -----------------------------------------------------------------------------------


def extreme_length(rng: random.Random, plausible: float = 0.5) -> float:
    """A length (m) from tiny to the top of float64: 5e-324 ... 1e308, powers of two included;
    half the time one near the edges of a plausible world (1e-6 ... 1e6 m), which a bounded
    domain accepts and the run must then fly truthfully (with probability ``plausible``)."""
    if rng.random() < plausible:
        return rng.choice(
            [
                1e-6,
                1.0000000000000002e-6,
                1e-5,
                1e3,
                1e5,
                5e5,
                999999.9999999999,
                1e6,
                10.0 ** rng.uniform(-6, 6),
            ]
        )
    return rng.choice(
        [
            5e-324,
            1e-300,
            1e-12,
            0.3,
            1.0,
            2.0,
            1e6,
            1e100,
            1e153,
            1e154,
            1e155,
            1e200,
            1e300,
            1e308,
            1.7976931348623157e308,
            2.0 ** rng.randint(-1074, 1023),
            10.0 ** rng.uniform(-5, 308),
        ]
    )


def crossing_obstacle(
    rng: random.Random, kind: str | None = None, plausible: float = 0.5
) -> dict[str, Any]:
    """An obstacle of ``kind`` (random when None) that crosses the base scenario's way
    (x in [0.8, 2.5] m, y = 0, z = 7 m), often of extreme size, with start and goal outside
    when the numbers allow."""
    kind = kind or rng.choice(OBSTACLE_KINDS)
    x0 = rng.uniform(0.8, 2.5)
    big = extreme_length(rng, plausible)
    small = rng.choice(
        [0.2, 0.5, 1.0, 1e-3, 1e-6, 5e-324]
        if rng.random() > plausible
        else [0.2, 0.5, 1.0, 1e-3, 1e-6]
    )
    if kind == "sphere":
        r = rng.choice([small, 0.6, 1.0])
        if rng.random() < 0.4:  # a huge sphere whose surface lies just beside the way
            side = rng.choice([-1.0, 1.0])
            return {
                "type": "sphere",
                "center_m": [x0, side * (big + rng.uniform(-0.5, 0.5)), 7.0],
                "radius_m": big,
            }
        return {
            "type": "sphere",
            "center_m": [x0, rng.uniform(-0.5, 0.5), 7.0 + rng.uniform(-0.5, 0.5)],
            "radius_m": r,
        }
    if kind == "capsule":
        axis = rng.choice([(0, 1, 0), (0, 0, 1), (0, 1, 1), (0, 1, -1)])
        return {
            "type": "capsule",
            "a_m": [x0 - 0.0 * big, -big * axis[1], 7.0 - big * axis[2]],
            "b_m": [x0, big * axis[1], 7.0 + big * axis[2]],
            "radius_m": rng.choice([small, 0.3, 0.5, 1.0]),
        }
    if kind == "cylinder":
        if rng.random() < 0.4:  # infinite and vertical
            return {
                "type": "cylinder",
                "center_m": [x0 + 0.0, rng.uniform(-0.3, 0.3)],
                "radius_m": rng.choice([small, 0.3, 0.6]),
            }
        direction = rng.choice(
            [
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.0, 1.0, 1.0],
                [0.0, 5e-324, 1.0],
                [1e-300, 1e-300, 0.0],
            ]
        )
        table: dict[str, Any] = {
            "type": "cylinder",
            "center_m": [x0, 0.0, 7.0],
            "radius_m": rng.choice([small, 0.3, 0.6]),
            "axis": direction,
        }
        if rng.random() < 0.7:
            table["length_m"] = big
        return table
    if kind == "box":
        size = [rng.choice([small, 0.4, 1.0]), big, rng.choice([big, 1.0, 2.0])]
        table = {"type": "box", "center_m": [x0, 0.0, 7.0], "size_m": size}
        turn = rng.random()
        if turn < 0.3:
            table["yaw_rad"] = rng.choice([0.3, -1.0, 1e10, 1e300, math.pi / 2])
        elif turn < 0.5:
            table["rotation_rpy_rad"] = [
                rng.uniform(-0.5, 0.5),
                rng.uniform(-0.5, 0.5),
                rng.uniform(-1, 1),
            ]
        return table
    # halfspace: a wall beyond the goal (a plane across a straight way holds one of its ends);
    # one that vanished would show in min_clearance_m
    extreme = [[-1e-300, 0.0, 0.0], [-5e-324, 0.0, 0.0], [-1e308, 1e308, 0.0]]
    plain = [[-1.0, 0.0, 0.0], [-1e-6, 0.0, 0.0], [-1e6, 1e5, 0.0], [-1.0, 0.2, 0.1]]
    normal = rng.choice(plain if rng.random() < plausible else extreme)
    return {"type": "halfspace", "point_m": [x0 + 7.0, 0.0, 7.0], "normal": normal}


def degenerate_obstacle(rng: random.Random) -> dict[str, Any]:
    """An obstacle with a zero or tiny normal or axis, zero size, or a point-like capsule."""
    return rng.choice(
        [
            {"type": "halfspace", "point_m": [3.0, 0.0, 7.0], "normal": [0.0, 0.0, 0.0]},
            {"type": "halfspace", "point_m": [3.0, 0.0, 7.0], "normal": [-0.0, 0.0, -0.0]},
            {"type": "halfspace", "point_m": [3.0, 0.0, 7.0], "normal": [5e-324, 0.0, 0.0]},
            {"type": "halfspace", "point_m": [3.0, 0.0, 7.0], "normal": [1e308, 1e308, 1e308]},
            {
                "type": "cylinder",
                "center_m": [2.0, 0.0, 7.0],
                "radius_m": 0.5,
                "axis": [0.0, 0.0, 0.0],
            },
            {
                "type": "cylinder",
                "center_m": [2.0, 0.0, 7.0],
                "radius_m": 0.5,
                "axis": [5e-324, 5e-324, 5e-324],
                "length_m": 1.0,
            },
            {
                "type": "cylinder",
                "center_m": [2.0, 0.0, 7.0],
                "radius_m": 0.5,
                "axis": [1e308, 1e308, 0.0],
                "length_m": 1.0,
            },
            {"type": "cylinder", "center_m": [2.0, 0.0], "radius_m": 0.5, "length_m": 1.0},
            {"type": "capsule", "a_m": [2.0, 0.0, 7.0], "b_m": [2.0, 0.0, 7.0], "radius_m": 0.5},
            {"type": "capsule", "a_m": [2.0, 0.0, 7.0], "b_m": [2.0, 5e-324, 7.0], "radius_m": 0.5},
            {"type": "box", "center_m": [2.0, 0.0, 7.0], "size_m": [0.0, 1.0, 1.0]},
            {"type": "box", "center_m": [2.0, 0.0, 7.0], "size_m": [5e-324, 5e-324, 5e-324]},
            {
                "type": "box",
                "center_m": [2.0, 0.0, 7.0],
                "size_m": [1.0, 1.0, 1.0],
                "yaw_rad": 0.5,
                "rotation_rpy_rad": [0.0, 0.0, 0.5],
            },
            {
                "type": "box",
                "center_m": [2.0, 0.0, 7.0],
                "size_m": [1.0, 1.0, 1.0],
                "rotation_rpy_rad": [1e308, -1e308, 1e308],
            },
            {"type": "sphere", "center_m": [2.0, 0.0, 7.0], "radius_m": 0.0},
            {"type": "sphere", "center_m": [2.0, 0.0, 7.0], "radius_m": -1.0},
            {"type": "sphere", "center_m": [2.0, 0.0, 7.0], "radius_m": 5e-324},
            {"type": "sphere", "center_m": [1e308, 1e308, 1e308], "radius_m": 1e308},
            {"type": "sphere", "center_m": [-1e308, 0.0, 7.0], "radius_m": 1.7976931348623157e308},
            {"type": "torus", "center_m": [2.0, 0.0, 7.0], "radius_m": 1.0},
            {"center_m": [2.0, 0.0, 7.0], "radius_m": 1.0},
        ]
    )


def random_obstacle(rng: random.Random) -> dict[str, Any]:
    """An obstacle of a random kind anywhere, with extreme numbers in random places."""
    kind = rng.choice(OBSTACLE_KINDS)
    table = crossing_obstacle(rng, kind)
    if rng.random() < 0.5:
        key = rng.choice([k for k in table if k != "type"])
        if isinstance(table[key], list):
            table[key] = list(table[key])
            table[key][rng.randrange(len(table[key]))] = rng.choice(
                [hostile_number(rng), extreme_length(rng), -extreme_length(rng)]
            )
        else:
            table[key] = rng.choice([hostile_number(rng), extreme_length(rng)])
    return table


# --- scenarios ---------------------------------------------------------------------------------


def base_scenario(rng: random.Random) -> dict[str, Any]:
    """A copy of ``BASE_SCENARIO``, sometimes without repulsion (``k_r = 0``: it flies straight
    through whatever lies on the way) and sometimes with ``repulsion = "sum"``."""
    data = json.loads(json.dumps(BASE_SCENARIO))
    if rng.random() < 0.4:
        data["gains"]["k_r"] = 0.0
    if rng.random() < 0.2:
        data["navigation"] = {"repulsion": "sum"}
    return data


NUMERIC_PATHS: list[tuple[Any, ...]] = [
    ("duration_s",),
    ("dt_s",),
    ("output_dt_s",),
    ("start", "position_m", 0),
    ("start", "position_m", 2),
    ("start", "yaw_rad"),
    ("goal", "position_m", 0),
    ("goal", "position_m", 1),
    ("goal", "yaw_rad"),
    ("gains", "k_a"),
    ("gains", "k_r"),
    ("gains", "k_psi"),
    ("gains", "k_vel"),
    ("navigation", "rho_max_m"),
    ("navigation", "radius_m"),
    ("navigation", "rho_floor_m"),
    ("vehicle", "mass_kg"),
    ("vehicle", "inertia_x_kg_m2"),
    ("vehicle", "arm_length_m"),
    ("vehicle", "max_rotor_force_N"),
    ("laser", "rate_hz"),
    ("laser", "horizontal_rays"),
    ("laser", "max_range_m"),
    ("laser", "min_range_m"),
    ("laser", "noise_std_m"),
    ("laser", "seed"),
    ("laser", "keep_scans"),
    ("tolerances", "goal_m"),
    ("limits", "divergence_m"),
    ("limits", "max_speed_mps"),
    ("limits", "min_cos"),
    ("limits", "max_rate_radps"),
    ("limits", "progress_window_s"),
    ("rotor_limits", "max_force_N"),
    ("obstacles", 0, "radius_m"),
    ("obstacles", 0, "center_m", 1),
]
"""Numeric keys of a scenario (every table), as paths into the scenario dict."""

TEXT_PATHS: list[tuple[Any, ...]] = [
    ("name",),
    ("description",),
    ("vehicle", "preset"),
    ("sensing",),
    ("guidance",),
    ("navigation", "repulsion"),
    ("laser", "pattern"),
    ("obstacles", 0, "type"),
]


def set_path(data: dict[str, Any], path: tuple[Any, ...], value: Any) -> None:
    """Set ``data[path]``, creating tables (and a sphere for an obstacles index) on the way."""
    node: Any = data
    for i, part in enumerate(path[:-1]):
        nxt = path[i + 1]
        if isinstance(part, int):
            while len(node) <= part:
                node.append({"type": "sphere", "center_m": [2.0, 3.0, 7.0], "radius_m": 0.5})
            node = node[part]
        else:
            if part not in node or not isinstance(node[part], dict | list):
                node[part] = [] if isinstance(nxt, int) else {}
            if part == "start" or part == "goal":
                node[part].setdefault("position_m", [0.0, 0.0, 7.0])
            if part == "rotor_limits":
                node[part].setdefault("max_force_N", 10.0)
            node = node[part]
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list):
            return
        while len(node) <= last:
            node.append(0.0)
    node[last] = value


def scenario_case(
    cls: str,
    data: dict[str, Any] | None = None,
    text: str | bytes | None = None,
    *,
    expect: str | None = None,
    route: str = "api",
    overrides: list[str] | None = None,
    files: dict[str, bytes | str] | None = None,
    label: str = "",
    plant: str = "model",
) -> Case:
    """A case that loads the scenario ``data`` (or raw ``text``) from ``{dir}/scenario.toml``
    (API: ``load_scenario``; CLI: ``run FILE --out DIR --no-figures``) and flies it when
    accepted."""
    if text is None:
        text = toml_document(data or {})
    raw = text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text
    all_files: dict[str, bytes | str] = {"scenario.toml": raw, **(files or {})}
    target = "{dir}/scenario.toml"
    if route == "cli":
        argv = ["run", target, "--out", "{dir}/out", "--no-figures", "--plant", plant]
        for item in overrides or []:
            argv += ["--set", item]
        return Case(cls, "cli", "cli", {"argv": argv}, all_files, expect, label=label)
    return Case(
        cls,
        "api",
        "load",
        {"target": target, "overrides": overrides or [], "plant": plant},
        all_files,
        expect,
        label=label,
    )


def gen_malformed_toml(rng: random.Random, route: str = "api") -> Case:
    """Valid scenario text broken at the byte level: cut, a character dropped or doubled,
    brackets, NUL bytes, invalid UTF-8, a BOM, duplicate keys."""
    text = toml_document(base_scenario(rng)).encode()
    how = rng.randrange(9)
    if how == 0:
        text = text[: rng.randrange(1, len(text))]
    elif how == 1:
        i = rng.randrange(len(text))
        text = text[:i] + text[i + 1 :]
    elif how == 2:
        i = rng.randrange(len(text))
        text = (
            text[:i] + rng.choice([b"[", b"]", b"{", b"=", b'"', b"\n", b"'''", b"[["]) + text[i:]
        )
    elif how == 3:
        i = rng.randrange(len(text))
        text = text[:i] + b"\x00" + text[i:]
    elif how == 4:
        i = rng.randrange(len(text))
        text = (
            text[:i] + rng.choice([b"\xff\xfe", b"\xe9", b"\xc3\x28", b"\xed\xa0\x80"]) + text[i:]
        )
    elif how == 5:
        text = b"\xef\xbb\xbf" + text
    elif how == 6:
        text = text + b'name = "twice"\n'
    elif how == 7:
        text = text + b"[gains]\nk_a = 1\n"
    else:
        text = rng.choice(
            [b"", b"\n", b"=", b"[", b"a = ", b"[[obstacles]]\n[[obstacles]]\n", b"x" * 10_000]
        )
    return scenario_case("malformed_toml", text=text, route=route, expect=None)


def gen_unknown_key(rng: random.Random, route: str = "api") -> Case:
    """A key no table has, at the top or in a table; its name hostile at times."""
    data = base_scenario(rng)
    key = rng.choice(
        [
            "speed",
            "gains_",
            "Duration_s",
            "obstacle",
            "",
            " ",
            "k_a ",
            hostile_text(rng)[:200],
            "a.b",
        ]
    )
    where = rng.choice(
        [
            (),
            ("gains",),
            ("start",),
            ("navigation",),
            ("limits",),
            ("laser",),
            ("vehicle",),
            ("obstacles", 0),
        ]
    )
    set_path(data, (*where, key), rng.choice([1.0, "x", True]))
    return scenario_case("unknown_key", data, route=route, expect="refuse")


def gen_wrong_type(rng: random.Random, route: str = "api") -> Case:
    """A numeric, vector or text key given a value of the wrong type."""
    data = base_scenario(rng)
    path = rng.choice(
        NUMERIC_PATHS
        + TEXT_PATHS
        + [("start", "position_m"), ("goal",), ("gains",), ("obstacles",)]
    )
    set_path(data, path, wrong_type(rng))
    return scenario_case("wrong_type", data, route=route)


def gen_hostile_number(rng: random.Random, route: str = "api") -> Case:
    """A numeric key of some table set to NaN, inf, 1e308, 5e-324, -0.0, a 400- or
    5000-digit integer ..."""
    data = base_scenario(rng)
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        set_path(data, rng.choice(NUMERIC_PATHS), hostile_number(rng))
    return scenario_case("hostile_number", data, route=route)


def gen_deep_nesting(rng: random.Random, route: str = "api") -> Case:
    """A value nested 50 to 600 levels deep (lists or tables) in some key."""
    data = base_scenario(rng)
    depth = rng.choice([50, 200, 450, 500, 600])
    kind = rng.choice(["list", "table"])
    key = rng.choice(["name", "duration_s", "deep", "gains", "obstacles", "start"])
    text = toml_document(data) + f"{key}_x = {nested_text(depth, kind)}\n"
    if key in data:
        data.pop(key)
        text = toml_document(data) + f"{key} = {nested_text(depth, kind)}\n"
    return scenario_case("deep_nesting", text=text, route=route, expect="refuse")


def gen_hostile_string(rng: random.Random, route: str = "api") -> Case:
    """A text key (name, description, preset, the enums) set to escape codes, math text,
    control characters, 100 000 characters."""
    data = base_scenario(rng)
    path = rng.choice(TEXT_PATHS)
    set_path(data, path, hostile_text(rng))
    return scenario_case("hostile_string", data, route=route)


def gen_huge_list(rng: random.Random, route: str = "api") -> Case:
    """A list of up to a million elements where a vector or a short list goes."""
    data = base_scenario(rng)
    n = rng.choice([4, 1000, 100_000, 1_000_000])
    path: tuple[Any, ...] = rng.choice(
        [
            ("start", "position_m"),
            ("goal", "position_m"),
            ("obstacles",),
            ("name",),
            ("obstacles", 0, "center_m"),
        ]
    )
    text = toml_document(data)
    item = (
        "0.0"
        if path[-1] != "obstacles"
        else '{type = "sphere", center_m = [2.0, 3.0, 7.0], radius_m = 0.1}'
    )
    if path[-1] == "obstacles":
        n = min(n, 10_000)  # a 10 000-obstacle world is a fair one
    body = "[" + ", ".join([item] * n) + "]"
    if path == ("obstacles", 0, "center_m"):
        text = text + f'obstacles = [{{type = "sphere", radius_m = 1.0, center_m = {body}}}]\n'
    elif len(path) == 2:
        table = dict(data[path[0]])
        table.pop(path[1])
        lines = [ln for ln in text.splitlines() if not ln.startswith(path[0] + " ")]
        text = (
            "\n".join(lines)
            + f"\n[{path[0]}]\n{path[1]} = {body}\n"
            + "".join(f"{k} = {toml_value(v)}\n" for k, v in table.items())
        )
    else:
        text = (
            "\n".join(ln for ln in text.splitlines() if not ln.startswith(path[0] + " "))
            + f"\n{path[0]} = {body}\n"
        )
    vector = path[-1] != "obstacles"
    return scenario_case("huge_list", text=text, route=route, expect="refuse" if vector else None)


def gen_empty_value(rng: random.Random, route: str = "api") -> Case:
    """A key given an empty string, list or table."""
    data = base_scenario(rng)
    path = rng.choice(
        NUMERIC_PATHS
        + TEXT_PATHS
        + [("start",), ("goal",), ("gains",), ("obstacles",), ("start", "position_m")]
    )
    set_path(data, path, rng.choice(["", [], {}]))
    return scenario_case("empty_value", data, route=route)


def gen_obstacles(rng: random.Random, route: str = "api") -> Case:
    """One to four obstacles of every kind across the way, of extreme sizes (up to 1e308;
    capsule axes of 2e154 across the path), tiny radii, huge yaw; flown when accepted."""
    data = base_scenario(rng)
    data["obstacles"] = [crossing_obstacle(rng) for _ in range(rng.randint(1, 4))]
    if rng.random() < 0.3:
        data["obstacles"].append(random_obstacle(rng))
    return scenario_case("obstacle_extreme", data, route=route)


def gen_degenerate(rng: random.Random, route: str = "api") -> Case:
    """Zero or tiny normals and axes, zero sizes, unknown kinds."""
    data = base_scenario(rng)
    data["obstacles"] = [degenerate_obstacle(rng)] + (
        [crossing_obstacle(rng)] if rng.random() < 0.5 else []
    )
    return scenario_case("obstacle_degenerate", data, route=route)


ODD_KEYS = [
    "obstacles.².radius_m",
    "obstacles.-1.x",
    "obstacles.99999999999999999999.x",
    "obstacles.0.radius_m",
    "obstacles.0.center_m.5",
    "obstacles.0.center_m.-0",
    "obstacles.0.center_m.٣",
    "obstacles. 0.radius_m",
    "obstacles.0x1.radius_m",
    "obstacles.1e3.radius_m",
    "obstacles.0.radius_m.x",
    "obstacles",
    "gains..k_a",
    ".gains.k_a",
    "gains.k_a.",
    "gains.k_a.deep",
    "name.x",
    "duration_s.0",
    "start.position_m.0",
    "start.position_m.3",
    "start.position_m.00",
    "start.position_m.+1",
    "a" * 5000,
    "gains." + "a." * 1000 + "b",
    "\x1b[31m",
    "",
    "=",
    "gains.k_a",
    "laser.rate_hz",
    "vehicle.preset",
]
"""``--set`` keys with odd indices (superscripts, signs, 20 digits), odd dots, odd lengths."""

ODD_VALUES = [
    "1",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "5e-324",
    "-0.0",
    "1" + "0" * 400,
    "1" + "0" * 5000,
    "[1, 2",
    "[" * 500 + "]" * 500,
    "{a = " * 500 + "1" + "}" * 500,
    '"\\u001b[31m"',
    '"$x^$"',
    "[" + ",".join(["0"] * 100_000) + "]",
    "",
    "true",
    "'x'",
    "1979-05-27",
    "0x10",
    "{}",
    "[]",
    '{type = "sphere", center_m = [2, 0, 7], radius_m = 1}',
    '[{type = "capsule", a_m = [1, -1e154, 7], b_m = [1, 1e154, 7], radius_m = 0.5}]',
]
"""``--set`` values: TOML text with extreme numbers, deep nesting, escape codes, huge lists."""


def gen_set_override(rng: random.Random, route: str = "api") -> Case:
    """``--set`` assignments with odd keys and hostile values on the base scenario."""
    data = base_scenario(rng)
    data["obstacles"] = [{"type": "sphere", "center_m": [2.0, 3.0, 7.0], "radius_m": 0.5}]
    sets = []
    for _ in range(rng.choice([1, 1, 2])):
        if rng.random() < 0.5:
            key = rng.choice(ODD_KEYS)
        else:
            key = ".".join(str(p) for p in rng.choice(NUMERIC_PATHS + TEXT_PATHS))
        value = (
            rng.choice(ODD_VALUES)
            if rng.random() < 0.7
            else toml_value(any_hostile(rng))
            if rng.random() < 0.9
            else "x"
        )
        sets.append(f"{key}={value}" if rng.random() < 0.95 else key)
    return scenario_case("set_override", data, route=route, overrides=sets)


def gen_with_overrides(rng: random.Random) -> Case:
    """``Scenario.with_overrides`` with odd keys and hostile Python values (NaN, huge ints,
    500-deep lists, non-string keys, objects)."""
    overrides: dict[Any, Any] = {}
    for _ in range(rng.choice([1, 1, 2])):
        key: Any = (
            rng.choice(ODD_KEYS)
            if rng.random() < 0.4
            else ".".join(str(p) for p in rng.choice(NUMERIC_PATHS + TEXT_PATHS))
        )
        if rng.random() < 0.05:
            key = rng.choice([0, None, 1.5, ("gains", "k_a")])
        value = (
            any_hostile(rng)
            if rng.random() < 0.9
            else rng.choice([object(), {1, 2}, b"bytes", nested(500, "list")])
        )
        if isinstance(value, RawToml):
            value = value.text
        overrides[key] = value
    return Case("with_overrides", "api", "derive", {"overrides": overrides})


def gen_model_validate(rng: random.Random) -> Case:
    """``Scenario.model_validate`` on a dict holding a hostile value (Python floats, ints past
    float range, deep nesting, wrong types)."""
    data = base_scenario(rng)
    path = rng.choice(NUMERIC_PATHS + TEXT_PATHS)
    value = any_hostile(rng)
    if isinstance(value, RawToml):
        value = value.text
    set_path(data, path, value)
    return Case("model_validate", "api", "validate", {"data": data})


# --- vehicle presets -----------------------------------------------------------------------------


def preset_text(fields: dict[str, Any], extra: str = "") -> str:
    """A preset file: header keys, then the parameters."""
    head = {"name": "fuzz", "physical": False}
    return toml_document({**head, **fields}) + extra


def gen_preset(rng: random.Random, route: str = "api") -> Case:
    """A scenario whose ``vehicle.preset`` is a hostile file: extreme numbers, wrong types,
    ``guessed = 5``, unknown keys, deep nesting, Latin-1 bytes, a folder, /dev/zero, a FIFO,
    a missing file, a path past the file system's limits."""
    data = base_scenario(rng)
    fields: dict[str, Any] = dict(PRESET_FIELDS)
    files: dict[str, bytes | str] = {}
    preset_path = "{dir}/vehicle.toml"
    how = rng.randrange(12)
    stream = False
    if how <= 2:
        for _ in range(rng.choice([1, 2])):
            fields[rng.choice(list(PRESET_FIELDS))] = hostile_number(rng)
        files["vehicle.toml"] = preset_text(fields).encode()
    elif how == 3:
        fields[rng.choice(list(PRESET_FIELDS))] = wrong_type(rng)
        files["vehicle.toml"] = preset_text(fields).encode()
    elif how == 4:
        files["vehicle.toml"] = preset_text(
            fields,
            rng.choice(
                [
                    "guessed = 5\n",
                    "guessed = [5]\n",
                    'guessed = ["nope"]\n',
                    "physical = 1\n",
                    "extra_key = 1\n",
                    'notes = "\\u001b[31m"\n',
                ]
            ),
        ).encode()
    elif how == 5:
        files["vehicle.toml"] = preset_text(
            fields,
            f"deep = {nested_text(rng.choice([200, 500, 600]), rng.choice(['list', 'table']))}\n",
        ).encode()
    elif how == 6:
        files["vehicle.toml"] = (preset_text(fields) + '# caf\xe9\nnotes = "na\xefve"\n').encode(
            "latin-1"
        )
    elif how == 7:
        files["vehicle.toml"] = rng.choice(
            [b"", b"\x00" * 100, b"\xff\xfe\x00m", b"mass_kg = ", preset_text(fields).encode()[:50]]
        )
    elif how == 8:
        kind = rng.choice(["@dir", "@fifo", "@link:/dev/zero", "@link:/nonexistent/x.toml"])
        files["vehicle.toml"] = kind
        stream = kind in ("@fifo", "@link:/dev/zero")
    elif how == 9:
        preset_path = rng.choice(
            ["/dev/zero", "/dev/null", "/dev/full", "/proc/self/mem", "/", "/etc", "{dir}"]
        )
        stream = preset_path in ("/dev/zero", "/proc/self/mem")
    elif how == 10:
        preset_path = rng.choice(
            [
                "{dir}/" + "a" * 300 + ".toml",
                "{dir}/" + "a/" * 3000 + "x.toml",
                "x" * 5000,
                "{dir}/missing.toml",
                "report\x00.toml",
                "\x1b[31m.toml",
                "report ",
            ]
        )
    else:
        fields.pop(rng.choice(list(PRESET_FIELDS)))
        fields[rng.choice(list(PRESET_FIELDS))] = rng.choice([10**400, 10**5000, -(10**400)])
        files["vehicle.toml"] = preset_text(fields).encode()
    data["vehicle"] = {"preset": preset_path}
    case = scenario_case("preset", data, route=route, files=files)
    case.subprocess = stream or case.subprocess
    if stream:  # reading these can block or fill memory: only as a separate process
        case.route = "cli"
        case.op = "cli"
        case.args = {"argv": ["show", "{dir}/scenario.toml"]}
    return case


# --- generators ----------------------------------------------------------------------------------


def gen_generator(rng: random.Random, route: str = "api") -> Case:
    """A world generator with one to three hostile parameters or seeds; the world is flown
    (2 s) when made."""
    name = (
        rng.choice(sorted(GENERATOR_PARAMS))
        if rng.random() < 0.95
        else rng.choice(["nope", "", "\x1b[31m", "a" * 5000])
    )
    known = GENERATOR_PARAMS.get(name, {"count": 1})
    params: dict[str, Any] = {}
    for _ in range(rng.choice([0, 1, 1, 2, 3])):
        key = (
            rng.choice(list(known))
            if rng.random() < 0.9
            else rng.choice(["unknown", "", "count ", "\x1b[31m"])
        )
        base = known.get(key, 1.0)
        if isinstance(base, list) and rng.random() < 0.6:
            value: Any = json.loads(json.dumps(base))
            flat = value if not isinstance(value[0], list) else value[rng.randrange(len(value))]
            flat[rng.randrange(len(flat))] = rng.choice(
                [hostile_number(rng), extreme_length(rng), -extreme_length(rng)]
            )
        elif rng.random() < 0.75:
            value = rng.choice(
                [
                    hostile_number(rng),
                    extreme_length(rng),
                    rng.choice([0, 1, 10, 10_000, 100_000, 100_001]),
                ]
            )
        else:
            value = any_hostile(rng)
            if isinstance(value, RawToml):
                value = value.text
        params[key] = value
    seed: Any = (
        rng.choice([0, 1, 7, 2**31, 2**32, 2**63, 2**64, -1, 10**400])
        if rng.random() < 0.5
        else rng.randint(0, 2**32 - 1)
    )
    if name == "random_spheres" and rng.random() < 0.3:
        params["region_m"] = [[0.0, extreme_length(rng)], [0.0, 20.0], [2.0, 12.0]]
    if route == "cli":
        argv = ["world", name, "--seed", str(seed)]
        for key, value in params.items():
            argv += ["--param", f"{key}={toml_value(value)}"]
        if rng.random() < 0.3:
            argv += ["--start", toml_value([hostile_number(rng), 0.0, 7.0]), "--goal", "[8, 0, 7]"]
        return Case("generator", "cli", "cli", {"argv": argv})
    return Case("generator", "api", "generate", {"name": name, "seed": seed, "params": params})


def gen_world_cli(rng: random.Random) -> Case:
    """``quadfield world`` command lines with hostile --seed, --param, --start, --goal,
    --duration text (click usage errors included)."""
    name = rng.choice(sorted(GENERATOR_PARAMS))
    argv = ["world", name]
    pick = rng.randrange(6)
    if pick == 0:
        argv += ["--seed", rng.choice(["-1", "1e3", "1" + "0" * 400, "", "x", "nan", "0x10", "٣"])]
    elif pick == 1:
        argv += [
            "--param",
            rng.choice(
                [
                    "=",
                    "x",
                    "count",
                    "count=",
                    "count=1" + "0" * 400,
                    "count=" + "[" * 500 + "]" * 500,
                    "=1",
                    "count=1=2",
                    "\x1b[31m=1",
                ]
            ),
        ]
    elif pick == 2:
        argv += [
            "--start",
            rng.choice(
                [
                    "[1, 2]",
                    "[nan, 0, 7]",
                    "[1e308, 0, 7]",
                    "[1" + "0" * 400 + ", 0, 7]",
                    "x",
                    "",
                    "[" * 500 + "]" * 500,
                    "[0, 0, 7, 9]",
                ]
            ),
            "--goal",
            "[8, 0, 7]",
        ]
    elif pick == 3:
        argv += [
            "--goal",
            rng.choice(["[1e308, 0, 7]", "[-1e308, 1e308, 7]", "[5e-324, 0, 7]", "[inf, 0, 7]"]),
            "--start",
            "[0, 0, 7]",
        ]
    elif pick == 4:
        argv += [
            "--duration",
            rng.choice(["nan", "inf", "-1", "0", "1e308", "5e-324", "x", "1" + "0" * 400]),
        ]
    else:
        argv += [rng.choice(["--bogus", "--seed", "--param", "--describe=3", "-x"])]
    return Case("world_cli", "cli", "cli", {"argv": argv})


# --- RotorPy worlds --------------------------------------------------------------------------


def rotorpy_base(rng: random.Random) -> dict[str, Any]:
    """A RotorPy world around the base scenario's way: bounds and one to three blocks."""
    blocks = []
    for _ in range(rng.randint(0, 3)):
        x0 = rng.uniform(0.8, 3.0)
        blocks.append(
            {
                "extents": [
                    x0,
                    x0 + rng.uniform(0.1, 2.0),
                    -rng.uniform(0.1, 3),
                    rng.uniform(0.1, 3),
                    0.0,
                    rng.uniform(5, 12),
                ],
                "color": [1, 0, 0],
            }
        )
    return {"bounds": {"extents": [-10.0, 20.0, -10.0, 10.0, 0.0, 15.0]}, "blocks": blocks}


def json_number(value: Any) -> str:
    """``value`` as JSON number text, NaN and Infinity as Python's json writes them."""
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "Infinity" if value > 0 else "-Infinity"
        return repr(value)
    return json.dumps(value)


def gen_rotorpy(rng: random.Random, route: str = "api") -> Case:
    """A RotorPy world file with hostile numbers (NaN, Infinity, 1e400, 5000-digit integers),
    wrong types, deep nesting, duplicate keys, non-UTF-8 bytes; flown when accepted."""
    world = rotorpy_base(rng)
    text = json.dumps(world)
    how = rng.randrange(8)
    if how <= 2 and world["blocks"]:
        i = rng.randrange(len(world["blocks"]))
        j = rng.randrange(6)
        token = rng.choice(
            [
                "NaN",
                "Infinity",
                "-Infinity",
                "1e400",
                "-1e400",
                "1" + "0" * 400,
                "1" + "0" * 5000,
                "5e-324",
                "-0.0",
                "1e308",
                "-1e308",
                "1e154",
                '"1"',
                "true",
                "null",
                "[]",
                "{}",
            ]
        )
        ext = [json_number(v) for v in world["blocks"][i]["extents"]]
        ext[j] = token
        world["blocks"][i]["extents"] = "@@"
        text = json.dumps(world).replace('"@@"', "[" + ", ".join(ext) + "]")
    elif how == 3:
        huge = rng.choice([1e154, 1e300, 1e308, 1.7976931348623157e308])
        world["blocks"].append({"extents": [1.0, 1.5, -huge, huge, -huge, huge]})
        text = json.dumps(world)
    elif how == 4:
        text = rng.choice(
            [
                '{"bounds": ' + "[" * 100_000 + "]" * 100_000 + "}",
                "[" * 5000 + "]" * 5000,
                '{"bounds": {"extents": [0,1,0,1,0,1]}, "bounds": {}}',
                "",
                "null",
                "[]",
                '"x"',
                "{",
            ]
        )
    elif how == 5:
        text = (
            text.replace('"blocks"', '"blocks", "\xe9": 1, "blocks2"', 1)
            .encode("latin-1", "replace")
            .decode("latin-1")
        )
        raw = text.encode("latin-1", "replace")
        return _rotorpy_case(rng, raw, route)
    elif how == 6:
        world["blocks"] = rng.choice(
            [
                {"a": 1},
                "x",
                [1, 2],
                [{"extents": [0, 1, 0, 1, 0]}],
                [{"extents": [1, 0, 0, 1, 0, 1]}],
                [{"extents": "0 1 0 1 0 1"}],
            ]
        )
        text = json.dumps(world)
    else:
        world["bounds"] = rng.choice(
            [
                None,
                [],
                {"extents": None},
                {"extents": [0, 0, 0, 0, 0, 0]},
                {"extents": [-1e308, 1e308, -1e308, 1e308, -1e308, 1e308]},
            ]
        )
        text = json.dumps(world)
    return _rotorpy_case(rng, text.encode("utf-8", "surrogatepass"), route)


def _rotorpy_case(rng: random.Random, raw: bytes, route: str) -> Case:
    files: dict[str, bytes | str] = {"world.json": raw}
    if route == "cli":
        argv = [
            "world",
            "{dir}/world.json",
            "--start",
            "[0, 0, 7]",
            "--goal",
            "[8, 0, 7]",
            "--duration",
            "2",
        ]
        if rng.random() < 0.2:
            argv += ["--param", "x=1"]
        if rng.random() < 0.2:
            argv += ["--seed", "3"]
        return Case("rotorpy", "cli", "cli", {"argv": argv}, files)
    return Case("rotorpy", "api", "rotorpy", {"path": "{dir}/world.json"}, files)


# --- integrity: worlds that cross the way, flown straight at -----------------------------


def gen_integrity(rng: random.Random, route: str = "api") -> Case:
    """Obstacles across the way of a vehicle that flies at them without repulsion
    (``k_r = 0``) or with it, on both plants; every kind, sizes up to 1e308. The run's stored
    positions are checked against the obstacles' own geometry."""
    data = base_scenario(rng)
    if rng.random() < 0.6:
        data["gains"]["k_r"] = 0.0
    data["obstacles"] = [crossing_obstacle(rng, plausible=0.9) for _ in range(rng.randint(1, 3))]
    plant = "model" if rng.random() < 0.85 else "chain"
    return scenario_case("integrity", data, route=route, plant=plant)


# --- the registry ----------------------------------------------------------------------------

GENERATORS: dict[str, Callable[..., Case]] = {
    "malformed_toml": gen_malformed_toml,
    "unknown_key": gen_unknown_key,
    "wrong_type": gen_wrong_type,
    "hostile_number": gen_hostile_number,
    "deep_nesting": gen_deep_nesting,
    "hostile_string": gen_hostile_string,
    "huge_list": gen_huge_list,
    "empty_value": gen_empty_value,
    "obstacle_extreme": gen_obstacles,
    "obstacle_degenerate": gen_degenerate,
    "set_override": gen_set_override,
    "with_overrides": gen_with_overrides,
    "model_validate": gen_model_validate,
    "preset": gen_preset,
    "generator": gen_generator,
    "world_cli": gen_world_cli,
    "rotorpy": gen_rotorpy,
    "integrity": gen_integrity,
}
"""Every input class and its case generator."""

CLI_ONLY = {"world_cli"}
API_ONLY = {"with_overrides", "model_validate"}


def make_case(rng: random.Random, cls: str, route: str = "api") -> Case:
    """A case of input class ``cls`` through ``route`` ("api" or "cli")."""
    gen = GENERATORS[cls]
    if cls in CLI_ONLY or cls in API_ONLY:
        return gen(rng)
    case = gen(rng, route)
    if case.route == "cli" and case.args["argv"][0] == "run" and rng.random() < 0.3:
        as_show(case)
    return case


def as_show(case: Case) -> None:
    """Turn a ``run FILE --out DIR ...`` case into ``show FILE`` with the same ``--set``s."""
    argv = case.args["argv"]
    sets = [a for i, a in enumerate(argv) if i > 0 and argv[i - 1] == "--set"]
    case.args = {"argv": ["show", argv[1], *[x for item in sets for x in ("--set", item)]]}


# --- the corpus --------------------------------------------------------------------------------


def corpus_cases() -> list[Case]:
    """The hand-written corpus as cases: every scenario (API, ``run`` and ``show``; ``run`` draws
    the figures of a file named ``*_figures.toml``) and preset file (API and CLI), every
    RotorPy world, every line of overrides.txt and params.txt. A file's first line may say
    ``# expect: accept`` or ``# expect: refuse``."""
    cases: list[Case] = []
    for path in sorted((CORPUS / "scenarios").glob("*.toml")):
        raw = path.read_bytes()
        expect = _expectation(raw)
        for route in ("api", "cli", "show"):
            case = scenario_case(
                "corpus_scenario",
                text=raw,
                route="api" if route == "api" else "cli",
                expect=expect,
                label=path.name,
            )
            if route == "show":
                as_show(case)
            elif route == "cli" and path.stem.endswith("_figures"):
                case.args["argv"].remove("--no-figures")
            cases.append(case)
    for path in sorted((CORPUS / "presets").glob("*.toml")):
        raw = path.read_bytes()
        data = json.loads(json.dumps(BASE_SCENARIO))
        data["vehicle"] = {"preset": "{dir}/vehicle.toml"}
        for route in ("api", "cli"):
            cases.append(
                scenario_case(
                    "corpus_preset",
                    data,
                    route=route,
                    files={"vehicle.toml": raw},
                    expect=_expectation(raw),
                    label=path.name,
                )
            )
    for path in sorted((CORPUS / "rotorpy").glob("*.json")):
        raw = path.read_bytes()
        rng = random.Random(0)
        for route in ("api", "cli"):
            case = _rotorpy_case(rng, raw, route)
            case.cls, case.label = "corpus_rotorpy", path.name
            case.expect = {"ok": "accept", "bad": "refuse"}.get(path.name.split("_")[0])
            cases.append(case)
    for line in _lines(CORPUS / "overrides.txt"):
        data = json.loads(json.dumps(BASE_SCENARIO))
        data["obstacles"] = [{"type": "sphere", "center_m": [2.0, 3.0, 7.0], "radius_m": 0.5}]
        for route in ("api", "cli"):
            cases.append(
                scenario_case(
                    "corpus_override", data, route=route, overrides=[line], label=line[:60]
                )
            )
    for line in _lines(CORPUS / "params.txt"):
        argv = line.split("\t")
        cases.append(
            Case("corpus_world", "cli", "cli", {"argv": ["world", *argv]}, label=line[:60])
        )
    return cases


def _expectation(raw: bytes) -> str | None:
    """ "accept" or "refuse" from a first line ``# expect: ...`` (None for "any" or none)."""
    first = raw.split(b"\n", 1)[0].decode("utf-8", "replace").strip()
    prefix = "# expect:"
    said = first[len(prefix) :].strip() if first.startswith(prefix) else ""
    return said if said in ("accept", "refuse") else None


def _lines(path: Path) -> list[str]:
    """Non-empty lines that are not comments; ``\\t`` separates arguments; ``<N*TEXT>`` stands
    for TEXT repeated N times."""
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        out.append(_expand(line))
    return out


def _expand(line: str) -> str:
    while "<" in line and "*" in line:
        start = line.find("<")
        end = line.find(">", start)
        star = line.find("*", start)
        if start < 0 or end < 0 or not start < star < end or not line[start + 1 : star].isdigit():
            break
        line = line[:start] + line[star + 1 : end] * int(line[start + 1 : star]) + line[end + 1 :]
    return line.replace("\\e", "\x1b")
