"""Arrays without their reference count, for the compiled per-sample paths (issue 27).

numba counts references to every array it passes or binds: an atomic increment and decrement
of the array's memory-info block at each call that takes it (each member of a tuple of arrays
too), and each local name bound to it. The plant's per-sample call chain takes its tables as
tuples of some forty arrays, and these atomics were 63 % to 73 % of the effects plant's CPU time
(perf, issue 27). `borrowed(a)` is `a` with no memory-info block: numba's reference counting
skips a null block, so the same code runs on it without the atomics. The arithmetic, and so
every result, is unchanged.

Only for arrays that a caller keeps alive for as long as the borrowed view is used (the
arguments of the function that makes the view): the view owns nothing.
"""
from __future__ import annotations

from numba import config, njit, types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def _without_meminfo(typingctx, arr):
    """The array `arr` with a null memory-info block and no parent object (a borrowed view)."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        view = cgutils.create_struct_proxy(arr)(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return arr(arr), codegen


@njit(cache=True)
def borrowed(a):
    """`a` as a view that numba does not reference-count (valid while `a` itself is alive).

    Parameters
    ----------
    a : numpy.ndarray
        Any array (any dtype, rank and layout).

    Returns
    -------
    numpy.ndarray
        The same data, shape and strides, with no memory-info block.
    """
    return _without_meminfo(a)


if config.DISABLE_JIT:  # interpreted (NUMBA_DISABLE_JIT=1): no reference counts to skip, and no intrinsics
    def borrowed(a):  # noqa: F811 -- the interpreted stand-in
        """`a` itself (interpreted numba has no reference counts)."""
        return a
