"""Every public function, class and method of quadfield carries a docstring.

The package is walked module by module; an object counts as public when its name does not
start with ``_`` and it is defined in the module being checked (``__module__``), so re-exports
are checked once, where they live. Compiled kernels (numba dispatchers) count as functions:
their docstring is the Python function's. Fields of NamedTuples, dataclasses and pydantic
models are attributes, not callables, and need none.

The numerics modules (model, control, navigation, sensors, world, sim) also state units or
shapes: each public function's docstring names at least one unit or array shape
(``names_unit_or_shape``). A unit is a unit symbol where it can only be one: in parentheses
(``(m)``, ``(N, world frame)``), after a number (``0.5 m``), after "in" (``in N``), or a symbol
no word contains (``kg``, ``rad``, ``m/s``, ``SI``). A shape is the word "shape" or a
tuple of sizes with a comma (``(4,)``, ``(n, 3)``, ``(4, 4)``). An equation number (``eq. (4)``,
``(4)``) or a derivative order (``x^(4)``) is neither.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re
from collections.abc import Iterator
from types import ModuleType
from typing import Any

import pytest
from numba.core.registry import CPUDispatcher

import quadfield

NUMERICS = (
    "quadfield.model",
    "quadfield.control",
    "quadfield.navigation",
    "quadfield.sensors",
    "quadfield.world",
    "quadfield.sim",
)
"""Packages whose public functions must name a unit or a shape."""

_SYMBOL = r"(?:m|s|N|rad|kg)"
UNIT_PATTERN = re.compile(
    r"(?<![\w/^])(?:kg|rad|Hz|m/s|rad/s|N/s|N m|1/m|1/s|m\^\d)(?!\w)"  # never part of a word
    rf"|(?<!\w)\({_SYMBOL}(?=[\s),;/^])"  # in parentheses: (m), (s), (N, ...), (m/s^2)
    rf"|\d\s{_SYMBOL}(?!\w)"  # after a number: 0.5 m, 10 s
    rf"|\bin\s{_SYMBOL}(?!\w)"  # after "in": U1 in N
    r"|\bSI\b"
)
"""A unit symbol where it can only be a unit."""

_DIM = r"(?:\d+|[nN](?:_\w+)?|k|[A-Z]{2}[A-Z0-9_]*)"
_DIM_EXPR = rf"{_DIM}(?:\s*[*+]\s*{_DIM})*"
SHAPE_PATTERN = re.compile(rf"\(\s*{_DIM_EXPR}\s*,(?:\s*{_DIM_EXPR}\s*,?)*\s*\)|\bshapes?\b")
"""An array shape: a tuple of sizes (integers, ``n``/``N``-names, ``k``, upper-case constants
such as ``ROW``) with a comma, or the word "shape"."""


def names_unit_or_shape(doc: str) -> bool:
    """Whether the docstring names a unit or an array shape (see the module docstring)."""
    return bool(UNIT_PATTERN.search(doc) or SHAPE_PATTERN.search(doc))


def _walk() -> tuple[list[ModuleType], list[str]]:
    modules, failures = [quadfield], []

    def record(name: str) -> None:
        failures.append(f"{name}: walk_packages could not import it")

    for info in pkgutil.walk_packages(quadfield.__path__, "quadfield.", onerror=record):
        try:
            modules.append(importlib.import_module(info.name))
        except Exception as exc:  # every import failure is reported
            failures.append(f"{info.name}: {type(exc).__name__}: {exc}")
    return modules, failures


MODULES, IMPORT_FAILURES = _walk()


def _is_function(obj: Any) -> bool:
    return inspect.isfunction(obj) or isinstance(obj, CPUDispatcher)


def _python_function(obj: Any) -> Any:
    return obj.py_func if isinstance(obj, CPUDispatcher) else obj


def _doc(obj: Any) -> str:
    """The object's own docstring ('' when missing or blank), never an inherited one."""
    doc = _python_function(obj).__doc__
    return doc.strip() if isinstance(doc, str) else ""


def _generated_class_doc(cls: type) -> str | None:
    """The docstring that dataclasses / namedtuple write when the class has none."""
    fields = getattr(cls, "_fields", None)
    if issubclass(cls, tuple) and isinstance(fields, tuple):
        args = ", ".join(fields) + ("," if len(fields) == 1 else "")
        return f"{cls.__name__}({args})"
    if dataclasses.is_dataclass(cls):
        try:
            return cls.__name__ + str(inspect.signature(cls)).replace(" -> None", "")
        except (TypeError, ValueError):
            return cls.__name__
    return None


def _class_doc(cls: type) -> str:
    doc = cls.__dict__.get("__doc__")
    if not isinstance(doc, str) or doc.strip() == (_generated_class_doc(cls) or "\0"):
        return ""
    return doc.strip()


def _members(cls: type) -> Iterator[tuple[str, Any]]:
    """Public callables defined in the class body itself: (name, object to read the doc of)."""
    for name, raw in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(raw, staticmethod | classmethod):
            raw = raw.__func__
        elif isinstance(raw, property):
            raw = raw.fget
        elif hasattr(raw, "func") and type(raw).__name__ == "cached_property":
            raw = raw.func
        if raw is None:
            continue
        if _is_function(raw):
            qualname = getattr(_python_function(raw), "__qualname__", "")
            if qualname.startswith(cls.__qualname__ + "."):
                yield name, raw
        elif inspect.isclass(raw) and raw.__qualname__.startswith(cls.__qualname__ + "."):
            yield name, raw


def _public(module: ModuleType) -> Iterator[tuple[str, Any]]:
    """(dotted name, object) for every public function, class and method the module defines."""
    for name, obj in vars(module).items():
        if name.startswith("_"):
            continue
        if _is_function(obj) or inspect.isclass(obj):
            if getattr(_python_function(obj), "__module__", None) != module.__name__:
                continue
            yield f"{module.__name__}.{name}", obj
            if inspect.isclass(obj):
                yield from _class_members(f"{module.__name__}.{name}", obj)


def _class_members(prefix: str, cls: type) -> Iterator[tuple[str, Any]]:
    for name, member in _members(cls):
        yield f"{prefix}.{name}", member
        if inspect.isclass(member):
            yield from _class_members(f"{prefix}.{name}", member)


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "class"
    return "compiled function" if isinstance(obj, CPUDispatcher) else "function"


def test_every_module_imports():
    assert not IMPORT_FAILURES, "modules that fail to import:\n" + "\n".join(IMPORT_FAILURES)


def test_walk_sees_the_package():
    names = {m.__name__ for m in MODULES}
    loop = {
        f"quadfield.sim.{name}"
        for name in (
            "stages",
            "closed_loop",
            "driver",
            "integrators",
            "compile",
            "status",
            "simulation",
        )
    }
    assert loop | {"quadfield.model.dynamics", "quadfield.sensors.laser", "quadfield.cli"} <= names
    kernels = [obj for m in MODULES for _, obj in _public(m) if isinstance(obj, CPUDispatcher)]
    assert kernels, "no numba dispatcher found: the walk misses the compiled kernels"


def test_public_objects_have_docstrings():
    missing = sorted(
        f"{name} ({_kind(obj)})"
        for module in MODULES
        for name, obj in _public(module)
        if not (_class_doc(obj) if inspect.isclass(obj) else _doc(obj))
    )
    assert not missing, f"{len(missing)} public objects without a docstring:\n" + "\n".join(missing)


def _in_numerics(module: ModuleType) -> bool:
    return any(module.__name__ == p or module.__name__.startswith(p + ".") for p in NUMERICS)


def _numerics_functions() -> Iterator[tuple[str, Any]]:
    """Module-level public functions (compiled or not) of the numerics packages."""
    for module in MODULES:
        if not _in_numerics(module):
            continue
        for name, obj in vars(module).items():
            if name.startswith("_") or not _is_function(obj):
                continue
            if _python_function(obj).__module__ == module.__name__:
                yield f"{module.__name__}.{name}", obj


def test_numerics_docstrings_name_units_or_shapes():
    functions = list(_numerics_functions())
    assert functions, "no numerics function found"
    silent = sorted(
        name for name, obj in functions if _doc(obj) and not names_unit_or_shape(_doc(obj))
    )
    assert not silent, (
        f"{len(silent)} numerics functions whose docstring names no unit or shape "
        "(a unit symbol in parentheses, after a number or 'in'; kg, rad, m/s, SI; a shape such "
        "as (n, 3)):\n" + "\n".join(silent)
    )


@pytest.mark.parametrize(
    "doc",
    [
        "Mass in kg.",
        "Thrust U1 (N).",
        "The clearance (m), negative inside.",
        "Position (m, world frame) and speed (m/s).",
        "Acceleration (m/s^2).",
        "Time of the stop (s).",
        "Yaw angle in rad.",
        "Body rates p, q, r (rad/s).",
        "The guard on U1 in N.",
        "A step of 0.001 s.",
        "Every quantity in SI units.",
        "Curvature (1/m).",
        "Returns (4,) rotor forces.",
        "Outputs (4, 4): x, y, z, psi and their derivatives.",
        "Ray directions (n, 3) in the body frame.",
        "The rows (n_out, N_COLUMNS).",
        "Directions, shape (horizontal_rays * vertical_rays, 3).",
        "The log (k, 7 + n_rays).",
        "The state (14,).",
        "An array of shape (n,).",
    ],
)
def test_unit_rule_accepts_units_and_shapes(doc):
    assert names_unit_or_shape(doc)


@pytest.mark.parametrize(
    "doc",
    [
        "Does things.",
        "The model of eq. (4).",
        "Eq. (4) as printed in the report.",
        "The field command of eqs. (32)–(33).",
        "Tracking law (eq. 21).",
        "The inverse of (3), exact.",
        "The chain integrates x^(4) = v.",
        "The goal (x, y, z, psi).",
        "The inputs (U1, U2, U3, U4) of the forces.",
        "The gradient of the radius.",
        "Replaces NaN by None.",
        "Each value(s) once.",
        "Fresh work arrays on n states.",
        "The model m g in hover.",
    ],
)
def test_unit_rule_refuses_equation_numbers_and_words(doc):
    assert not names_unit_or_shape(doc)


def test_checker_reads_kernels_and_ignores_generated_docs():
    from typing import NamedTuple

    from numba import njit

    @njit
    def kernel(x):
        """Doubles ``x`` (m)."""
        return 2.0 * x

    @njit
    def bare(x):
        return x

    @dataclasses.dataclass
    class Point:
        x_m: float

    class Pair(NamedTuple):
        a: float
        b: float

    assert isinstance(kernel, CPUDispatcher)
    assert _doc(kernel) == "Doubles ``x`` (m)."
    assert _doc(bare) == ""
    assert _class_doc(Point) == ""  # dataclasses writes "Point(x_m: float)"
    assert _class_doc(Pair) == ""  # namedtuple writes "Pair(a, b)"
