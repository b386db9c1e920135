"""`identify BAG [--json] [--out DIR]`: Cartesian stiffness per segment of a recorded MCAP bag.

Pipeline: limb_states (l_i, F_i) -> pose X by forward kinematics, external wrench W = -B(X) F ->
segments of constant commanded K (controller_status or /parameter_events) -> least squares per segment
(000_ce02b1a2665016a5.txt Sec. 3.3) -> JSON / text / report. A bag that drives a single limb is a
frequency-response sweep (eqs 30-31, servo bandwidth) instead.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .bag_reader import BagError, BagWarning, bag_files, read_bag
from .design_plots import workspace_section
from .identification import (
    AXES,
    IdentificationError,
    MotionThresholds,
    cartesian_samples,
    estimate_velocity,
    identify_stiffness,
    relative_error,
    transmission_matrices,
)
from .paper_table1 import match_table1_experiment, to_paper_units
from .report import SegmentResult, format_number, result_json, sweep_json, write_report, write_sweep_plots
from .segments import (
    DEFAULT_SETTLE_TIME,
    Segment,
    commands_from_parameter_events,
    commands_from_status,
    segments_from_commands,
)

LIMB_STATES = "limb_states"
CONTROLLER_STATUS = "controller_status"
PARAMETER_EVENTS = "/parameter_events"
ACTUATOR_SETPOINTS = "actuator_setpoints"
LIMB_NAMES = ("limb_1", "limb_2", "limb_3")
MIN_SEGMENT_SAMPLES = 50
PASSIVE_MODES = ("passive", "hold")  # motors still: K = B diag(K_act) B^T

EPILOG = """\
segments:
  A segment is a stretch of constant commanded K, taken from controller_status (target_stiffness; the
  ramp is seen in applied_stiffness) or else from /parameter_events setting cartesian_stiffness on
  stiffness_controller. After each change the ramp plus --settle-time seconds are dropped. A bag with
  no record of commanded K is one segment ("desired": null). In passive/hold mode the desired K is the
  passive stiffness B diag(K_act) B^T at the segment's mean pose.

fit (per segment):
  W = W0 + K (X - X_mean) + D dX/dt, least squares: "stiffness" is the six-parameter symmetric K (as the
  paper), "stiffness_full" the nine-parameter K. stderr are autocorrelation-robust (Newey-West);
  "stderr_iid" the naive ones. Too little motion in a direction is an error naming that direction.
  W = -B(X) F is the quasi-static wrench: move slowly (inertia of the end effector is not modelled).

--json prints (SI: N/m, N/rad, N, N m/rad):
  {"segments": [{"t_start": s, "t_end": s, "samples": n, "stiffness": 3x3, "stderr": 3x3,
                 "desired": 3x3|null, "stiffness_full", "relative_error", "table1_experiment", ...}],
   "skipped": [{"t_start", "t_end", "samples", "desired", "reason"}], "time_origin": s, ...}
  Times are seconds after the first message of the bag (receive time); time_origin is that instant
  (s since the epoch).

report (--out DIR):
  report.md / report.html: per segment the paper-style table (desired, identified ± stderr, the 2002
  hardware's K for Table 1 experiments; SI beside N/cm, N/rad, N·cm/rad) and force-versus-displacement
  plots per axis (Figs 13-15); sweep Bode plots; the det B / cond B map over the workspace at the
  recorded mean θ with the recorded path (workspace_map.png); identification.json as --json.

frequency response (sweep bags):
  --frequency-response LIMB analyses a sine sweep on limb LIMB (1-3, or "auto": the one limb whose
  setpoint moves): servo q/q_des with q = l + F/K_act and q_des = r_des + d (needs actuator_setpoints),
  its bandwidth as the -90 deg phase frequency (the paper's 24 Hz) and the -3 dB frequency, and F/l
  beside eqs 30-31 when the limb length moves. Time base: the limb_states header stamps (the sample
  clock); each setpoint takes effect after the last limb_states sample received before it (transport
  latency would otherwise shift the phase). Without the flag, a bag in which no segment can be
  identified but exactly one limb is driven is analysed this way automatically. JSON key
  "frequency_response"; plots in --out. The half-period delay of the setpoint staircase is removed
  ("hold_delay"); keep 2 pi f A below the actuator speed limit or the saturated servo lags more.

exit status: 0 success, 2 bad arguments, unreadable bag, missing limb_states, nothing identifiable.
"""


class IdentifyError(ValueError):
    """A bag that cannot be identified; the message says what is missing or wrong."""


class Progress:
    """A one-line progress bar on stderr (only when enabled)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self._last = -1

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        pct = int(100 * done / total)
        if pct == self._last and done < total:
            return
        self._last = pct
        bar = "#" * (pct // 4)
        sys.stderr.write(f"\ridentify: {stage:<12} [{bar:<25}] {pct:3d}%")
        if done >= total:
            sys.stderr.write("\n")
            self._last = -1
        sys.stderr.flush()

    def note(self, text: str) -> None:
        if self.enabled:
            sys.stderr.write(f"identify: {text}\n")
            sys.stderr.flush()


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
    return np.asarray(data[field], float)[:, [names.index(n) for n in LIMB_NAMES]]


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
    files = bag_files(path)
    wanted = [LIMB_STATES, CONTROLLER_STATUS, PARAMETER_EVENTS, ACTUATOR_SETPOINTS]
    if progress:
        progress.note(f"reading {', '.join(wanted)} from {path}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagWarning)  # listed in bag.warnings, printed by the caller
        bag = read_bag(files, wanted, missing_ok=True)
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
        cmds = commands_from_status(rec.status_t, fields["target_stiffness"], applied, modes)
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
    idx = np.flatnonzero(keep)[::max(1, decimate)]
    cart = cartesian_samples(config.geometry, rec.lengths[idx], rec.forces[idx], rec.rates[idx],
                             progress=(lambda d, n: progress("kinematics", d, n)) if progress else None)
    t = rec.t[idx]
    results = []
    for n, seg in enumerate(segments, 1):
        m = seg.mask(t) & cart.valid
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
        result = SegmentResult(n, seg, None, desired, dsource, table1, None, x, w, v)
        dropped = int(np.sum(seg.mask(t) & ~cart.valid))
        if len(x) < MIN_SEGMENT_SAMPLES:
            result.error = (f"only {len(x)} usable samples (need {MIN_SEGMENT_SAMPLES})"
                            + (f"; {dropped} had no assembly: {cart.first_error}" if dropped else ""))
        else:
            try:
                result.identification = identify_stiffness(x, w, v, thresholds=thresholds or MotionThresholds())
            except IdentificationError as exc:
                result.error = str(exc)
        results.append(result)
        if progress:
            progress("fitting", n, len(segments))
    return results


def _load_config(path: str | None) -> Any:
    from compliant_arm_control.arm_config import ArmConfig, default_arm_config_path, load_arm_config

    if path:
        return load_arm_config(path)
    try:
        return load_arm_config(default_arm_config_path())
    except (FileNotFoundError, ValueError):
        return ArmConfig.default()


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


def _limb_sweep(rec: Recording, config: Any, limb: int | None, k_des: float | None
                ) -> tuple[dict[str, Any], Any, Any, float | None]:
    from .frequency_response import LimbModel, analyse_limb_sweep, sweep_limb

    if limb is None:
        limb = sweep_limb(rec.lengths, None if rec.setpoints is None else
                          np.column_stack([np.interp(rec.t, rec.setpoints_t, rec.setpoints[:, i]) for i in range(3)]))
        if limb is None:
            raise IdentifyError("no single limb is driven in this bag (setpoints/lengths of two or more limbs "
                                "move); give --frequency-response 1, 2 or 3")
    model = LimbModel.from_limb_parameters(config.limbs, limb)
    t, sp_t, sp = sample_clock_times(rec)
    sweep = analyse_limb_sweep(t, rec.lengths, rec.forces, limb, model, sp_t, sp,
                               free_length=float(config.limbs.free_length[limb]))
    source = "argument" if k_des is not None else None
    if k_des is None and rec.status is not None and "joint_stiffness" in rec.status.fields:
        k = np.asarray(rec.status.fields["joint_stiffness"], float).reshape(-1, 3, 3)[:, limb, limb]
        if np.isfinite(k).any():
            k_des, source = float(np.nanmedian(k)), "controller_status.joint_stiffness"
    if k_des is None and sweep.stiffness is not None:
        low = sweep.stiffness.band(0.0, np.inf, 0.8)
        if len(low):
            k_des, source = float(-np.median(low.response.real[:3])), "low-frequency F/l"
    return sweep_json(sweep, model, k_des, source), sweep, model, k_des


def _rows(k: np.ndarray, se: np.ndarray | None = None) -> list[str]:
    if se is None:
        return ["  ".join(f"{format_number(v):>10}" for v in row) for row in k]
    return ["  ".join(f"{format_number(v):>10} ± {e:<7.2g}" for v, e in zip(row, erow, strict=True)) for row, erow in zip(k, se, strict=True)]


def _text_summary(results: Sequence[SegmentResult]) -> str:
    lines = []
    for r in results:
        head = f"segment {r.index}: t = {r.segment.t_start:.3f} … {r.segment.t_end:.3f} s, {r.samples} samples"
        lines.append(head + (f", Table 1 experiment {r.table1.number}" if r.table1 else ""))
        if r.identification is None:
            lines.append(f"  not identified: {r.error}")
            continue
        fit = r.identification.symmetric
        lines.append("  identified K ± stderr [N/m, N/rad; N, N·m/rad]:")
        lines += ["    " + row for row in _rows(fit.stiffness, fit.stderr)]
        lines.append("  identified K [paper units N/cm, N/rad, N·cm/rad]:")
        lines += ["    " + row for row in _rows(to_paper_units(fit.stiffness))]
        if r.desired is not None:
            lines.append("  desired K [paper units]:")
            lines += ["    " + row for row in _rows(to_paper_units(r.desired))]
            rel = np.abs(relative_error(fit.stiffness, r.desired))
            i, j = np.unravel_index(np.argmax(rel), rel.shape)
            lines.append(f"  largest relative error: {100 * rel[i, j]:.2f} % (K{AXES[i]}{AXES[j]})")
        else:
            lines.append("  desired K: not recorded")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="identify", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Identify the Cartesian stiffness K of the arm from an MCAP bag (limb_states: position = "
                    "limb length l_i [m], effort = F_i [N]), per segment of constant commanded K.")
    p.add_argument("bag", help="a .mcap file or a rosbag2 bag directory")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout (SI units)")
    p.add_argument("--out", metavar="DIR", help="write report.md, report.html, identification.json and PNG plots")
    p.add_argument("--config", metavar="ARM_YAML",
                   help="arm parameter file (default: compliant_arm_control's config/arm.yaml)")
    p.add_argument("--settle-time", type=float, default=DEFAULT_SETTLE_TIME, metavar="S",
                   help=f"seconds dropped after a stiffness change or its ramp (default {DEFAULT_SETTLE_TIME})")
    p.add_argument("--min-motion", type=float, nargs=3, metavar=("X", "Y", "THETA"),
                   default=MotionThresholds().min_rms,
                   help="minimum RMS motion per direction [m m rad] (default %(default)s)")
    p.add_argument("--no-damping", action="store_true", help="fit without the velocity (damping) term")
    p.add_argument("--decimate", type=int, default=1, metavar="N", help="use every N-th limb_states sample")
    p.add_argument("--frequency-response", metavar="LIMB", choices=["1", "2", "3", "auto"],
                   help="analyse a sine sweep on limb LIMB (1-3 or auto) instead of identifying K")
    p.add_argument("--k-des", type=float, metavar="N_PER_M",
                   help="desired limb stiffness for the eq 30/31 model of a sweep (default: from the bag)")
    p.add_argument("--no-html", action="store_true", help="with --out, write report.md only")
    p.add_argument("--progress", action="store_true", help="show progress on stderr even when it is not a terminal")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    progress = Progress(args.progress or sys.stderr.isatty())

    def fail(message: str) -> int:
        print(f"identify: error: {message}", file=sys.stderr)
        return 2

    if args.decimate < 1:
        return fail(f"--decimate must be >= 1, got {args.decimate}")
    if args.settle_time < 0:
        return fail(f"--settle-time must be >= 0 s, got {args.settle_time}")
    if any(not v > 0 for v in args.min_motion):
        return fail(f"--min-motion values must be > 0, got {args.min_motion}")
    try:
        config = _load_config(args.config)
        rec = load_recording(args.bag, progress)
    except (BagError, IdentifyError, OSError, ValueError) as exc:
        return fail(str(exc))
    for w in rec.warnings:
        print(f"identify: warning: {w}", file=sys.stderr)

    extra: dict[str, Any] = {"bag": str(args.bag), "time_origin": rec.origin_ns * 1e-9}
    results: list[SegmentResult] = []
    sweep = None
    try:
        if args.frequency_response is None:
            results = identify_recording(
                rec, config, settle_time=args.settle_time, thresholds=MotionThresholds(tuple(args.min_motion)),
                damping=not args.no_damping, decimate=args.decimate, progress=progress)
        if args.frequency_response is not None or not any(r.identification for r in results):
            limb = None if args.frequency_response in (None, "auto") else int(args.frequency_response) - 1
            try:
                sweep = _limb_sweep(rec, config, limb, args.k_des)
            except (IdentifyError, ValueError) as exc:
                if args.frequency_response is not None:
                    raise
                progress.note(f"not a single-limb sweep either: {exc}")
            else:
                if args.frequency_response is None:
                    print(f"identify: no segment identifiable; limb {sweep[1].limb + 1} is driven alone, "
                          "so the bag is analysed as a frequency-response sweep", file=sys.stderr)
                extra["frequency_response"] = sweep[0]
    except (IdentifyError, ValueError) as exc:
        return fail(str(exc))

    doc = result_json(results, extra)
    if args.out:
        sections, paths = [], []
        if sweep is not None:
            paths, section = write_sweep_plots(args.out, sweep[1], sweep[2], sweep[3])
            sections.append(section)
        png, section = workspace_section(args.out, config, results)
        paths.append(png)
        sections.append(section)
        preamble = [f"Bag: `{Path(args.bag).name}`; time origin {rec.origin_ns * 1e-9:.3f} s (epoch); "
                    f"settle time {args.settle_time} s; damping term {'off' if args.no_damping else 'on'}."]
        write_report(args.out, results, preamble=preamble, extra_sections=sections, json_doc=doc,
                     html_report=not args.no_html)
    if args.json:
        print(json.dumps(doc))
    else:
        if results:
            print(_text_summary(results))
        if sweep is not None:
            fr = sweep[0]
            def hz(v: float | None) -> str:
                return "— (not crossed)" if v is None else f"{v:.2f} Hz"

            print(f"limb {fr['limb']} sweep: servo -90° at {hz(fr['phase_crossover_hz'])} (model "
                  f"{fr['model']['natural_frequency_hz']:.2f} Hz), -3 dB at {hz(fr['minus_3db_hz'])} (model "
                  f"{fr['model']['minus_3db_hz']:.2f} Hz)")
    if not any(r.identification for r in results) and sweep is None:
        reasons = "; ".join(f"segment {r.index} (t = {r.segment.t_start:.2f} … {r.segment.t_end:.2f} s): {r.error}"
                            for r in results) or "no segment left after dropping the settle time"
        return fail(f"no segment could be identified: {reasons}")
    for r in results:
        if r.identification is None:
            print(f"identify: warning: segment {r.index} skipped: {r.error}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
