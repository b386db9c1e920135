"""Split a recording into segments of constant commanded Cartesian stiffness K.

The commanded K comes from the controller's status stream (ControllerStatus.target_stiffness, with
applied_stiffness showing the ramp; a change of target_damping, the desired D beside K, also starts a
segment) or from /parameter_events setting `cartesian_stiffness` on the stiffness controller. After each change the ramp and the mechanism's transient are dropped: a segment
starts `settle_time` after the ramp is complete (or after the change when the ramp is not recorded).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

STIFFNESS_PARAMETER = "cartesian_stiffness"
CONTROLLER_NODE = "stiffness_controller"
DEFAULT_SETTLE_TIME = 1.0  # [s] after a change (or its ramp) before samples are used


@dataclass(frozen=True)
class Command:
    """A commanded K taking effect at `time` [s]; `ramp_done` when the controller had fully applied it."""

    time: float
    stiffness: np.ndarray  # (3, 3) SI
    mode: str = "cartesian_stiffness"
    ramp_done: float | None = None
    damping: np.ndarray | None = None  # (3, 3) desired D [SI] when recorded (issue 18)


@dataclass(frozen=True)
class Segment:
    """Samples with t_start <= t < t_end share one commanded K (`desired`, None when unknown)."""

    t_start: float
    t_end: float
    desired: np.ndarray | None
    mode: str | None = None
    command_time: float | None = None
    desired_damping: np.ndarray | None = None  # (3, 3) D commanded beside K [SI], None when not recorded

    def mask(self, times: np.ndarray) -> np.ndarray:
        """Boolean mask of `times` inside this segment."""
        t = np.asarray(times, float)
        return (t >= self.t_start) & (t < self.t_end)


def _as_matrix(row: Sequence[float], what: str) -> np.ndarray:
    k = np.asarray(row, dtype=float)
    if k.size != 9:
        raise ValueError(f"{what} must have 9 entries (row-major 3x3), got {k.size}")
    return k.reshape(3, 3)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.allclose(a, b, rtol=1e-9, atol=1e-12))


def commands_from_status(times: np.ndarray, target_stiffness: np.ndarray, applied_stiffness: np.ndarray | None = None,
                         modes: Sequence[str] | None = None, tolerance: float = 1e-6,
                         target_damping: np.ndarray | None = None) -> list[Command]:
    """Commands from a ControllerStatus stream: one per change of target_stiffness (or mode, or target_damping).

    times (M,), target_stiffness (M, 9), applied_stiffness (M, 9) or None, modes (M,) or None,
    target_damping (M, 9) or None (bags from before the field). The ramp is done at the first status,
    from the change on, whose applied K equals the target within `tolerance` relative to the largest |K|
    entry (D's ramp, as long as K's, is not in the status: a change of D alone is settled by settle_time).
    """
    t = np.asarray(times, float)
    target = np.asarray(target_stiffness, float).reshape(len(t), -1)
    if target.shape[1] != 9:
        raise ValueError(f"target_stiffness must have 9 entries per status, got {target.shape[1]}")
    applied = None if applied_stiffness is None else np.asarray(applied_stiffness, float).reshape(len(t), 9)
    damping = None if target_damping is None else np.asarray(target_damping, float).reshape(len(t), 9)
    order = np.argsort(t, kind="stable")
    starts: list[int] = []
    for j, i in enumerate(order):
        if j == 0:
            starts.append(i)
            continue
        prev = order[j - 1]
        changed = not _same(target[i], target[prev]) or (modes is not None and modes[i] != modes[prev]) \
            or (damping is not None and not _same(damping[i], damping[prev]))
        if changed:
            starts.append(i)
    commands = []
    rank = {int(i): j for j, i in enumerate(order)}
    for n, i in enumerate(starts):
        end_rank = rank[starts[n + 1]] if n + 1 < len(starts) else len(order)
        ramp_done = None
        if applied is not None:
            scale = max(float(np.max(np.abs(target[i]))), 1e-12)
            for j in order[rank[i]:end_rank]:
                if np.max(np.abs(applied[j] - target[i])) <= tolerance * scale:
                    ramp_done = float(t[j])
                    break
        commands.append(Command(time=float(t[i]), stiffness=target[i].reshape(3, 3),
                                mode="cartesian_stiffness" if modes is None else str(modes[i]),
                                ramp_done=ramp_done, damping=None if damping is None else damping[i].reshape(3, 3)))
    return commands


def _node_matches(node: str, controller_node: str) -> bool:
    node = node.strip()
    return node == controller_node or node.rstrip("/").split("/")[-1] == controller_node.strip("/")


def commands_from_parameter_events(events: Iterable[tuple[float, str, str, Sequence[float]]],
                                   controller_node: str = CONTROLLER_NODE,
                                   parameter: str = STIFFNESS_PARAMETER) -> list[Command]:
    """Commands from /parameter_events: (stamp [s], node, parameter name, double_array_value) tuples.

    Only `parameter` on a node named `controller_node` (any namespace, or a fully qualified name) counts;
    a parameter event is published only for accepted values, so each one is a command.
    """
    commands: list[Command] = []
    for stamp, node, name, value in sorted(events, key=lambda e: e[0]):
        if name != parameter or not _node_matches(node, controller_node):
            continue
        k = _as_matrix(value, f"{parameter} on {node}")
        if commands and _same(k, commands[-1].stiffness):
            continue
        commands.append(Command(time=float(stamp), stiffness=k))
    return commands


def segments_from_commands(commands: Sequence[Command], t_begin: float, t_end: float,
                           settle_time: float = DEFAULT_SETTLE_TIME, end_guard: float = 0.0,
                           commands_start_recording: bool = False) -> list[Segment]:
    """Segments of constant K between `t_begin` and `t_end` [s], ramp + `settle_time` dropped after changes.

    The first command of a status stream is not a change but the state at the start of the recording
    (`commands_start_recording=True`): its segment starts at t_begin unless a ramp was still in progress.
    Time before the first real change has an unknown K (desired None). `end_guard` is removed before each
    change (one status period, since the change happened up to that long before it was seen).
    """
    if settle_time < 0:
        raise ValueError(f"settle_time must be >= 0 s, got {settle_time}")
    if t_end < t_begin:
        raise ValueError(f"t_end {t_end} is before t_begin {t_begin}")
    if not commands:
        return [Segment(t_begin, t_end, None)]
    cmds = sorted(commands, key=lambda c: c.time)
    segments: list[Segment] = []
    if cmds[0].time > t_begin and not commands_start_recording:
        segments.append(Segment(t_begin, cmds[0].time - end_guard, None))
    for n, c in enumerate(cmds):
        stop = cmds[n + 1].time - end_guard if n + 1 < len(cmds) else t_end
        initial = n == 0 and commands_start_recording
        if initial and (c.ramp_done is None or c.ramp_done <= c.time):
            start = t_begin  # no ramp seen at the start of the recording
        else:
            start = (c.ramp_done if c.ramp_done is not None else c.time) + settle_time
        start, stop = max(start, t_begin), min(stop, t_end)
        if stop > start:
            segments.append(Segment(start, stop, c.stiffness, mode=c.mode, command_time=c.time,
                                    desired_damping=c.damping))
    return segments
