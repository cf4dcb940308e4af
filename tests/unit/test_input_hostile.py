"""Hostile input through every loader ends as one InputError line (design §13).

Each class is generated, not listed: nesting of any depth past the limit, integers of hundreds
or thousands of digits, list indices in digits other than ASCII, names and paths past the file
system's limit, files that are not regular files (directories, FIFOs, devices) or too large or
not UTF-8, wrong types in a preset, and values of millions of elements. They go through
``load_scenario`` (files and ``--set`` overrides), ``parse_value`` (``--set`` and ``--param``),
``Scenario.with_overrides``, ``scenario_from_dict``, ``load_preset``, ``load_rotorpy_world``
and ``generate``. Every message is one printable line of bounded length.
"""

from __future__ import annotations

import json
import os
import re
import signal
import string
import sys
import time
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import quadfield
from quadfield import InputError
from quadfield.errors import (
    MAX_FILE_BYTES,
    MAX_NESTING,
    MAX_PART_CHARS,
    MAX_PROBLEM_CHARS,
    brief,
    check_nesting,
    read_text,
)
from quadfield.scenario import toml_writer
from quadfield.scenario.loader import parse_position, parse_value, scenario_from_dict
from quadfield.vehicles.params import load_preset
from quadfield.world.domain import WORLD_LIMIT_M
from quadfield.world.generators import generate
from quadfield.world.rotorpy import load_rotorpy_world

MAX_MESSAGE = 3 * MAX_PART_CHARS + MAX_PROBLEM_CHARS + 20
"""Longest possible message: where, key and problem at their limits, and the separators."""
SCENARIO_TEXT = quadfield.scenario_to_toml(quadfield.load_scenario("report-sim1"))
PRESET_TEXT = (Path(quadfield.__file__).parent / "vehicles" / "presets" / "report.toml").read_text(
    encoding="utf-8"
)
ROTORPY = {
    "bounds": {"extents": [0, 10, 0, 10, 0, 10]},
    "blocks": [{"extents": [1, 2, 1, 2, 1, 2]}],
}
FAST = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def assert_one_line(err: InputError) -> None:
    """The message is one printable line of bounded length."""
    message = err.message
    assert str(err) == message
    assert "\n" not in message and "\r" not in message
    assert message.isprintable(), repr(message[:200])
    assert len(message) <= MAX_MESSAGE
    assert not re.search(r"\{[a-z_]+(:[^}]*)?\}", message), message  # no unfilled placeholder


@contextmanager
def within(seconds: float) -> Iterator[None]:
    """Fail (instead of hanging) when the body takes longer than ``seconds``."""

    def expired(signum: int, frame: Any) -> None:
        raise TimeoutError(f"took longer than {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def refused(call: Callable[[], Any], seconds: float = 10.0) -> InputError:
    """The InputError ``call`` raises (and nothing else, in time)."""
    with within(seconds), pytest.raises(InputError) as info:
        call()
    assert_one_line(info.value)
    return info.value


# --- nesting ---------------------------------------------------------------------------------


def toml_nested(depth: int, style: str) -> str:
    """A TOML value nested ``depth`` levels: arrays, inline tables or both alternating."""
    if style == "array":
        return "[" * depth + "1" + "]" * depth
    if style == "table":
        return "{a = " * depth + "1" + "}" * depth
    opening = "".join("[" if i % 2 else "{a = " for i in range(depth))
    closing = "".join("]" if i % 2 else "}" for i in reversed(range(depth)))
    return opening + "1" + closing


depths = st.one_of(st.integers(MAX_NESTING + 1, 600), st.sampled_from([450, 1000, 5000]))
styles = st.sampled_from(["array", "table", "mixed"])
SCENARIO_KEYS = ["gains.k_a", "description", "obstacles.0.center_m", "bogus", "laser.rate_hz"]


@FAST
@given(depths, styles, st.sampled_from(SCENARIO_KEYS))
def test_deep_nesting_in_a_set_value_is_one_line(depth, style, key):
    err = refused(
        lambda: quadfield.load_scenario("report-sim1", [f"{key}={toml_nested(depth, style)}"])
    )
    assert "nested deeper than" in err.problem


@FAST
@given(depths, styles)
def test_deep_nesting_in_a_scenario_file_is_one_line(tmp_path_factory, depth, style):
    path = tmp_path_factory.mktemp("deep") / "deep.toml"
    path.write_text(
        SCENARIO_TEXT.replace('name = "report-sim1"', f"name = {toml_nested(depth, style)}")
    )
    err = refused(lambda: quadfield.load_scenario(path))
    assert "nested deeper than" in err.problem


@FAST
@given(depths, styles)
def test_deep_nesting_in_a_preset_is_one_line(tmp_path_factory, depth, style):
    path = tmp_path_factory.mktemp("deep") / "quad.toml"
    path.write_text(PRESET_TEXT.replace("drag_x = 0.0", f"drag_x = {toml_nested(depth, style)}"))
    assert "nested deeper than" in refused(lambda: load_preset(path)).problem
    err = refused(lambda: quadfield.load_scenario("report-sim1", [f"vehicle.preset='{path}'"]))
    assert err.key == "vehicle.preset"


@FAST
@given(st.integers(MAX_NESTING + 1, 100_000))
def test_deep_nesting_in_json_and_python_values_is_one_line(tmp_path_factory, depth):
    path = tmp_path_factory.mktemp("deep") / "world.json"
    path.write_text('{"bounds": ' + "[" * depth + "]" * depth + "}")
    refused(lambda: load_rotorpy_world(path))
    value: Any = 1
    for _ in range(depth):
        value = [value]
    sc = quadfield.load_scenario("report-sim1")
    assert "nested deeper than" in refused(lambda: sc.with_overrides({"gains.k_a": value})).problem
    raw = {"start": {"position_m": value}, "goal": {"position_m": [1, 2, 3]}}
    assert "nested deeper than" in refused(lambda: scenario_from_dict(raw, "x")).problem


@given(st.integers(0, MAX_NESTING), st.booleans())
@settings(max_examples=30, deadline=None)
def test_nesting_is_measured_exactly(depth, tables):
    """``depth`` levels pass, one more is refused, whatever the containers."""
    value: Any = 1
    for level in range(depth):
        value = {"a": value} if tables and level % 2 else [value, 2]
    check_nesting(value, "x")
    with pytest.raises(InputError, match=f"deeper than {MAX_NESTING}"):
        check_nesting(
            [value] if depth == MAX_NESTING else _deeper(value, MAX_NESTING + 1 - depth), "x"
        )


def _deeper(value: Any, levels: int) -> Any:
    for _ in range(levels):
        value = (value,)
    return value


# --- huge integers ---------------------------------------------------------------------------

digits = st.one_of(st.integers(300, 600), st.sampled_from([400, 4300, 4301, 5000, 20_000]))


def big(n: int, sign: str = "") -> str:
    return sign + "9" * n


@FAST
@given(
    digits,
    st.sampled_from(["", "-"]),
    st.sampled_from([*SCENARIO_KEYS, "obstacles.0.radius_m", "duration_s"]),
)
def test_huge_integers_in_set_values_are_one_line(n, sign, key):
    refused(lambda: quadfield.load_scenario("report-sim1", [f"{key}={big(n, sign)}"]))
    refused(lambda: quadfield.load_scenario("report-sim1", [f"{key}=[{big(n, sign)}, 1, 2]"]))


@FAST
@given(digits, st.sampled_from(["duration_s = 60.0", "k_a = 3.0", "radius_m = 0.5"]))
def test_huge_integers_in_a_scenario_file_are_one_line(tmp_path_factory, n, line):
    assert line in SCENARIO_TEXT
    path = tmp_path_factory.mktemp("big") / "big.toml"
    path.write_text(SCENARIO_TEXT.replace(line, line.split("=")[0] + "= " + big(n), 1))
    refused(lambda: quadfield.load_scenario(path))


@FAST
@given(digits, st.sampled_from(["mass_kg = 0.64", "drag_x = 0.0", "rotor_speed_sum_rad_s = 0.0"]))
def test_huge_integers_in_a_preset_are_one_line(tmp_path_factory, n, line):
    path = tmp_path_factory.mktemp("big") / "quad.toml"
    path.write_text(PRESET_TEXT.replace(line, line.split("=")[0] + "= " + big(n), 1))
    refused(lambda: load_preset(path))


@FAST
@given(digits, st.integers(0, 5))
def test_huge_integers_in_json_and_generator_parameters_are_one_line(tmp_path_factory, n, index):
    path = tmp_path_factory.mktemp("big") / "world.json"
    extents = ["0", "10", "0", "10", "0", "10"]
    extents[index] = big(n)
    path.write_text('{"bounds": {"extents": [' + ", ".join(extents) + "]}}")
    refused(lambda: load_rotorpy_world(path))
    refused(lambda: generate("random_spheres", 0, count=10**n))
    refused(lambda: generate("concave_trap", 10**n))
    refused(lambda: generate("poisson_forest", 0, density_per_m2=-(10**n)))
    refused(
        lambda: (
            parse_value(big(n), "--param")
            and generate("narrow_passage", 0, gap_m=parse_value(big(n)))
        )
    )


def test_brief_never_prints_a_huge_integer_and_stays_short():
    assert brief(10**5000) == "an integer of about 5000 digits"
    assert len(brief(list(range(5_000_000)))) <= 80
    assert len(brief({str(i): i for i in range(100_000)})) <= 80
    assert len(brief("x" * 10_000_000)) <= 80
    assert brief(3) == "3" and brief("a") == "'a'" and brief(None) == "None"


# --- list indices that are digits but not ASCII ----------------------------------------------

unicode_digits = st.characters(categories=("Nd", "No", "Nl")).filter(
    lambda c: c.isdigit() and not c.isascii()
)


@FAST
@given(st.text(unicode_digits, min_size=1, max_size=3), st.sampled_from(["", ".radius_m"]))
def test_non_ascii_digits_are_not_indices(text, tail):
    err = refused(lambda: quadfield.load_scenario("report-sim3", [f"obstacles.{text}{tail}=1"]))
    assert "index" in err.problem
    sc = quadfield.load_scenario("report-sim1")
    refused(lambda: sc.with_overrides({f"obstacles.{text}.radius_m": 1}))


@FAST
@given(st.integers(10, 5000))
def test_huge_indices_are_refused(n):
    refused(lambda: quadfield.load_scenario("report-sim1", [f"obstacles.{'9' * n}.radius_m=1"]))


# --- names and paths past the file system's limit --------------------------------------------


@FAST
@given(
    st.integers(256, 20_000),
    st.sampled_from(["", ".toml", "/x", "dir/"]),
    st.sampled_from(string.ascii_letters + "é-"),
)
def test_names_and_paths_past_the_limit_are_one_line(n, suffix, char):
    name = char * n + suffix
    refused(lambda: quadfield.load_scenario(name))
    refused(lambda: quadfield.load_scenario(f"/tmp/{name}"))
    refused(lambda: load_preset(name))
    refused(lambda: load_preset(f"/tmp/{name}.toml"))
    refused(lambda: load_rotorpy_world(f"/tmp/{name}.json"))
    refused(lambda: quadfield.load_scenario("report-sim1", [f"vehicle.preset='{name}'"]))
    refused(lambda: generate(name))


def test_names_with_nul_bytes_are_one_line():
    for name in ("a\x00b", "a\x00b.toml", "/tmp/a\x00b"):
        refused(lambda: quadfield.load_scenario(name))  # noqa: B023
        refused(lambda: load_preset(name))  # noqa: B023
        refused(lambda: load_rotorpy_world(name))  # noqa: B023


# --- files that are not regular files, too large or not UTF-8 --------------------------------


@pytest.fixture
def special_files(tmp_path: Path) -> list[Path]:
    """A directory, a FIFO with no writer, a link to the FIFO, devices, a sparse huge file."""
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    link = tmp_path / "link.toml"
    link.symlink_to(fifo)
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    huge = tmp_path / "huge.toml"
    with huge.open("wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)
    return [fifo, link, folder, huge, Path("/dev/zero"), Path("/dev/null"), Path("/dev/urandom")]


LOADERS: list[tuple[str, Callable[[Path], Any]]] = [
    ("scenario", lambda p: quadfield.load_scenario(p)),
    ("scenario by name", lambda p: quadfield.load_scenario(str(p))),
    ("preset", load_preset),
    (
        "preset of a scenario",
        lambda p: quadfield.load_scenario("report-sim1", [f"vehicle.preset='{p}'"]),
    ),
    ("rotorpy", load_rotorpy_world),
]


@pytest.mark.parametrize("loader", [f for _, f in LOADERS], ids=[n for n, _ in LOADERS])
def test_special_files_are_refused_without_reading(special_files, loader):
    for path in special_files:
        start = time.perf_counter()
        refused(lambda: loader(path), seconds=5.0)  # noqa: B023
        assert time.perf_counter() - start < 2.0, path


def test_the_size_limit_holds_for_files_whose_size_is_unknown(tmp_path):
    """A file larger than the limit is refused by its size; one that reports no size (as
    /proc files do) is refused after reading one byte more than the limit."""
    path = tmp_path / "s.toml"
    path.write_text("x" * 100)
    with pytest.raises(InputError, match="more than 50"):
        read_text(path, "x", max_bytes=50)
    assert read_text(path, "x", max_bytes=100) == "x" * 100
    proc = Path("/proc/self/status")
    if proc.exists() and proc.stat().st_size == 0:
        with pytest.raises(InputError, match="larger than 50"):
            read_text(proc, "x", max_bytes=50)


@FAST
def _not_utf8(text: str) -> bool:
    try:
        text.encode("latin-1").decode("utf-8")
    except UnicodeDecodeError:
        return True
    return False  # Latin-1 bytes that happen to be UTF-8 too ("Â\xa0")


@given(
    st.text(st.characters(min_codepoint=0xA0, max_codepoint=0xFF), min_size=1, max_size=20).filter(
        _not_utf8
    )
)
def test_latin1_files_are_refused_as_not_utf8(tmp_path_factory, text):
    folder = tmp_path_factory.mktemp("latin1")
    scenario = folder / "s.toml"
    scenario.write_bytes(SCENARIO_TEXT.replace("report-sim1", text).encode("latin-1"))
    preset = folder / "quad.toml"
    preset.write_bytes(PRESET_TEXT.replace("# The quadrotor", f"# {text}").encode("latin-1"))
    world = folder / "w.json"
    world.write_bytes(json.dumps({**ROTORPY, "note": text}, ensure_ascii=False).encode("latin-1"))
    for call in (
        lambda: quadfield.load_scenario(scenario),
        lambda: load_preset(preset),
        lambda: load_rotorpy_world(world),
    ):
        assert "not UTF-8" in refused(call).problem


# --- a preset's own keys of the wrong type ---------------------------------------------------


@FAST
@given(
    st.sampled_from(["guessed", "name", "source", "notes", "physical", "mass_kg"]),
    st.sampled_from(
        ["5", "[5]", '"x"', "[[1]]", "{a = 1}", "true", "1e400", "-inf", "nan", '["mass_kg", 5]']
    ),
)
def test_preset_keys_of_the_wrong_type_are_one_line(tmp_path_factory, key, value):
    data = {k: v for k, v in tomllib.loads(PRESET_TEXT).items() if k != key}
    text = toml_writer.dumps(data) + f"{key} = {value}\n"
    path = tmp_path_factory.mktemp("preset") / "quad.toml"
    path.write_text(text)
    parsed = tomllib.loads(text)[key]
    valid = {
        "guessed": isinstance(parsed, list) and all(v == "mass_kg" for v in parsed),
        "physical": parsed is False,  # true asks for physical values, which these are not
        "mass_kg": parsed in (5,),
    }.get(key, isinstance(parsed, str))
    if valid:
        load_preset(path)
    else:
        refused(lambda: load_preset(path))


# --- huge values and control characters in messages ------------------------------------------


def test_a_value_of_millions_of_elements_makes_a_short_message():
    sc = quadfield.load_scenario("report-sim1")
    start = time.perf_counter()
    err = refused(lambda: sc.with_overrides({"gains.k_a": list(range(5_000_000))}))
    assert len(err.message) < 400
    err = refused(lambda: sc.with_overrides({"x" * 5_000_000: 1}))
    assert len(err.message) <= MAX_MESSAGE
    err = refused(lambda: sc.with_overrides({"name": "n" * 5_000_000}))
    assert len(err.message) <= MAX_MESSAGE
    assert time.perf_counter() - start < 20


@given(
    st.text(max_size=3000), st.one_of(st.none(), st.text(max_size=3000)), st.text(max_size=30_000)
)
@settings(max_examples=200, deadline=None)
def test_every_message_is_one_printable_bounded_line(where, key, problem):
    err = InputError(where, key, problem)
    assert_one_line(err)
    # what fits is shown whole
    if len(problem) < 100 and problem.isprintable():
        assert err.message.endswith(problem)


@FAST
@given(st.text(st.characters(categories=("Cc", "Zl", "Zp", "Cf")), min_size=1, max_size=20))
def test_control_characters_in_keys_and_values_are_escaped(text):
    sc = quadfield.load_scenario("report-sim1")
    refused(lambda: sc.with_overrides({f"gains.{text}": 1}))
    refused(lambda: sc.with_overrides({"gains.k_a": text}))
    refused(lambda: quadfield.load_scenario(f"{text}.toml"))


def test_the_guards_do_not_slow_a_normal_load():
    start = time.perf_counter()
    for _ in range(10):
        quadfield.load_scenario("report-sim1", ["gains.k_a=4"])
    assert (time.perf_counter() - start) / 10 < 0.5, "a load takes more than 0.5 s"
    assert sys.getrecursionlimit() >= 1000  # the guards never lowered or raised it


@FAST
@given(
    st.lists(
        st.one_of(
            st.floats(allow_nan=True),
            st.integers(-(10**500), 10**500),
            st.booleans(),
            st.text(max_size=3),
        ),
        min_size=0,
        max_size=4,
    )
)
def test_positions_given_as_text_are_three_numbers_in_the_domain_or_one_line(values):
    """``--start`` and ``--goal`` text: three finite numbers within the world's limit, else
    one InputError (an integer too large for a float included)."""
    text = "[" + ", ".join(_toml_scalar(v) for v in values) + "]"
    ok = (
        len(values) == 3
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        and all(abs(v) <= WORLD_LIMIT_M for v in values)
    )
    try:
        position = parse_position(text, "--start")
    except InputError as exc:
        assert_one_line(exc)
        assert not ok, text
        return
    assert ok and position == [float(v) for v in values]


def _toml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)  # an int, or a float (nan and inf are TOML too)
