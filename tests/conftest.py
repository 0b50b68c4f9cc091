"""Test-wide settings: plots off-screen, ROS traffic isolated per test session, SIGINT as a terminal gives it."""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from riac_ros.run.domain import DomainLease

os.environ.setdefault('MPLBACKEND', 'Agg')
# Each pytest process talks DDS on a domain of its own and on this host only, so that
# concurrent test runs (and helpers' runs) never hear each other.
# A domain leased as riac run leases one (riac_ros.run.domain), held for this process's life: pytest-xdist's
# workers, riac runs and the tests' nodes started by hand (the ros_domain fixture) never share one.
_SESSION_DOMAIN = DomainLease()
os.environ.setdefault('ROS_DOMAIN_ID', str(_SESSION_DOMAIN.domain))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

# A suite started in the background of a non-interactive shell (`scripts/test &`, nohup) inherits SIGINT
# ignored, and so would every node and run it starts (StopSignals leaves an ignored SIGINT alone, as the
# shell intends): the tests that stop them with SIGINT, as Ctrl-C does, need it as a terminal gives it.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

#: The project's root (the checkout).
ROOT = Path(__file__).resolve().parent.parent

#: The RTHS benchmark's records, beside the project (not shipped with it).
SHARED_RECORDS = ROOT.parent / 'shared' / 'records'


@pytest.fixture
def ros_domain() -> Iterator[Callable[[], int]]:
    """Lease a DDS domain of its own (call once per domain needed); all are released after the test."""
    leases: list[DomainLease] = []

    def lease() -> int:
        leases.append(DomainLease())
        return leases[-1].domain

    yield lease
    for held in leases:
        held.release()
