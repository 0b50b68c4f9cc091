"""Compiled step kernels: the one place that says how riac compiles its per-sample numerics.

A core's step (the actuator's sub-steps, the damper's Bouc-Wen solve, a controller's product)
is a few dozen floating-point operations, which CPython spends tens of microseconds on; a study
steps them hundreds of millions of times.  :func:`kernel` compiles such a function with numba
(LLVM) on its first call and caches the machine code beside the module, so that later processes
load it.  The compiled code does the same IEEE operations in the same order as the Python source
(no ``fastmath``: no reassociation, no fused multiply-add), so a kernel gives the numbers its
source gives, bit for bit; ``NUMBA_DISABLE_JIT=1`` runs the source itself.

A kernel takes floats, ints and preallocated numpy arrays, writes its state into those arrays,
and returns a float: nothing is allocated per call.  It keeps the GIL: a call lasts about a
microsecond, and releasing the GIL for it (numba's ``nogil``) handed it, at every call, to
whichever thread was waiting (the real-time pacer; then also the bag's writer thread), so that a
node's step waited for that thread's turn: in a composed lockstep run the MR damper's step took
43 us with ``nogil`` and 9 us without (2.4 us called alone).  Compiling one takes about a second, loading it
from the cache a few tens of milliseconds: each core calls :func:`warm_up` when it is built, so that
neither happens at the first sample of a run, where a node's watchdog would see a stall.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np

Function = TypeVar('Function', bound=Callable[..., Any])


#: Every kernel made by :func:`kernel`, by qualified name.
KERNELS: dict[str, Any] = {}


def kernel(function: Function) -> Function:
    """``function`` compiled in nopython mode on its first call, cached on disk (the GIL kept)."""
    compiled = numba.njit(cache=True)(function)
    KERNELS[f'{function.__module__}.{function.__qualname__}'] = compiled
    return cast(Function, compiled)


def compiled_signatures() -> dict[str, int]:
    """How many argument types each kernel has been compiled (or loaded from the cache) for so far."""
    return {name: len(compiled.signatures) for name, compiled in KERNELS.items()}


@kernel
def product(matrix: Any, vector: Any, out: Any) -> None:
    """``out = matrix @ vector``, each row summed left to right from 0.0 (the same digits on every machine).

    BLAS's product sums in an order of its own, which depends on the library and its threads.
    """
    for row in range(matrix.shape[0]):
        total = 0.0
        for column in range(matrix.shape[1]):
            total += matrix[row, column] * vector[column]
        out[row] = total


def warm_up(function: Callable[..., Any], *arguments: Any) -> None:
    """Compile ``function`` for these arguments' types (or load it from the cache) now, by a call on copies.

    The arrays (also inside tuples) are copied, so nothing of the caller's state changes. A copy
    keeps a read-only array read-only: numba compiles a read-only array's call apart from a
    writable one's, and a warm-up on a writable copy would leave that compilation to the first
    sample of the run.
    """
    function(*(_copy(argument) for argument in arguments))


def _copy(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        copy = value.copy()
        copy.flags.writeable = value.flags.writeable
        return copy
    if isinstance(value, tuple):
        return tuple(_copy(item) for item in value)
    return value
