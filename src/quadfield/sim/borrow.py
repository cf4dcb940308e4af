"""Borrowed array views for the compiled loop: the same array without its reference count.

Numba counts references to every array that a compiled function receives or binds, with
atomic increments and decrements. In the closed loop these land on every RK4 stage (the
inlined stages bind the loop's scratch arrays and the world), where they cost about half of
the loop's time. ``borrowed(a)`` returns a view of ``a`` (same data, shape, strides and type)
whose memory-info pointer is null, so counting its references compiles to nothing.

A borrowed view does not keep ``a`` alive. The rules: borrow only arrays that the function was
passed (its caller holds them for the whole call) or that it allocated itself and passes to
``keep_alive`` after the last use of the views (Numba frees an array right after the last
use of its variable); never return a borrowed view or store it anywhere that outlives the
call.
"""

from typing import Any

import numpy as np
from numba import types
from numba.core import cgutils, config
from numba.extending import intrinsic, overload


@intrinsic
def _borrowed(typingctx: Any, arr: Any) -> Any:
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        src = context.make_array(arr)(context, builder, value=args[0])
        view = context.make_array(arr)(context, builder)
        for field in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(view, field, getattr(src, field))
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return arr(arr), codegen


@intrinsic
def _keep_alive(typingctx: Any, arr: Any) -> Any:
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return context.get_dummy_value()

    return types.none(arr), codegen


def borrowed(arr: np.ndarray) -> np.ndarray:
    """A view of ``arr`` that compiled code does not reference-count (see the module text).

    In compiled code the view shares ``arr``'s data, shape (any), strides and type and must not outlive it;
    called from Python (``NUMBA_DISABLE_JIT=1``) it returns ``arr`` itself."""
    return arr


def keep_alive(arr: np.ndarray) -> None:
    """Use ``arr`` (any shape) here, so compiled code keeps it allocated at least until this
    point (for arrays whose borrowed views are used before it). Generates no code."""


@overload(borrowed, inline="always")
def _borrowed_compiled(arr):  # type: ignore[no-untyped-def]
    if not isinstance(arr, types.Array):
        return None

    def impl(arr):  # type: ignore[no-untyped-def]
        return _borrowed(arr)

    return impl


@overload(keep_alive, inline="always")
def _keep_alive_compiled(arr):  # type: ignore[no-untyped-def]
    if not isinstance(arr, types.Array):
        return None

    def impl(arr):  # type: ignore[no-untyped-def]
        _keep_alive(arr)

    return impl


borrowed_view: Any = borrowed
keep_alive_now: Any = keep_alive
if not getattr(config, "DISABLE_JIT", False):
    # the intrinsics themselves: no overload to resolve at every use (faster to compile)
    borrowed_view, keep_alive_now = _borrowed, _keep_alive
"""``borrowed`` and ``keep_alive`` for compiled code that uses them many times."""
