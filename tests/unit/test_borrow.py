"""Borrowed views: the owner's data without reference counting, and the owner kept alive."""

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from quadfield.sim.borrow import borrowed, keep_alive


@njit(cache=False)
def _fill_through_view(a):
    view = borrowed(a)
    for i in range(view.shape[0]):
        for j in range(view.shape[1]):
            view[i, j] = 10.0 * i + j
    return view.shape[0], view.shape[1], view.strides[0], view.strides[1]


def test_view_writes_the_owner_with_its_shape_and_strides() -> None:
    for owner in (np.zeros((3, 4)), np.zeros((4, 6))[:, ::2], np.zeros((5, 3)).T):
        expected = 10.0 * np.arange(owner.shape[0])[:, None] + np.arange(owner.shape[1])
        shape0, shape1, s0, s1 = _fill_through_view(owner)
        assert (shape0, shape1) == owner.shape
        assert (s0, s1) == owner.strides
        np.testing.assert_array_equal(owner, expected)


@intrinsic
def _has_meminfo(typingctx, arr):
    """True when the array carries a memory-info pointer (the target of reference counting)."""

    def codegen(context, builder, signature, args):
        ary = context.make_array(arr)(context, builder, value=args[0])
        return cgutils.is_not_null(builder, ary.meminfo)

    return types.boolean(arr), codegen


@njit(cache=False)
def _meminfo_flags(a):
    local = np.zeros(3)
    return (
        _has_meminfo(a),
        _has_meminfo(borrowed(a)),
        _has_meminfo(local),
        _has_meminfo(borrowed(local)),
    )


def test_borrowed_view_has_nothing_to_count() -> None:
    passed, passed_view, local, local_view = _meminfo_flags(np.ones(4))
    assert passed and local  # ordinary arrays are reference counted ...
    assert not passed_view and not local_view  # ... their borrowed views are not


@njit(cache=False)
def _owner_outlives_its_views(n):
    owner = np.empty(64)
    view = borrowed(owner)
    for i in range(64):
        view[i] = i
    checksum = 0.0
    for k in range(n):  # allocations that would reuse the owner's memory were it freed
        other = np.full(64, -1.0)
        checksum += other[k % 64]
    total = 0.0
    for i in range(64):
        total += view[i]
    keep_alive(owner)
    return total, checksum


def test_keep_alive_holds_the_owner_until_its_views_are_done() -> None:
    total, checksum = _owner_outlives_its_views(200)
    assert total == sum(range(64))
    assert checksum == -200.0


def test_plain_python_returns_the_array_itself() -> None:
    a = np.ones(3)
    assert borrowed(a) is a
    assert keep_alive(a) is None
