"""The loop's stages: the registry, the rotor-force clamp (the first stage added through it),
and the borrowed views kept inside the driver."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import quadfield
from quadfield.errors import InputError
from quadfield.model.allocation import forces_from_inputs
from quadfield.sim import stages
from quadfield.sim.compile import compile_run
from quadfield.sim.stages import KERNELS, SLOTS, RotorClamp

SRC = Path(quadfield.__file__).parent


def test_every_slot_record_has_its_kernels():
    needed = {
        "sensor": {"sample", "sense"},
        "planner": {"plan"},
        "filter": {"filter"},
        "controller": {"control", "state_derivative"},
        "allocation": {"allocate", "forces"},
        "plant": {"linearized", "observe", "model_view", "thrust", "derivative"},
    }
    assert set(SLOTS) == set(needed)
    for slot, records in SLOTS.items():
        for record in records:
            assert needed[slot] <= set(vars(KERNELS[record])), (slot, record)
    assert set(KERNELS) == {r for records in SLOTS.values() for r in records}


def test_compile_picks_the_stages_from_the_scenario():
    sc = quadfield.load_scenario("report-sim1")
    spec = compile_run(sc).spec
    assert [type(getattr(spec, f)).__name__ for f in
            ("sensor", "planner", "filter", "controller", "allocation", "plant")] == [
        "ExactSensor", "FieldPlanner", "NoFilter", "FeedbackLinearization", "Allocation",
        "ModelPlant"]  # fmt: skip
    clamped = compile_run(quadfield.load_scenario("report-sim1", ["rotor_limits.max_force_N=3"]))
    assert clamped.spec.allocation == RotorClamp(0.0, 3.0)


@pytest.mark.parametrize("lo, hi", [(0.0, 2.0), (-5.0e5, 5.0e5)])
def test_sim1_with_a_binding_rotor_clamp_respects_it_everywhere(lo, hi):
    """The report preset's yaw channel asks for ~1e6 N rotor forces (E2): any band binds."""
    free = quadfield.simulate(quadfield.load_scenario("report-sim1"))
    sc = quadfield.load_scenario(
        "report-sim1", [f"rotor_limits.min_force_N={lo}", f"rotor_limits.max_force_N={hi}"]
    )
    res = quadfield.simulate(sc)
    F = np.stack([res.F1, res.F2, res.F3, res.F4], axis=1)
    assert np.all(lo <= F) and np.all(hi >= F)
    # it binds: the free run's forces leave the band, the clamped run sits on its edges
    F_free = np.stack([free.F1, free.F2, free.F3, free.F4], axis=1)
    assert F_free.min() < lo or F_free.max() > hi
    assert np.any(lo == F) or np.any(hi == F)
    # the logged inputs are those of the clamped forces (eq. 2), and the plant got them
    U2 = res.F3 - res.F1
    np.testing.assert_allclose(res.U2, U2, rtol=0, atol=1e-9 * max(1.0, abs(hi)))
    assert not np.array_equal(res.rows, free.rows)
    assert res.metrics["min_rotor_force_N"] >= lo


def test_a_loose_clamp_changes_nothing():
    """Only rounding: the forces round trip U -> F -> U costs about eps |U4| ~ 2e-10 N per
    evaluation here (|U4| ~ 1e6 N, E2), which the loop carries to ~1e-8 over 5 s."""
    free = quadfield.simulate(quadfield.load_scenario("report-sim1", ["duration_s=5"]))
    loose = quadfield.simulate(
        quadfield.load_scenario(
            "report-sim1",
            ["duration_s=5", "rotor_limits.min_force_N=-1e12", "rotor_limits.max_force_N=1e12"],
        )
    )
    np.testing.assert_allclose(loose.rows, free.rows, rtol=1e-9, atol=1e-7)


def test_the_clamp_needs_rotors():
    sc = quadfield.load_scenario("report-sim1", ["rotor_limits.max_force_N=3"])
    with pytest.raises(InputError) as info:
        quadfield.simulate(sc, "chain")
    assert info.value.key == "rotor_limits"
    with pytest.raises(InputError) as info:
        quadfield.load_scenario(
            "report-sim1", ["rotor_limits.min_force_N=3", "rotor_limits.max_force_N=3"]
        )
    assert info.value.key == "rotor_limits.min_force_N"


def test_clamped_forces_kernel_against_the_allocation():
    F = stages._clamped_forces(0.5, 2.0, 6.0, 1.0, -3.0, 0.7)
    raw = forces_from_inputs(6.0, 1.0, -3.0, 0.7)
    assert tuple(min(max(f, 0.5), 2.0) for f in raw) == F


def test_borrowed_views_stay_inside_the_driver():
    """Borrowed views rely on numba internals: only sim/driver.py (and sim/borrow.py, which
    defines them) may use them."""
    users = {
        p.relative_to(SRC).as_posix()
        for p in SRC.rglob("*.py")
        if re.search(r"borrow(ed|ed_view|_tree)\s*\(|keep_alive", p.read_text())
    }
    assert users == {"sim/borrow.py", "sim/driver.py"}


def test_numba_is_pinned_to_the_tested_range():
    import tomllib

    import numba

    text = (SRC.parent.parent / "pyproject.toml").read_text()
    deps = tomllib.loads(text)["project"]["dependencies"]
    (pin,) = [d for d in deps if d.startswith("numba")]
    low, high = re.match(r"numba>=([\d.]+),<([\d.]+)$", pin).groups()
    version = tuple(int(v) for v in numba.__version__.split(".")[:2])
    assert (
        tuple(int(v) for v in low.split(".")[:2])
        <= version
        < tuple(int(v) for v in high.split(".")[:2])
    )
