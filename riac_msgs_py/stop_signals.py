"""SIGTERM and SIGINT as a request to stop a run safely, not as the end of the process (no rclpy).

rclpy's own handlers shut the context down on SIGINT and SIGTERM, after which a node can no
longer publish: the actuator could not ramp to its safe position, nor the recorder hear it. A
riac process instead initialises rclpy without signal handlers and installs :class:`StopSignals`:
the first signal is noted, the spinning loop sees it and faults its nodes (every actuator then
ramps down at its bounded rate and the run ends as after any fault). Later signals are counted and
change nothing: the ramp is never cut short, and an exception raised from a signal handler could
land inside an rclpy callback, where it aborts the process mid-ramp. A process orphaned by
``riac run`` gets SIGTERM from the kernel (PR_SET_PDEATHSIG) and once more when a subreaper it was
handed to ends; SIGKILL still ends a process at once.

SIGINT is left alone where it is ignored: a job started in the background of a non-interactive
shell (``nohup riac run ... &``) inherits SIGINT ignored, as the shell intends; SIGTERM stops it.
Used as a context manager, the previous handlers come back at its end; off the main thread
(where Python allows no handler) it installs nothing.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType
from typing import Any


class StopSignals:
    """Note SIGTERM and SIGINT (unless ignored) as a stop request; see the module docstring."""

    def __init__(self) -> None:
        self.received: signal.Signals | None = None
        self.repeats = 0
        self._previous: dict[signal.Signals, Any] = {}

    def install(self) -> StopSignals:
        """Handle SIGTERM, and SIGINT unless it is ignored; return self."""
        if threading.current_thread() is not threading.main_thread():
            return self
        for signum in (signal.SIGTERM, signal.SIGINT):
            previous = signal.getsignal(signum)
            if previous is not signal.SIG_IGN:
                self._previous[signum] = previous
                signal.signal(signum, self.handler)
        return self

    def restore(self) -> None:
        """Put the handlers back that :meth:`install` replaced."""
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()

    def __enter__(self) -> StopSignals:
        return self.install()

    def __exit__(self, *exc: object) -> None:
        self.restore()

    def handler(self, signum: int, _frame: FrameType | None) -> None:
        """The first signal is a stop request; later ones are only counted (see the module docstring)."""
        if self.received is not None:
            self.repeats += 1
            return
        self.received = signal.Signals(signum)

    @property
    def cause(self) -> str:
        """The stop request as a fault cause (``stopped by SIGTERM``); empty while none came."""
        return f'stopped by {self.received.name}' if self.received is not None else ''


def process_ending(code: int) -> str:
    """How a process ended, from its exit code as ``subprocess`` gives it: ``by SIGKILL``, ``with exit code 3``."""
    return f'by {signal.Signals(-code).name}' if code < 0 else f'with exit code {code}'
