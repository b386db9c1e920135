"""`identify BAG [--json] [--out DIR]`: Cartesian stiffness per segment of a recorded MCAP bag.

Pipeline (recording.py): limb_states (l_i, F_i) -> pose X by forward kinematics, external wrench
W = -B(X) F -> segments of constant commanded K (controller_status or /parameter_events) -> least
squares per segment (Sugar & Kumar 2002, Sec. 3.3) -> JSON / text / report. A bag that drives a single
limb is a frequency-response sweep (Sugar & Kumar 2002, eq 30–31, servo bandwidth) instead.
main() runs the named steps: parse and check the arguments, check the output folder, read the arm
configuration and the bag, identify (or analyse the sweep), write the report, print the result.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bag_reader import BagError
from .cli_arguments import (
    EXIT_OK,
    OneLineParser,
    integer,
    number,
    output_directory,
    run_tool,
)
from .design_plots import workspace_section
from .identification import MotionThresholds
from .identify_output import Progress, print_warnings, strict_json, sweep_line, text_summary
from .recording import (  # noqa: F401 - the names identify has always offered
    ACTUATOR_SETPOINTS,
    CONTROLLER_STATUS,
    LIMB_NAMES,
    LIMB_STATES,
    MIN_SEGMENT_SAMPLES,
    PARAMETER_EVENTS,
    PASSIVE_MODES,
    IdentifyError,
    Recording,
    find_segments,
    identify_recording,
    load_recording,
    sample_clock_times,
)
from .report import SegmentResult, result_json, sweep_json, write_report, write_sweep_plots
from .segments import DEFAULT_SETTLE_TIME

EPILOG = """\
segments:
  A segment is a stretch of constant commanded K, taken from controller_status (target_stiffness; the
  ramp is seen in applied_stiffness) or else from /parameter_events setting cartesian_stiffness on
  stiffness_controller. After each change the ramp plus --settle-time seconds are dropped. A bag with
  no record of commanded K is one segment ("desired": null). In passive/hold mode the desired K is the
  passive stiffness B diag(K_act) B^T at the segment's mean pose. A change of the commanded damping
  (controller_status.target_damping) also starts a segment; "desired_damping" is that D (N s/m, N s/rad;
  N s, N m s/rad; null when not recorded or not applied, as in passive mode).

fit (per segment):
  W = W0 + K (X - X_mean) + D dX/dt, least squares: "stiffness" is the six-parameter symmetric K (as the
  paper), "stiffness_full" the nine-parameter K. stderr are autocorrelation-robust (Newey-West);
  "stderr_iid" the naive ones. Too little motion in a direction is an error naming that direction.
  W = -B(X) F is the quasi-static wrench: move slowly (inertia of the end effector is not modelled).

--json prints (SI: N/m, N/rad, N, N m/rad):
  {"segments": [{"t_start": s, "t_end": s, "samples": n, "stiffness": 3x3, "stderr": 3x3,
                 "desired": 3x3|null, "stiffness_full", "relative_error", "table1_experiment",
                 "damping": 3x3, "damping_stderr": 3x3, "desired_damping": 3x3|null, ...}],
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
  beside eq 30–31 when the limb length moves. Time base: the limb_states header stamps (the sample
  clock); each setpoint takes effect after the last limb_states sample received before it (transport
  latency would otherwise shift the phase). Without the flag, a bag in which no segment can be
  identified but exactly one limb is driven is analysed this way automatically. JSON key
  "frequency_response"; plots in --out. The half-period delay of the setpoint staircase is removed
  ("hold_delay"); keep 2 pi f A below the actuator speed limit or the saturated servo lags more.
  A sweep drives one limb with the others still: --frequency-response on a limb that is not driven
  alone is an error (exit 2) naming how much each limb moves. A -90 deg or -3 dB frequency the sweep
  does not reach is printed as "not reached up to F Hz" (null in JSON).

bag folders and damage:
  A rosbag2 folder is read as its metadata.yaml lists it; .mcap files it does not list are named on
  stderr and not read; a metadata.yaml that is not rosbag2 metadata is named and the folder's .mcap
  files are read in split order. A damaged bag loses only what is damaged: each skipped chunk or byte
  range is named on stderr with the time span lost, and identification uses the rest.

exit status: 0 success (warnings on stderr say what was lost), 1 an internal error (one line; please
  report it), 2 bad arguments, an unreadable bag, missing limb_states, nothing identifiable; an error
  is one line on stderr.
"""


@dataclass
class Analysis:
    """What the bag gave: identified segments and/or a sweep, and what to tell the user about it."""

    results: list[SegmentResult] = field(default_factory=list)
    sweep: tuple[dict[str, Any], Any, Any, float | None] | None = None
    sweep_instead: str | None = None  # why the bag was analysed as a sweep without being asked


def _load_config(path: str | None) -> Any:
    from compliant_arm_control.arm_config import ArmConfig, default_arm_config_path, load_arm_config

    if path:
        try:
            return load_arm_config(path)
        except (OSError, ValueError, TypeError, KeyError) as exc:
            raise IdentifyError(f"--config {path}: {exc}") from None
    try:
        return load_arm_config(default_arm_config_path())
    except (FileNotFoundError, ValueError):
        return ArmConfig.default()


def _driven_limb(rec: Recording, limb: int | None) -> int:
    """The limb to analyse as a sweep: the one driven alone (auto), or the one asked for if it is."""
    from .frequency_response import sweep_limb

    signal = rec.lengths if rec.setpoints is None else np.column_stack(
        [np.interp(rec.t, rec.setpoints_t, rec.setpoints[:, i]) for i in range(3)])
    driven = sweep_limb(rec.lengths, None if rec.setpoints is None else signal)
    what = "setpoints" if rec.setpoints is not None else "lengths"
    spread = ", ".join(f"{1e3 * v:.3g}" for v in np.nanstd(signal, axis=0))
    if driven is None:
        asked = "--frequency-response: " if limb is not None else ""
        raise IdentifyError(f"{asked}no single limb is driven in this bag, so it is not a sweep (the {what} of "
                            f"limbs 1, 2, 3 move {spread} mm rms; a sweep drives one limb and holds the others)")
    if limb is not None and limb != driven:
        raise IdentifyError(f"--frequency-response {limb + 1}: limb {limb + 1} is not the swept limb, limb "
                            f"{driven + 1} is (the {what} of limbs 1, 2, 3 move {spread} mm rms); give "
                            f"--frequency-response {driven + 1} or auto")
    return driven


def _limb_sweep(rec: Recording, config: Any, limb: int | None, k_des: float | None
                ) -> tuple[dict[str, Any], Any, Any, float | None]:
    from .frequency_response import LimbModel, analyse_limb_sweep

    limb = _driven_limb(rec, limb)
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


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="identify", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Identify the Cartesian stiffness K of the arm from an MCAP bag (limb_states: position = "
                    "limb length l_i [m], effort = F_i [N]), per segment of constant commanded K.")
    p.add_argument("bag", help="a .mcap file or a rosbag2 bag directory")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout (SI units)")
    p.add_argument("--out", metavar="DIR", help="write report.md, report.html, identification.json and PNG plots")
    p.add_argument("--config", metavar="ARM_YAML",
                   help="arm parameter file (default: compliant_arm_control's config/arm.yaml)")
    p.add_argument("--settle-time", type=number(at_least=0.0), default=DEFAULT_SETTLE_TIME, metavar="S",
                   help=f"seconds dropped after a stiffness change or its ramp (>= 0, default {DEFAULT_SETTLE_TIME})")
    p.add_argument("--min-motion", type=number(above=0.0), nargs=3, metavar=("X", "Y", "THETA"),
                   default=MotionThresholds().min_rms,
                   help="minimum RMS motion per direction [m m rad], each > 0 (default %(default)s)")
    p.add_argument("--no-damping", action="store_true", help="fit without the velocity (damping) term")
    p.add_argument("--decimate", type=integer(at_least=1), default=1, metavar="N",
                   help="use every N-th limb_states sample (N >= 1)")
    p.add_argument("--frequency-response", metavar="LIMB", choices=["1", "2", "3", "auto"],
                   help="analyse a sine sweep on limb LIMB (1-3 or auto) instead of identifying K")
    p.add_argument("--k-des", type=number(above=0.0), metavar="N_PER_M",
                   help="desired limb stiffness (> 0) for the servo model of a sweep (Sugar & Kumar 2002, eq 30, eq 31) (default: from the bag)")
    p.add_argument("--no-html", action="store_true", help="with --out, write report.md only")
    p.add_argument("--progress", action="store_true", help="show progress on stderr even when it is not a terminal")
    return p


# ------------------------------------------------------------------------------------ the steps

def _read_inputs(args: argparse.Namespace, progress: Progress) -> tuple[Any, Recording]:
    config = _load_config(args.config)
    try:
        rec = load_recording(args.bag, progress)
    except (BagError, OSError) as exc:
        raise IdentifyError(str(exc)) from None
    return config, rec


def _analyse(rec: Recording, config: Any, args: argparse.Namespace, progress: Progress) -> Analysis:
    """Identify K per segment; a sweep when asked, or when nothing is identifiable and one limb is driven."""
    found = Analysis()
    if args.frequency_response is None:
        found.results = identify_recording(
            rec, config, settle_time=args.settle_time, thresholds=MotionThresholds(tuple(args.min_motion)),
            damping=not args.no_damping, decimate=args.decimate, progress=progress)
        if any(r.identification for r in found.results):
            return found
    limb = None if args.frequency_response in (None, "auto") else int(args.frequency_response) - 1
    try:
        found.sweep = _limb_sweep(rec, config, limb, args.k_des)
    except (IdentifyError, ValueError) as exc:
        if args.frequency_response is not None:
            raise IdentifyError(str(exc)) from None
        progress.note(f"not a single-limb sweep either: {exc}")
        return found
    if args.frequency_response is None:
        found.sweep_instead = (f"no segment identifiable ({_reasons(found.results)}); limb "
                               f"{found.sweep[1].limb + 1} is driven alone, so the bag is analysed as a "
                               f"frequency-response sweep")
    return found


def _reasons(results: Sequence[SegmentResult]) -> str:
    return "; ".join(f"segment {r.index} (t = {r.segment.t_start:.2f} … {r.segment.t_end:.2f} s): {r.error}"
                     for r in results) or "no segment left after dropping the settle time"


def _write_report(out: Path, args: argparse.Namespace, config: Any, rec: Recording, found: Analysis,
                  doc: dict[str, Any]) -> None:
    try:
        sections, paths = [], []
        if found.sweep is not None:
            paths, section = write_sweep_plots(out, found.sweep[1], found.sweep[2], found.sweep[3])
            sections.append(section)
        png, section = workspace_section(out, config, found.results)
        paths.append(png)
        sections.append(section)
        preamble = [f"Bag: `{Path(args.bag).name}`; time origin {rec.origin_ns * 1e-9:.3f} s (epoch); "
                    f"settle time {args.settle_time} s; damping term {'off' if args.no_damping else 'on'}."]
        write_report(out, found.results, preamble=preamble, extra_sections=sections, json_doc=doc,
                     html_report=not args.no_html, config=config)
    except OSError as exc:
        raise IdentifyError(f"--out {args.out}: cannot write the report ({exc.strerror or exc})") from None


def _print_result(args: argparse.Namespace, found: Analysis, doc: dict[str, Any]) -> None:
    if args.json:
        print(json.dumps(doc, allow_nan=False))
    else:
        if found.results and found.sweep_instead is None:
            print(text_summary(found.results))
        if found.sweep is not None:
            print(sweep_line(doc["frequency_response"]))
    if found.sweep_instead is not None:
        print(f"identify: {found.sweep_instead}", file=sys.stderr)
    elif args.json:  # the text summary says why a segment was skipped; JSON readers get it here once
        for r in found.results:
            if r.identification is None:
                print(f"identify: warning: segment {r.index} skipped: {r.error}", file=sys.stderr)


def _run(args: argparse.Namespace) -> int:
    progress = Progress(args.progress or sys.stderr.isatty())
    try:
        out = None if args.out is None else output_directory("--out", args.out)
    except ValueError as exc:
        raise IdentifyError(str(exc)) from None
    config, rec = _read_inputs(args, progress)
    found = _analyse(rec, config, args, progress)
    if not any(r.identification for r in found.results) and found.sweep is None:
        damage = f"; the bag is damaged: {'; '.join(rec.warnings)}" if rec.warnings else ""
        raise IdentifyError(f"no segment could be identified: {_reasons(found.results)}{damage}")
    extra: dict[str, Any] = {"bag": str(args.bag), "time_origin": rec.origin_ns * 1e-9}
    if found.sweep is not None:
        extra["frequency_response"] = found.sweep[0]
    doc = strict_json(result_json(found.results, extra))
    print_warnings(rec.warnings)
    if out is not None:
        _write_report(out, args, config, rec, found, doc)
    _print_result(args, found, doc)
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit status (0 done, 1 internal error, 2 bad input)."""
    return run_tool("identify", build_parser(), argv, _run, (IdentifyError,), "the command and the bag")


if __name__ == "__main__":
    sys.exit(main())
