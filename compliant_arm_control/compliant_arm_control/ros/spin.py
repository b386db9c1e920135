"""Run nodes on one EventsExecutor until SIGINT/SIGTERM; every executable's main loop.

Exit codes: 0 after a stop request (whenever it came: during start-up, mid-cycle, during a parameter
update), 2 when a node's configuration is refused (one line on stderr naming the node and the reason).
"""
from __future__ import annotations

import gc
import os
import re
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions

from . import callback_trace
from .parameters import refuse_undeclared_names
from .shutdown import StopRequest, stop_on_signals

# What a node's constructor raises for a configuration it refuses (ArmConfigError,
# ParameterOverrideError, EnvironmentConfigError are ValueErrors; OSError: an output it cannot open).
CONFIGURATION_ERRORS = (ValueError, OSError)
SPIN_TIMEOUT_S = 0.1  # longest wait before the loop looks at the stop request again


def freeze_gc() -> None:
    """Take everything built so far out of the cyclic GC: it lives as long as the nodes, and a full
    collection over it (rclpy, numpy: ~36k objects) took 12-16 ms on a 2-core machine, longer than
    limb_states' 10-sample queue lasts at 1 kHz (and than limb_driver's 1 ms step)."""
    gc.collect()
    gc.freeze()


def spin_node(node_factory: Callable[[], Any], args: list[str] | None = None, name: str | None = None) -> int:
    """Run the node `node_factory()` builds until SIGINT/SIGTERM; exit code (0, or 2 if refused)."""
    label = name or Path(sys.argv[0]).name
    return spin_nodes([(label, node_factory)], args)


def spin_nodes(factories: Sequence[tuple[str, Callable[[], Any]]], args: list[str] | None = None) -> int:
    """Build the nodes (label, factory) in order and run them all on one EventsExecutor until stopped.

    A refused configuration is reported with the label of the node that refused it (exit 2); the nodes
    built before it are destroyed cleanly.
    """
    stop = stop_on_signals()
    if not _init(args, factories[0][0] if len(factories) == 1 else "arm_container"):
        return 2
    nodes: list[Any] = []
    try:
        for label, factory in factories:
            if stop.requested:
                return 0
            try:
                nodes.append(factory())
                refuse_undeclared_names(nodes[-1])
            except CONFIGURATION_ERRORS as exc:
                print(f"{label}: configuration error: {exc}", file=sys.stderr)
                return 2
        freeze_gc()
        trace = callback_trace.install(nodes)  # off unless COMPLIANT_ARM_CALLBACK_TRACE is set
        try:
            _spin_until_stopped(nodes, stop)
        finally:
            callback_trace.write(trace)
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _init(args: list[str] | None, label: str) -> bool:
    """rclpy.init without rclpy's signal handlers (ours only set the stop request); False (and one
    line on stderr) when the ROS arguments do not parse. rcl logs its own line about a parse failure
    before raising: what it writes to stderr during init is held back and shown only if init succeeds."""
    failure = None
    with _HeldStderr() as held:
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except _rclpy.RCLError as exc:
            held.discard()
            failure = _rcl_reason(str(exc))
    if failure is not None:
        print(f"{label}: invalid --ros-args: {failure}", file=sys.stderr)
    return failure is None


def _rcl_reason(text: str) -> str:
    """rcl's error text without the source locations and the generic prefix."""
    text = re.sub(r",? at /\S+:\d+", "", text.strip().splitlines()[0] if text.strip() else "cannot parse them")
    return text.removeprefix("failed to initialize rcl: ")


class _HeldStderr:
    """Redirect file descriptor 2 (C code's stderr too) to a temporary file; replay it on exit unless
    discarded."""

    def __enter__(self) -> _HeldStderr:
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        self._replay = True
        return self

    def discard(self) -> None:
        self._replay = False

    def __exit__(self, *_exc) -> None:
        sys.stderr.flush()
        os.dup2(self._saved, 2)
        os.close(self._saved)
        if self._replay:
            self._file.seek(0)
            sys.stderr.buffer.write(self._file.read())
            sys.stderr.flush()
        self._file.close()


def _spin_until_stopped(nodes: Sequence[Any], stop: StopRequest) -> None:
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        # spin_once in a loop: EventsExecutor.spin() of rclpy 7.1 leaves service requests (the
        # parameter services) unanswered and does not return on a signal.
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except ExternalShutdownException:
        pass
    finally:
        executor.shutdown()
