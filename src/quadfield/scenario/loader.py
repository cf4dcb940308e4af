"""Loading scenarios: built-in names or TOML paths, ``--set`` overrides, semantic checks."""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from quadfield.errors import (
    MAX_NESTING,
    InputError,
    brief,
    check_nesting,
    clamp,
    is_regular_file,
    path_exists,
    read_text,
)
from quadfield.scenario import toml_writer
from quadfield.scenario.checks import ScenarioCheckError
from quadfield.scenario.schema import Scenario
from quadfield.world.domain import WORLD_LIMIT_M

FIGURES_GAINS = {"k_a": 5.0, "k_r": 8.0, "k_y": 5.0, "k_psi": 40.0}
"""The gain set that reproduces the report's plots (design §5.5); the rest as the table."""
_DERIVED = {
    f"report-sim{i}-figures": (
        f"report-sim{i}",
        "the gain set that drew the report's plots (k_a 5, k_r 8, k_y 5, k_psi 40; docs/design.md §5.5)",
    )
    for i in (1, 2, 3)
}


def _builtin_folder() -> Any:
    return resources.files("quadfield.scenario") / "builtin"


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    files = [p.name[:-5] for p in _builtin_folder().iterdir() if p.name.endswith(".toml")]
    return sorted(files + list(_DERIVED))


MAX_INDEX_DIGITS = 9
"""Longest list index accepted in a dotted key (digits)."""


def _parse_toml(text: str, where: str) -> dict[str, Any]:
    """``text`` parsed as TOML, nesting checked; every failure one InputError on ``where``."""
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise InputError(where, None, f"nested deeper than {MAX_NESTING} levels") from None
    except ValueError as exc:  # TOMLDecodeError, or an integer of more than 4300 digits
        raise InputError(where, None, f"invalid TOML: {exc}") from None
    check_nesting(data, where)
    return data


def _builtin_raw(name: str) -> dict[str, Any]:
    if name in _DERIVED:
        base, what = _DERIVED[name]
        raw = _builtin_raw(base)
        raw["name"] = name
        raw["description"] = raw["description"].split(";")[0] + f"; {what}."
        raw["gains"] = {**raw.get("gains", {}), **FIGURES_GAINS}
        return raw
    if name not in builtin_names():
        raise InputError(
            f"scenario '{name}'",
            None,
            f"no such file and no built-in of that name; built-ins: {', '.join(builtin_names())}",
        )
    file = _builtin_folder() / f"{name}.toml"
    return _parse_toml(file.read_text(encoding="utf-8"), f"built-in scenario '{name}'")


def _name_or_path(name_or_path: Any, where: str) -> str | Path:
    """``name_or_path`` checked to be a str or a Path; InputError otherwise."""
    if isinstance(name_or_path, str | Path):
        return name_or_path
    raise InputError(
        where,
        None,
        f"expected a scenario name or a path (str or Path), got {type(name_or_path).__name__}",
    )


def read_raw(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The scenario as a plain dict and a label naming where it came from.

    A path must name a regular file of at most ``errors.MAX_FILE_BYTES`` of UTF-8 TOML, nested
    at most ``errors.MAX_NESTING`` levels; anything else is one InputError."""
    name_or_path = _name_or_path(name_or_path, "scenario")
    path = Path(name_or_path)
    if is_regular_file(path) or (path_exists(path) and path.suffix == ".toml"):
        where = str(path)
        return _parse_toml(read_text(path, where, what="scenario file"), where), where
    if path.suffix == ".toml" or "/" in str(name_or_path) or path_exists(path):
        where = str(path)
        read_text(path, where, what="scenario file")  # names the problem: missing, a FIFO ...
        raise InputError(where, None, "not a regular file")  # pragma: no cover
    return _builtin_raw(str(name_or_path)), f"built-in scenario '{name_or_path}'"


def parse_value(text: str, where: str = "--set") -> Any:
    """A ``--set`` value: any TOML value (``3``, ``[1, 2]``, ``"x"``, ``true``), else the string.

    A value nested deeper than ``errors.MAX_NESTING`` levels or holding an integer of more than
    4300 digits is one InputError naming ``where``."""
    if not isinstance(text, str):
        raise InputError(where, None, f"expected text, got {type(text).__name__}")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except RecursionError:
        raise InputError(where, None, f"nested deeper than {MAX_NESTING} levels") from None
    except tomllib.TOMLDecodeError:
        return text
    except ValueError as exc:  # an integer of more than 4300 digits
        raise InputError(where, None, f"invalid value: {exc}") from None
    check_nesting(value, where)
    return value


def parse_position(text: str, where: str) -> list[float]:
    """A position ``[x, y, z]`` (m) given as text (``--start``, ``--goal``): three numbers,
    each finite and within the world's limit (``world.domain.WORLD_LIMIT_M``); one InputError
    naming ``where`` otherwise (an integer too large for a float included)."""
    value = parse_value(text, where)
    if not (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise InputError(where, None, f"{brief(text)} is not a position [x, y, z] in m")
    if not all(abs(v) <= WORLD_LIMIT_M for v in value):  # exact for integers of any size
        raise InputError(
            where,
            None,
            f"{brief(text)}: every coordinate must be finite and within +-{WORLD_LIMIT_M:g} m",
        )
    return [float(v) for v in value]


def apply_override(raw: dict[str, Any], assignment: str, where: str) -> None:
    """Apply one ``key=value`` (dotted key, integer parts index lists) to ``raw`` in place."""
    if not isinstance(assignment, str):
        raise InputError(
            where, None, f"an override must be text 'key=value', got {type(assignment).__name__}"
        )
    key, sep, text = assignment.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(where, None, f"--set '{assignment}' is not key=value")
    set_key(raw, key, parse_value(text.strip(), where), where)


def _index(part: str) -> int | None:
    """A dotted-key part as a list index: ASCII digits only, at most ``MAX_INDEX_DIGITS``."""
    if part.isascii() and part.isdigit() and len(part) <= MAX_INDEX_DIGITS:
        return int(part)
    return None


def set_key(raw: dict[str, Any], key: str, value: Any, where: str) -> None:
    """Set the dotted ``key`` (integer parts index lists) of ``raw`` to ``value`` in place."""
    if not isinstance(key, str):
        raise InputError(where, None, f"override key {brief(key)} is not a string")
    check_nesting(value, where, key)
    node: Any = raw
    parts = key.split(".")
    if len(parts) > MAX_NESTING:
        raise InputError(where, key, f"--set: more than {MAX_NESTING} parts")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list | tuple):
            index = _index(part)
            if index is None or index >= len(node):
                raise InputError(
                    where, key, f"--set: '{part}' is not an index of a list of {len(node)}"
                )
            if isinstance(node, tuple):
                raise InputError(where, key, "--set: cannot change a tuple")  # pragma: no cover
            if last:
                node[index] = value
            else:
                node = node[index]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise InputError(where, key, f"--set: '{'.'.join(parts[:i])}' is not a table")


_UNION_TAGS = (
    "sphere",
    "cylinder",
    "box",
    "halfspace",
    "capsule",
    "hold",
    "line",
    "circle",
    "waypoints",
)

_MEMBER_TAGS = ("float", "int", "constrained-float", "constrained-int", "none")
"""The tags pydantic puts after a key for the member of a union (``1.5 | [re, im]``)."""

AUTHORS_LASER = {
    "pattern": "block",
    "horizontal_rays": 45,
    "vertical_rays": 90,
    "horizontal_fov_rad": 2 * math.pi,
    "vertical_fov_rad": math.pi,
    "min_range_m": 1.0,
    "max_range_m": 4.0,
    "rate_hz": 10.0,
    "noise_std_m": 0.005,
}
"""The report authors' Gazebo laser (design §6): 45 x 90 rays over 2 pi x pi, 1-4 m, 10 Hz."""


def _location(raw_loc: list[Any]) -> str:
    # drop the discriminator tag pydantic inserts after a list index or the reference key
    loc = [
        str(p)
        for i, p in enumerate(raw_loc)
        if not (
            isinstance(p, str) and (p.startswith(("tuple[", "function-")) or p in _MEMBER_TAGS)
        )  # a union member: tuple[float, float], constrained-float
        and not (
            p in _UNION_TAGS
            and i > 0
            and (isinstance(raw_loc[i - 1], int) or raw_loc[i - 1] == "reference")
        )
    ]
    return ".".join(loc)


_BOUND_WORDS = {
    "greater_than": ("gt", "greater than"),
    "greater_than_equal": ("ge", "greater than or equal to"),
    "less_than": ("lt", "less than"),
    "less_than_equal": ("le", "less than or equal to"),
}


def _problem(err: Any) -> tuple[str, str]:
    """(dotted key, problem) of one pydantic error."""
    cause = (err.get("ctx") or {}).get("error")
    if isinstance(cause, ScenarioCheckError):
        prefix = _location(list(err["loc"]))
        key = ".".join(k for k in (prefix, cause.key or "") if k)
        return key, cause.problem
    msg = err["msg"]
    bound = _BOUND_WORDS.get(err["type"])
    if bound is not None:  # the bound in %g, not pydantic's long decimal
        msg = f"Input should be {bound[1]} {err['ctx'][bound[0]]:g}"
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif "input" in err and err["type"] not in ("missing",):
        msg = f"{msg} (got {brief(err['input'])})"
    return _location(list(err["loc"])), msg


def input_error(exc: ValidationError, where: str) -> InputError:
    """One InputError for a failed validation: the first key and its problem, then every
    other key with its problem on the same line (one problem per key)."""
    problems: dict[str, str] = {}
    mismatch: set[str] = set()
    for err in exc.errors():
        key, msg = _problem(err)
        # a value of the right shape but out of bounds says more than "not the other member of
        # the union" (a pole -2e6 is ">= -1e6" rather than "not a tuple")
        if key not in problems or (key in mismatch and not str(err["type"]).endswith("_type")):
            problems[key] = msg
            mismatch.discard(key)
            if str(err["type"]).endswith("_type"):
                mismatch.add(key)
    # a container refused because an item was (the item's error says why) is not another problem
    for parent in [k for k in problems if any(o.startswith(f"{k}.") for o in problems)]:
        del problems[parent]
    (key, msg), *others = problems.items()
    if others:
        msg += "; also " + "; ".join(f"key '{k}': {m}" if k else m for k, m in others)
    return InputError(where, key or None, msg)


def checked(scenario: Scenario) -> Scenario:
    """``scenario`` itself when its validation still holds, else it validated afresh (an
    object made by ``model_copy`` or ``model_construct`` skipped validation). Raises
    InputError as ``load_scenario`` does."""
    if not isinstance(scenario, Scenario):
        raise InputError(
            "simulate", "scenario", f"expected a Scenario, got {type(scenario).__name__}"
        )
    if scenario.is_checked():
        return scenario
    # a value of the wrong type written past validation is validation's to name: no warning
    raw = scenario.model_dump(mode="python", exclude_none=True, warnings=False)
    return scenario_from_dict(raw, f"scenario '{clamp(str(scenario.name), 200)}'")


def derive(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    """``scenario`` with dotted-key ``overrides`` applied, validated like ``--set``."""
    where = f"scenario '{scenario.name}'"
    if not isinstance(overrides, dict):
        raise InputError(
            where,
            None,
            f"overrides must be a mapping of dotted keys, got {type(overrides).__name__}",
        )
    raw = scenario.model_dump(mode="json", exclude_none=True)
    for key, value in overrides.items():
        set_key(raw, key, value, where)
    return scenario_from_dict(raw, where)


def load_scenario(
    name_or_path: str | Path, overrides: list[str] | tuple[str, ...] = ()
) -> Scenario:
    """Load a scenario by built-in name or TOML path, apply ``key=value`` overrides, validate.

    ``overrides`` is a list or tuple of ``"key=value"`` texts (not one text). Raises InputError
    with one message naming the file, the key and the problem.
    """
    raw, where = read_raw(name_or_path)
    if not isinstance(overrides, list | tuple):
        raise InputError(
            where,
            None,
            "overrides must be a list of 'key=value' texts, got "
            f"{type(overrides).__name__} {brief(overrides)}",
        )
    raw = copy.deepcopy(raw)
    for assignment in overrides:
        apply_override(raw, assignment, where)
    return scenario_from_dict(raw, where)


def scenario_from_dict(raw: dict[str, Any], where: str) -> Scenario:
    """Validate a scenario given as a plain dict (as read from TOML), every check run;
    ``where`` names it in errors. Raises InputError like ``load_scenario``."""
    if not isinstance(raw, dict):
        raise InputError(where, None, f"expected a table of keys, got {type(raw).__name__}")
    check_nesting(raw, where)
    raw = dict(raw)
    laser = raw.get("laser")
    if isinstance(laser, dict) and laser.get("preset") == "authors":
        raw["laser"] = {**AUTHORS_LASER, **laser}
    try:
        return Scenario.model_validate(raw)
    except ValidationError as exc:
        raise input_error(exc, where) from None
    except RecursionError:  # pragma: no cover - the nesting check comes first
        raise InputError(where, None, f"nested deeper than {MAX_NESTING} levels") from None


def scenario_to_toml(scenario: Scenario) -> str:
    """The full scenario (defaults filled in) as TOML text that ``load_scenario`` accepts;
    InputError for anything but a valid Scenario (one changed past validation is validated)."""
    if not isinstance(scenario, Scenario):
        raise InputError(
            "scenario_to_toml", "scenario", f"expected a Scenario, got {type(scenario).__name__}"
        )
    data = checked(scenario).model_dump(mode="json", exclude_none=True)
    if not data.get("obstacles"):
        data.pop("obstacles", None)
    return toml_writer.dumps(data)
