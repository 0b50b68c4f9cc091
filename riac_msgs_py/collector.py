"""Python's cyclic garbage collector paused for a real-time loop (pure).

A collection of the oldest generation stops every thread of the process for about 0.1 s (rclpy,
numpy, scipy and python-control make a large heap; the README's Real-time tolerances says how it
was measured): in real time that is a stall of about a hundred steps. The objects alive when the
loop starts are collected once and frozen out of later collections, and collection waits until
the loop is over.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def garbage_collection_paused(pause: bool = True) -> Iterator[None]:
    """Pause the cyclic garbage collector for the ``with`` block (nothing if not ``pause``).

    Nested blocks, or another thread's block inside this one, change nothing: the collector
    resumes when the block that paused it ends.
    """
    if not pause or not gc.isenabled():
        yield
        return
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.unfreeze()
