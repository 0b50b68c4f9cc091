"""Compiled kernels are compiled (or loaded from the cache) when a node is built, never at its first samples.

A real-time run through the bridge, the first after a fresh install, faulted at step 17: the pacing
node's first commit compiled a product for the read-only mass matrix (about a second), and the
target, whose clock had started, predicted, held and then tripped its own interlock.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numba
import numpy as np
import pytest

from riac_msgs_py.compiled import compiled_signatures, warm_up
from tests.conftest import ROOT


@numba.njit
def _total(values: Any) -> float:
    result = 0.0
    for value in values:
        result += value
    return result


def test_warm_up_keeps_a_read_only_array_read_only() -> None:
    values = np.arange(4.0)
    values.setflags(write=False)
    warm_up(_total, values)
    assert numba.typeof(values) in [signature[0] for signature in _total.signatures]
    assert not values.flags.writeable  # the caller's array is untouched


def test_warm_up_calls_on_copies() -> None:
    @numba.njit
    def clear(values: Any) -> float:
        values[:] = 0.0
        return 0.0

    values = np.ones(3)
    warm_up(clear, values)
    assert values.tolist() == [1.0, 1.0, 1.0]


@pytest.fixture
def ros_context() -> Iterator[None]:
    rclpy = pytest.importorskip('rclpy')
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # rclpy's own would outlive the test
    yield
    rclpy.try_shutdown()


@pytest.mark.ros
@pytest.mark.parametrize('params', ['setup_a.yaml', 'setup_b.yaml', 'benchmark.yaml'])
def test_the_pacing_nodes_first_steps_compile_nothing(ros_context: None, params: str) -> None:
    from numerical_substructure.node import SubstructureNode

    node = SubstructureNode([str(ROOT / 'params' / params)])
    try:
        built = compiled_signatures()
        for step, force in enumerate((0.0, 12.5, -3.0)):
            node.begin_step(step)
            node.commit_step(step, force)
        assert compiled_signatures() == built
    finally:
        node.destroy_node()
