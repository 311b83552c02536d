"""Dynamic scheduling for numba's parallel loops: an atomic counter the threads take work from.

numba's ``prange`` deals its iterations to the threads up front (OpenMP's static schedule, also with
``parallel_chunksize``), so on a machine whose cores run at different speeds from moment to moment (a VM
sharing its host) the faster thread waits at the end of every loop. With :func:`fetch_add` each thread of a
``prange`` over the threads takes its next item when it comes free. Which thread computes an item never
changes the item's arithmetic, so results stay the same bits at any thread count.
"""

from __future__ import annotations

from numba.core import cgutils, types
from numba.extending import intrinsic


@intrinsic
def fetch_add(typingctx, counter, index, value):  # pragma: no cover - compiled
    """``old = counter[index]; counter[index] += value; return old`` as one atomic step (sequentially
    consistent), for a 1-D int64 array ``counter``; callable from compiled code only.

    Let the caller allocate ``counter`` and read it after the parallel function returns: numba 0.68 does not
    see the intrinsic write the array, and a read of an array the same parallel function allocated, after
    its ``prange``, gave the value from before the loop (seen while writing tests/solver/test_scheduling.py)."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64 and counter.ndim == 1):
        return None
    sig = types.int64(counter, types.intp, types.int64)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]])
        return builder.atomic_rmw("add", ptr, args[2], "seq_cst")

    return sig, codegen
