"""SIGINT/SIGTERM -> a stop request that the spin loop reads (no exception inside a callback).

rclpy's own handler shuts the context down from the signal, so a callback that is running publishes
into a dead context ("publisher's context is invalid") and the node dies with exit 1; Python's default
SIGINT raises KeyboardInterrupt wherever the main thread is (start-up imports included) and SIGTERM
kills the process. These handlers only set a flag: the spin loop stops between callbacks, destroys
the nodes, then shuts the context down. This module imports nothing of ROS, so an executable installs
the handlers as its first statement (before rclpy and numpy load).
"""
from __future__ import annotations

import signal
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Set once SIGINT or SIGTERM arrived (after install())."""

    def __init__(self) -> None:
        self.signal: int | None = None

    @property
    def requested(self) -> bool:
        return self.signal is not None

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        self.signal = signum

    def install(self) -> StopRequest:
        """Make SIGINT and SIGTERM set this request (idempotent)."""
        for sig in STOP_SIGNALS:
            signal.signal(sig, self._on_signal)
        return self


# One per process: the executable's first line installs it, the spin loop reads it.
STOP = StopRequest()


def stop_on_signals() -> StopRequest:
    """Install the process's stop handlers for SIGINT and SIGTERM and return the request."""
    return STOP.install()


def ignore_signals_from_now() -> None:
    """Ignore SIGINT/SIGTERM while the interpreter finalises: it restores the default actions of the
    signals Python handled, so a signal in the last milliseconds would kill the process (exit -2)
    instead of letting it return its own exit code."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
