"""What identify reads from a bag and how it cuts it: limb_states (and the optional command and setpoint
topics) as arrays, segments of constant commanded K, and the per-segment stiffness fits.

Pipeline: limb_states (l_i, F_i) -> pose X by forward kinematics, external wrench W = -B(X) F (Sugar &
Kumar 2002, eq 41) -> segments of constant commanded K (controller_status or /parameter_events) -> least
squares per segment (Sugar & Kumar 2002, Sec. 3.3).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from compliant_arm_control.safety import LIMB_NAMES  # the joint names of limb_states

from .bag_reader import BagWarning, read_bag
from .identification import (
    IdentificationError,
    MotionThresholds,
    cartesian_samples,
    estimate_velocity,
    identify_stiffness,
    transmission_matrices,
)
from .paper_table1 import match_table1_experiment
from .report import SegmentResult
from .segments import (
    DEFAULT_SETTLE_TIME,
    Segment,
    commands_from_parameter_events,
    commands_from_status,
    segments_from_commands,
)

if TYPE_CHECKING:
    from .identify_output import Progress

LIMB_STATES = "limb_states"
CONTROLLER_STATUS = "controller_status"
PARAMETER_EVENTS = "/parameter_events"
ACTUATOR_SETPOINTS = "actuator_setpoints"
MIN_SEGMENT_SAMPLES = 50
FIT_THREADS = 2  # segments fitted at once
PASSIVE_MODES = ("passive", "hold")  # motors still: K = B diag(K_act) B^T
DAMPED_MODES = ("cartesian_stiffness", "force")  # where the controller adds its D (passive keeps it unused)


class IdentifyError(ValueError):
    """A bag that cannot be identified; the message says what is missing or wrong."""



@dataclass
class Recording:
    """What identification needs from a bag, times in seconds after `origin_ns`."""

    t: np.ndarray
    lengths: np.ndarray
    rates: np.ndarray
    forces: np.ndarray
    origin_ns: int
    status: Any | None
    status_t: np.ndarray | None
    events: list[tuple[float, str, str, Sequence[float]]]
    setpoints: np.ndarray | None
    setpoints_t: np.ndarray | None
    warnings: list[str]
    stamps: np.ndarray | None = None  # limb_states header stamps (the sample clock), same origin as t


def _joint_columns(data: Any, topic: str, field: str) -> np.ndarray:
    names = list(data.names)
    missing = [n for n in LIMB_NAMES if n not in names]
    if missing:
        raise IdentifyError(f"{topic} has no joint {', '.join(missing)} (joints: {', '.join(names) or 'none'})")
    columns = [names.index(n) for n in LIMB_NAMES]
    values = np.asarray(data[field], float)
    if columns == list(range(values.shape[1])):  # the usual order: no copy of an hour's columns
        return values
    return values[:, columns]


def _parameter_value(value: Any) -> Sequence[float] | None:
    if not isinstance(value, dict):
        return None
    for key in ("double_array_value", "integer_array_value"):
        v = value.get(key)
        if v is not None and len(v):
            return [float(x) for x in v]
    return None


def _parameter_events(data: Any, t: np.ndarray) -> list[tuple[float, str, str, Sequence[float]]]:
    events = []
    nodes = data["node"]
    for key in ("new_parameters", "changed_parameters"):
        if key not in data.fields:
            continue
        for i, params in enumerate(data[key]):
            for p in params if isinstance(params, (list, tuple)) else []:
                value = _parameter_value(p.get("value")) if isinstance(p, dict) else None
                if value is not None:
                    events.append((float(t[i]), str(nodes[i]), str(p.get("name")), value))
    return events


def load_recording(path: str | Path, progress: Progress | None = None) -> Recording:
    """Read limb_states and the optional command/setpoint topics of a bag."""
    wanted = [LIMB_STATES, CONTROLLER_STATUS, PARAMETER_EVENTS, ACTUATOR_SETPOINTS]
    if progress:
        progress.note(f"reading {', '.join(wanted)} from {path}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagWarning)  # listed in bag.warnings, printed by the caller
        bag = read_bag(path, wanted, missing_ok=True)
    messages = list(bag.warnings)

    def get(name: str) -> Any | None:
        return bag[name] if name in bag else None

    limb = get(LIMB_STATES)
    if limb is None:
        topics = f"its topics: {', '.join(bag.topics_seen) or 'none'}"
        if messages:
            raise IdentifyError(f"{path}: no {LIMB_STATES} topic could be read, the bag is damaged: "
                                f"{'; '.join(messages)}; {topics}")
        raise IdentifyError(f"{path}: the bag has no {LIMB_STATES} topic (sensor_msgs/JointState); {topics}")
    if len(limb) == 0:
        damage = f"; the bag is damaged: {'; '.join(messages)}" if messages else ""
        raise IdentifyError(f"{path}: {limb.topic} has no messages{damage}")
    if limb.type_name != "sensor_msgs/msg/JointState":
        raise IdentifyError(f"{path}: {limb.topic} is {limb.type_name}, expected sensor_msgs/msg/JointState")
    parts = [d for d in (get(n) for n in wanted) if d is not None and len(d)]
    origin = min(int(d.log_time[0]) for d in parts)

    def rel(d: Any) -> np.ndarray:
        return (np.asarray(d.log_time, np.int64) - origin) * 1e-9

    status = get(CONTROLLER_STATUS)
    status = status if status is not None and len(status) else None
    events_topic = get(PARAMETER_EVENTS)
    events = _parameter_events(events_topic, rel(events_topic)) if events_topic is not None and len(events_topic) else []
    setpoints = get(ACTUATOR_SETPOINTS)
    sp, sp_t = None, None
    if setpoints is not None and len(setpoints):
        sp, sp_t = _joint_columns(setpoints, setpoints.topic, "position"), rel(setpoints)
    return Recording(
        t=rel(limb), lengths=_joint_columns(limb, limb.topic, "position"),
        rates=_joint_columns(limb, limb.topic, "velocity"), forces=_joint_columns(limb, limb.topic, "effort"),
        origin_ns=origin, status=status, status_t=None if status is None else rel(status), events=events,
        setpoints=sp, setpoints_t=sp_t, warnings=messages,
        stamps=(np.asarray(limb.publish_time, np.int64) - origin) * 1e-9)


def find_segments(rec: Recording, settle_time: float) -> tuple[list[Segment], str | None]:
    """Segments from controller_status, else /parameter_events, else the whole bag."""
    period = float(np.median(np.diff(rec.t))) if len(rec.t) > 1 else 1e-9
    t0, t1 = float(rec.t[0]), float(rec.t[-1]) + period  # the last sample's interval ends one period later
    if rec.status is not None and "target_stiffness" in rec.status.fields:
        fields = rec.status.fields
        applied = fields.get("applied_stiffness")
        modes = list(fields["mode"]) if "mode" in fields else None
        cmds = commands_from_status(rec.status_t, fields["target_stiffness"], applied, modes,
                                    target_damping=fields.get("target_damping"))
        period = float(np.median(np.diff(rec.status_t))) if len(rec.status_t) > 1 else 0.0
        segs = segments_from_commands(cmds, t0, t1, settle_time, end_guard=period, commands_start_recording=True)
        return segs, "controller_status"
    cmds = commands_from_parameter_events(rec.events)
    if cmds:
        return segments_from_commands(cmds, t0, t1, settle_time), "parameter_events"
    return segments_from_commands([], t0, t1), None


def identify_recording(rec: Recording, config: Any, *, settle_time: float = DEFAULT_SETTLE_TIME,
                       thresholds: MotionThresholds | None = None, damping: bool = True,
                       decimate: int = 1, progress: Progress | None = None) -> list[SegmentResult]:
    """Identify K in every segment of a recording."""
    from compliant_arm_control.stiffness import passive_stiffness

    segments, source = find_segments(rec, settle_time)
    keep = np.zeros(len(rec.t), bool)
    for s in segments:
        keep |= s.mask(rec.t)
    if decimate > 1:
        keep = np.flatnonzero(keep)[::decimate]
    t, lengths, forces, rates = (np.compress(keep, a, axis=0) if keep.dtype == bool else a[keep]
                                 for a in (rec.t, rec.lengths, rec.forces, rec.rates))
    cart = cartesian_samples(config.geometry, lengths, forces, rates,
                             progress=(lambda d, n: progress("kinematics", d, n)) if progress else None)
    results = []
    ordered = len(t) < 2 or bool(np.all(np.diff(t) >= 0))
    for n, seg in enumerate(segments, 1):
        m = _rows_of(seg, t, cart.valid, ordered)
        x, w = cart.poses[m], cart.wrenches[m]
        desired, dsource = seg.desired, (source if seg.desired is not None else None)
        if seg.mode in PASSIVE_MODES and len(x):
            b = transmission_matrices(config.geometry, x.mean(axis=0)[None])[0]
            desired, dsource = passive_stiffness(b, config.limbs.spring_stiffness), "passive"
        elif seg.mode is not None and seg.mode != "cartesian_stiffness":
            desired, dsource = None, None
        v = None
        if damping and len(x):
            v = cart.velocities[m] if cart.velocities is not None else estimate_velocity(t[m], x)
        table1 = match_table1_experiment(desired) if desired is not None else None
        result = SegmentResult(n, seg, None, desired, dsource, table1, None, x, w, v, times=t[m],
                               lengths=lengths[m], forces=forces[m],
                               desired_damping=seg.desired_damping if seg.mode in DAMPED_MODES else None)
        dropped = int(np.sum(seg.mask(t))) - len(x)
        if len(x) < MIN_SEGMENT_SAMPLES:
            result.error = (f"only {len(x)} usable samples (need {MIN_SEGMENT_SAMPLES})"
                            + (f"; {dropped} had no assembly: {cart.first_error}" if dropped else ""))
        results.append(result)
    _fit_segments([r for r in results if r.error is None], thresholds or MotionThresholds(), progress)
    return results


def _rows_of(seg: Segment, t: np.ndarray, valid: np.ndarray, ordered: bool) -> slice | np.ndarray:
    """The segment's usable samples: a slice (views, no copies of hour-long arrays) when the times are
    in order and all of them have an assembly, else a boolean mask."""
    if ordered:
        lo, hi = (int(i) for i in np.searchsorted(t, [seg.t_start, seg.t_end], side="left"))
        if valid[lo:hi].all():
            return slice(lo, hi)
    return seg.mask(t) & valid


def _fit_segments(results: Sequence[SegmentResult], thresholds: MotionThresholds, progress: Progress | None) -> None:
    """identify_stiffness of each segment, two at a time (numpy releases the GIL in its loops and BLAS)."""
    def fit(r: SegmentResult) -> None:
        try:
            r.identification = identify_stiffness(r.poses, r.wrenches, r.velocities, thresholds=thresholds)
        except IdentificationError as exc:
            r.error = str(exc)

    with ThreadPoolExecutor(max_workers=FIT_THREADS) as pool:
        for n, _ in enumerate(pool.map(fit, results), 1):
            if progress:
                progress("fitting", n, len(results))


def sample_clock_times(rec: Recording) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Times of limb_states and actuator_setpoints on the limb_states' own sample clock, for a sweep.

    Receive times carry the transport's latency and jitter, which shift the servo phase (1 ms is 8.6°
    at 24 Hz). So limb_states are placed at their header stamps (the instants the encoders were read),
    and a setpoint received after sample k (and before k+1) holds from t_k on: a driver applies a
    setpoint from its next step, and the recorder sees both topics in the order the driver does. The
    setpoints come back as that zero-order hold, one per step (the last received if several were).
    Falls back to receive times when the stamps do not increase (unstamped or restarted clocks).
    Returns (sample times, setpoint times, setpoints).
    """
    if rec.setpoints is None or rec.stamps is None or len(rec.t) < 2 or not np.all(np.diff(rec.stamps) > 0) \
            or not np.all(np.diff(rec.t) >= 0):
        return rec.t, rec.setpoints_t, rec.setpoints
    after = np.searchsorted(rec.t, rec.setpoints_t, side="right") - 1  # last sample received before
    # the setpoint in effect over each step [t_k, t_k+1): the last one received after sample k or earlier
    current = np.searchsorted(after, np.arange(len(rec.t)), side="right") - 1
    steps = np.flatnonzero(current >= 0)
    period = float(np.median(np.diff(rec.stamps)))
    return rec.stamps, rec.stamps[steps] + 1e-3 * period, rec.setpoints[current[steps]]
