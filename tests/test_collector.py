"""The garbage collector paused for a real-time loop, and resumed after it, also when the loop raises or nests."""

from __future__ import annotations

import gc

import pytest

from riac_msgs_py.collector import garbage_collection_paused


def test_garbage_collection_is_paused_in_the_block_and_resumed_after() -> None:
    seen: list[tuple[bool, int]] = []

    def fault_while_pacing() -> None:
        with garbage_collection_paused():
            seen.append((gc.isenabled(), gc.get_freeze_count()))
            raise RuntimeError('a fault in the pacing thread')

    assert gc.isenabled()
    with pytest.raises(RuntimeError):
        fault_while_pacing()
    enabled, frozen = seen[0]
    assert not enabled
    assert frozen > 0
    assert gc.isenabled()
    assert gc.get_freeze_count() == 0


def test_a_nested_block_leaves_the_collector_to_the_outer_one() -> None:
    with garbage_collection_paused():
        with garbage_collection_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()  # the inner block's end did not resume it
        assert gc.get_freeze_count() > 0
    assert gc.isenabled()
    assert gc.get_freeze_count() == 0


def test_not_pausing_changes_nothing() -> None:
    with garbage_collection_paused(pause=False):
        assert gc.isenabled()
        assert gc.get_freeze_count() == 0
