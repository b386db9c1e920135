"""`identify` on a one-hour bag (3.6 M limb states at 1 kHz): wall time, and where the time goes.

    python benchmarks/bench_identify.py [--seconds 3600] [--baseline-samples 200000]
The bag is synthetic, written with Ros2BagWriter in this run (not kept): the arm moved along x, y and θ
(sines of 0.3, 0.5, 0.7 Hz about home) for three equal segments with the Table 1 stiffnesses, commanded
through /parameter_events; lengths from the inverse kinematics on the encoder grid, forces
F = -B^-1 K ΔX plus noise. Timed: the `identify BAG --json` executable (a fresh process: interpreter
start, imports, reading, fits, the JSON printed), and in this process its stages: reading, kinematics
(batched forward kinematics) and the fits (CPU seconds).
Page cache: the bag is written, then os.sync() (no writeback competes with the reads), then one untimed
run of the executable; the timed figure is the median of --runs runs after it, with the file in the page
cache — the case of a user who runs identify on a bag again, or right after recording it. A bag read
from disk for the first time adds the time the disk takes to read its size (printed). On a shared machine wall
time also measures the wait for a core, so the load average is printed beside it. Baselines measured in the same run: the
per-sample forward-kinematics loop the kinematics stage used to be (ForwardKinematics.solve, on
--baseline-samples samples, scaled to the bag) and mcap_ros2 decoding of the same bag's limb states.
Targets (issue: identify a 1-hour bag): end to end under 5 s wall on two cores, and at least 25 times
faster than mcap_ros2's decoding alone. The in-process stages run with one BLAS thread, as the
executable does (offline_tools.py).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the identify executable, before numpy loads

import numpy as np  # noqa: E402 - after the BLAS setting

from compliant_arm_analysis.bag_writer import Ros2BagWriter  # noqa: E402
from compliant_arm_analysis.batch_kinematics import BatchForwardKinematics, inverse_kinematics_many  # noqa: E402
from compliant_arm_analysis.identification import cartesian_samples, transmission_matrices  # noqa: E402
from compliant_arm_analysis.paper_table1 import TABLE1  # noqa: E402
from compliant_arm_control.arm_config import ArmConfig  # noqa: E402
from compliant_arm_control.kinematics import ForwardKinematics  # noqa: E402

RATE = 1000.0
ENCODER = 5.08e-6  # 5000 counts/inch [m]
T0_NS = 1_700_000_000_000_000_000
NAMES = ["limb_1", "limb_2", "limb_3"]
BLOCK = 100_000  # samples generated at a time


def joint_state_template():
    """CDR bytes of a limb_states JointState and the byte offsets of its stamp and 9 doubles."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from compliant_arm_analysis import ros2_schemas
    from compliant_arm_control.cdr import message_size, parse_schema

    marks = [float(1000 + i) + 0.123456789 for i in range(9)]
    msg = JointState(name=NAMES, position=marks[0:3], velocity=marks[3:6], effort=marks[6:9])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 0x1234567, 0x7654321
    data = serialize_message(msg)
    data = data[:message_size(parse_schema("sensor_msgs/msg/JointState",
                                           ros2_schemas.message_definition("sensor_msgs/msg/JointState")),
                              "sensor_msgs/msg/JointState", data)]
    first = data.index(np.float64(marks[0]).tobytes())
    assert data[first:first + 24] == np.array(marks[0:3], "<f8").tobytes()
    offsets = [data.index(np.array(marks[i:i + 3], "<f8").tobytes()) for i in (0, 3, 6)]
    stamp = data.index(np.uint32(0x1234567).tobytes())
    return np.frombuffer(data, np.uint8), stamp, offsets


def parameter_event(t_ns: int, k: np.ndarray) -> bytes:
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
    from rclpy.serialization import serialize_message

    msg = ParameterEvent(node="/stiffness_controller")
    msg.stamp.sec, msg.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.changed_parameters = [Parameter(name="cartesian_stiffness", value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(v) for v in k.ravel()]))]
    return serialize_message(msg)


def make_bag(path: Path, seconds: float) -> int:
    """Write the synthetic hour; returns the number of limb states."""
    config = ArmConfig.default()
    g = config.geometry
    n = int(seconds * RATE)
    segment = n // len(TABLE1)
    template, stamp_at, offsets = joint_state_template()
    rng = np.random.default_rng(7)
    amp, freq = np.array([0.005, 0.005, 0.02]), np.array([0.3, 0.5, 0.7])
    stiffness = np.stack([e.desired for e in TABLE1])
    with Ros2BagWriter(path, chunk_size=1 << 20) as w:
        w.add_topic("/limb_states", "sensor_msgs/msg/JointState")
        w.add_topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent")
        for s, experiment in enumerate(TABLE1):
            t_ns = T0_NS + s * segment * 1_000_000 - 500_000
            w.write("/parameter_events", parameter_event(t_ns, experiment.desired), t_ns)
        write = w.write
        for start in range(0, n, BLOCK):
            idx = np.arange(start, min(n, start + BLOCK))
            t = idx / RATE
            dx = amp * np.sin(2 * np.pi * freq * t[:, None])
            v = amp * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t[:, None])
            poses = g.home_pose + dx
            k = stiffness[np.minimum(idx // segment, len(TABLE1) - 1)]
            wrench = np.einsum("nij,nj->ni", k, dx) + rng.normal(size=dx.shape) * [0.05, 0.05, 0.005]
            b = transmission_matrices(g, poses)
            forces = -np.linalg.solve(b, wrench[..., None])[..., 0]  # W = -B F (eq 41)
            rates = np.einsum("nji,nj->ni", b, v)  # dl/dt = B^T dX/dt
            lengths = np.round(inverse_kinematics_many(g, poses) / ENCODER) * ENCODER
            rows = np.tile(template, (len(idx), 1))
            ns = T0_NS + idx * 1_000_000
            rows[:, stamp_at:stamp_at + 8] = np.column_stack(
                [ns // 1_000_000_000, ns % 1_000_000_000]).astype("<u4").view(np.uint8)
            for off, values in zip(offsets, (lengths, rates, forces), strict=True):
                rows[:, off:off + 24] = np.ascontiguousarray(values, "<f8").view(np.uint8)
            for i, row in enumerate(rows):
                write("/limb_states", row.tobytes(), int(ns[i]) + 40_000, int(ns[i]))
    return n


def time_executable_warm(bag: Path, runs: int) -> tuple[float, float, dict, list[float]]:
    """(median wall s, CPU s of that run, JSON, every run's wall s) of `runs` timed runs after one untimed
    run that brings the bag into the page cache (see the module docstring)."""
    os.sync()
    time_executable(bag)
    timed = sorted((time_executable(bag) for _ in range(runs)), key=lambda r: r[0])
    wall, cpu, doc = timed[len(timed) // 2]
    return wall, cpu, doc, [r[0] for r in timed]


def time_executable(bag: Path) -> tuple[float, float, dict]:
    """(wall s, CPU s, JSON) of the installed `identify BAG --json` in a fresh process."""
    import resource

    import suite_processes

    exe = suite_processes.executable_path("identify")
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run([str(exe), str(bag), "--json"], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    return wall, cpu, json.loads(out.stdout)


def _cpu(fn, *args):
    """(CPU seconds of this process, result): a loaded machine stretches wall time, not CPU time."""
    start = time.process_time()
    result = fn(*args)
    return time.process_time() - start, result


def stages(bag: Path) -> dict[str, float]:
    """Seconds per stage of identify, in this process (source tree)."""
    from compliant_arm_analysis.identify import identify_recording, load_recording

    config = ArmConfig.default()
    t_read, rec = _cpu(load_recording, bag)
    t_kin, _ = _cpu(cartesian_samples, config.geometry, rec.lengths, rec.forces, rec.rates)
    t_all, _ = _cpu(identify_recording, rec, config)  # kinematics again, then segments and fits
    return {"read": t_read, "kinematics": t_kin, "fits": max(t_all - t_kin, 0.0), "samples": len(rec.t),
            "lengths": rec.lengths}


def per_sample_fk(lengths: np.ndarray) -> float:
    """CPU seconds per sample of the loop the kinematics stage used to run: ForwardKinematics.solve per
    sample into a pose array (validity bookkeeping left out, so the baseline is if anything flattered)."""
    fk = ForwardKinematics(ArmConfig.default().geometry)
    solve = fk.solve
    poses = np.empty_like(lengths)
    start = time.process_time()
    for i in range(len(lengths)):
        poses[i] = solve(lengths[i, 0], lengths[i, 1], lengths[i, 2])
    return (time.process_time() - start) / len(lengths)


def mcap_ros2_rate(bag: Path, limit: int) -> float:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    files = sorted(bag.glob("*.mcap"))
    count, start = 0, time.process_time()
    with open(files[0], "rb") as f:
        for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/limb_states"]):
            _ = (m.position, m.velocity, m.effort)
            count += 1
            if count >= limit:
                break
    return count / (time.process_time() - start)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3600.0, help="recorded time of the bag [3600]")
    parser.add_argument("--baseline-samples", type=int, default=200_000,
                        help="samples the per-sample baselines are timed on [200000]")
    parser.add_argument("--runs", type=int, default=3, help="timed runs of the executable; the median is reported [3]")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "one_hour"
        t = time.perf_counter()
        n = make_bag(bag, args.seconds)
        size = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
        print(f"bag: {n:,} limb states ({args.seconds / 3600:.2f} h at 1 kHz), {size:.0f} MB, "
              f"written in {time.perf_counter() - t:.0f} s")
        wall, cpu, doc, walls = time_executable_warm(bag, max(1, args.runs))
        st = stages(bag)
        m = min(args.baseline_samples, n)
        loop = per_sample_fk(st["lengths"][:m])
        batched, _ = _cpu(BatchForwardKinematics(ArmConfig.default().geometry), st["lengths"])
        batched /= n
        mcap_rate = mcap_ros2_rate(bag, m)
    worst = max(max(abs(v) for row in s["relative_error"] for v in row) for s in doc["segments"])
    loop_total = loop * n
    result = {
        "identify_wall_s": wall,
        "identify_wall_runs_s": walls,
        "identify_cpu_s": cpu,
        "samples_per_cpu_s": n / cpu,
        "read_cpu_s": st["read"],
        "kinematics_cpu_s": st["kinematics"],
        "fits_cpu_s": st["fits"],
        "per_sample_fk_cpu_s": loop_total,
        "kinematics_speedup": loop_total / st["kinematics"],
        "fk_speedup": loop / batched,
        "mcap_ros2_decode_cpu_s": n / mcap_rate,
    }
    print(f"identify BAG --json (bag in the page cache, median of {len(walls)} runs after an untimed one): "
          f"{cpu:.1f} s CPU, {wall:.1f} s wall ({n / cpu / 1e6:.2f} M samples per CPU s; runs "
          f"{', '.join(f'{w:.2f}' for w in walls)} s), {len(doc['segments'])} segments, worst |ΔK|/sqrt(K_ii K_jj) "
          f"{100 * worst:.2f} %")
    print(f"  stages in this process (CPU): read {st['read']:.1f} s, kinematics {st['kinematics']:.1f} s, "
          f"fits {st['fits']:.1f} s")
    print(f"baseline per-sample FK loop: {loop * 1e6:.2f} us/sample (timed on {m:,}) -> {loop_total:.0f} s "
          f"for the bag; batched FK {batched * 1e6:.2f} us/sample ({result['fk_speedup']:.0f}x); the whole "
          f"kinematics stage (FK, B, W = -B F, dX/dt) is {result['kinematics_speedup']:.1f}x faster than the loop alone")
    print(f"baseline mcap_ros2 decode alone: {mcap_rate:,.0f} msgs/s (timed on {m:,}) -> {n / mcap_rate:.0f} s "
          f"for the bag, {n / mcap_rate / cpu:.1f}x the whole identify run's CPU, {n / mcap_rate / wall:.1f}x its wall")
    load = os.getloadavg()[0]
    print(f"targets: end to end {wall:.1f} s wall (< 5 s: {'yes' if wall < 5 else 'no'}; load average {load:.1f} on "
          f"{os.cpu_count()} cores, so {'an idle machine' if load < 1 else 'the wait for a core'} is in it); "
          f"mcap_ros2 / identify {n / mcap_rate / wall:.1f}x wall, {n / mcap_rate / cpu:.1f}x CPU (>= 25x: "
          f"{'yes' if n / mcap_rate / wall >= 25 else 'no'})")
    result["speedup_vs_mcap_ros2_wall"] = n / mcap_rate / wall
    result["speedup_vs_mcap_ros2_cpu"] = n / mcap_rate / cpu
    result["load_average"] = load
    return result


if __name__ == "__main__":
    main()
