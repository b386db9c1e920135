"""Publication timing of `player` against a naive player on the `mcap` reader, same bag, same run.

    python benchmarks/bench_player.py [--seconds 60] [--rates 1 5] [--players player naive floor]
(inside tools/isolated.sh with the workspace environment; `make bench` runs it with the others).

The bag (synthetic_bags.write_timed_bag): --seconds of 5 JointState topics at 1 kHz, reliable.
For each player and rate, a receiver process subscribes (raw, polled, reliable, depth 5000); each
player starts publishing once the receiver and it have discovered each other (`player` starts
paused and the receiver calls its ~/resume; the naive one waits for its subscription counts), so no
message is lost to discovery. The receiver stores each message's DDS
source timestamp (when the player's writer sent it) and receive timestamp. Message k of a topic was
due at (log_time_k - start) / rate after the player's start; the start is not observable from
outside, so the error of message k is its lateness minus the median lateness (a constant offset is
not an error; drift, jitter and stalls are). Reported: p50 / p99 / max of |error| of the send time
and of the receive time, messages lost (due but never received), and the player's CPU time.
The naive player sleeps (time.sleep) until each message is due, then publishes the stored bytes on
publishers of the same QoS: the usual few-line replay loop. The floor player shows what Python and
rclpy allow on the machine: every message in memory before it starts, a busy-wait until each is due,
then the publisher handle's publish_raw (as `player` calls it), nothing else in the process.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from suite_processes import (  # tools/ is on PYTHONPATH (tools/env.sh)
    INSTALL,
    machine_cpu_ticks,
    ros_environment,
)

TOPICS = tuple(f"/bench_player/js_{i}" for i in range(5))
RATE_HZ = 1000.0


# ---------------------------------------------------------------------- the processes

def run_receiver(out: str, expected: int, idle_s: float, resume_player: bool) -> None:
    """Take every message until `expected` arrived or none came for idle_s after the first. With
    resume_player, resume the (paused) player once its publishers of every topic are seen."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from compliant_arm_control.ros.polled_subscription import PolledSubscription

    rclpy.init()
    node = rclpy.create_node("bench_player_receiver")
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    queues = [PolledSubscription(node, JointState, t, qos, raw=True) for t in TOPICS]
    print("ready", flush=True)
    if resume_player:
        _resume_when_matched(node)
    rows: list[tuple[int, bytes, int, int]] = []
    last = time.monotonic() + 60.0
    while len(rows) < expected and time.monotonic() - last < idle_s:
        time.sleep(0.005)
        for j, q in enumerate(queues):
            for data, info in q.take_all():
                rows.append((j, data, info["source_timestamp"], info["received_timestamp"]))
                last = time.monotonic()
    from compliant_arm_control.joint_state_cdr import decode_joint_state

    k = [int(decode_joint_state(d).position[0]) for _, d, _, _ in rows]
    np.savez(out, topic=np.array([r[0] for r in rows], np.int64), k=np.array(k, np.int64),
             sent=np.array([r[2] for r in rows], np.int64), received=np.array([r[3] for r in rows], np.int64))


def _resume_when_matched(node) -> None:
    from std_srvs.srv import Trigger

    while not all(node.count_publishers(t) for t in TOPICS):
        time.sleep(0.05)
    time.sleep(0.5)  # the other direction of the match
    client = node.create_client(Trigger, "/rosbag2_player/resume")
    client.wait_for_service()
    future = client.call_async(Trigger.Request())
    rclpy_spin_until(node, future)


def rclpy_spin_until(node, future) -> None:
    import rclpy

    rclpy.spin_until_future_complete(node, future, timeout_sec=30)


def run_naive_player(bag: str, rate: float) -> None:
    """Sleep until due, publish the bytes (the baseline)."""
    import rclpy
    from mcap.reader import make_reader
    from sensor_msgs.msg import JointState

    from compliant_arm_analysis.player_source import BagSource
    from compliant_arm_analysis.ros.player_publishers import publisher_qos

    source = BagSource(bag)
    rclpy.init()
    node = rclpy.create_node("naive_player")
    pubs = {t: node.create_publisher(JointState, t, publisher_qos(source.topics[t].offered_qos))
            for t in source.topics}
    while not all(p.get_subscription_count() for p in pubs.values()):  # the receiver matched
        time.sleep(0.05)
    time.sleep(0.5)
    start = time.monotonic_ns()
    for path in source.files:
        with open(path, "rb") as f:
            for _s, channel, message in make_reader(f).iter_messages(log_time_order=True):
                due = start + (message.log_time - source.start_ns) / rate
                left = (due - time.monotonic_ns()) / 1e9
                if left > 0:
                    time.sleep(left)
                pubs[channel.topic].publish(message.data)
    for p in pubs.values():
        p.wait_for_all_acked()
    rclpy.shutdown()


def run_floor_player(bag: str, rate: float) -> None:
    """The floor: every message read into memory first, then published when due by a busy-wait (no
    reading, no sleeping, no other thread), so only rclpy's publish cost and the machine limit it."""
    import rclpy
    from sensor_msgs.msg import JointState

    from compliant_arm_analysis.playback_schedule import Window
    from compliant_arm_analysis.player_source import BagSource
    from compliant_arm_analysis.ros.player_publishers import publisher_qos

    source = BagSource(bag)
    rclpy.init()
    node = rclpy.create_node("floor_player")
    pubs = {t: node.create_publisher(JointState, t, publisher_qos(source.topics[t].offered_qos))
            for t in source.topics}
    plan = [(r.log_time - source.start_ns, pubs[r.topic].handle.publish_raw, r.data)
            for r in source.records(list(pubs), Window(source.start_ns, None))]
    while not all(p.get_subscription_count() for p in pubs.values()):
        time.sleep(0.05)
    time.sleep(0.5)
    now = time.monotonic_ns
    start = now()
    for offset, publish, data in plan:
        due = start + offset / rate
        while now() < due:
            pass
        publish(data)
    for p in pubs.values():
        p.wait_for_all_acked()
    rclpy.shutdown()


# ---------------------------------------------------------------------- one measurement

def measure(kind: str, bag: Path, rate: float, expected: int, seconds: float, workdir: Path) -> dict:
    env = ros_environment(int(os.environ.get("ROS_DOMAIN_ID", "42")))
    out = workdir / f"{kind}_{rate:g}.npz"
    receiver = subprocess.Popen([sys.executable, __file__, "--receive", str(out), "--expect", str(expected),
                                 *(["--resume-player"] if kind == "player" else [])],
                                env=env, stdout=subprocess.PIPE, text=True)
    assert receiver.stdout.readline().strip() == "ready"
    if kind == "player":
        exe = INSTALL / "compliant_arm_analysis" / "lib" / "compliant_arm_analysis" / "player"
        command = [str(exe), str(bag), "--rate", str(rate), "--start-paused", "--disable-keyboard-controls"]
    else:
        command = [sys.executable, __file__, f"--{kind}", str(bag), "--rate", str(rate)]
    busy0, steal0, total0 = machine_cpu_ticks()
    proc = subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    busy1, steal1, total1 = machine_cpu_ticks()
    receiver.wait(timeout=seconds / rate + 60)
    d = np.load(out)
    due = (d["k"] * (1e9 / RATE_HZ) + d["topic"] * 1000) / rate
    result = {"player": kind, "rate": rate, "expected": expected, "count": int(len(np.unique(d["topic"] * 10**9 + d["k"]))),
              "exit": os.waitstatus_to_exitcode(status),
              "player_cpu_s": usage.ru_utime + usage.ru_stime,
              "machine_busy": (busy1 - busy0) / max(1, total1 - total0),
              "machine_steal": (steal1 - steal0) / max(1, total1 - total0)}
    for name in ("sent", "received"):
        late = d[name] - due
        err = np.abs(late - np.median(late)) / 1e6
        result[name] = {q: float(np.percentile(err, p)) for q, p in (("p50", 50), ("p99", 99), ("max", 100))}
    result["lost"] = expected - result["count"]
    return result


def print_table(results: list[dict]) -> None:
    print("publication-time error |t - due - median| [ms]; lost = due but never received")
    print(f"{'player':>7} {'rate':>5} | {'send p50':>8} {'p99':>7} {'max':>7} | {'recv p50':>8} {'p99':>7} "
          f"{'max':>7} | {'lost':>6} of {'':>6} | {'CPU s':>6} | machine busy/steal")
    for r in results:
        s, v = r["sent"], r["received"]
        print(f"{r['player']:>7} {r['rate']:>5g} | {s['p50']:8.3f} {s['p99']:7.3f} {s['max']:7.2f} | "
              f"{v['p50']:8.3f} {v['p99']:7.3f} {v['max']:7.2f} | {r['lost']:>6} of {r['expected']:>6} | "
              f"{r['player_cpu_s']:6.1f} | {100 * r['machine_busy']:.0f} % / {100 * r['machine_steal']:.0f} %")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[1.0, 5.0])
    parser.add_argument("--players", nargs="+", default=["player", "naive", "floor"],
                        choices=("player", "naive", "floor"))
    parser.add_argument("--json", action="store_true", help="print the results as JSON too")
    parser.add_argument("--receive", help=argparse.SUPPRESS)
    parser.add_argument("--expect", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--resume-player", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--naive", help=argparse.SUPPRESS)
    parser.add_argument("--floor", help=argparse.SUPPRESS)
    parser.add_argument("--rate", type=float, default=1.0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.receive:
        run_receiver(args.receive, args.expect, idle_s=3.0, resume_player=args.resume_player)
        return 0
    if args.naive:
        run_naive_player(args.naive, args.rate)
        return 0
    if args.floor:
        run_floor_player(args.floor, args.rate)
        return 0
    from compliant_arm_analysis.synthetic_bags import write_timed_bag

    results = []
    with tempfile.TemporaryDirectory(prefix="bench_player_") as tmp:
        bag = Path(tmp) / "timed_bag"
        expected = write_timed_bag(bag, args.seconds, RATE_HZ, TOPICS)
        print(f"bag: {args.seconds:g} s, {len(TOPICS)} topics x {RATE_HZ:g} Hz JointState, {expected} messages",
              flush=True)
        for rate in args.rates:
            for kind in args.players:
                results.append(measure(kind, bag, rate, expected, args.seconds, Path(tmp)))
                print_table(results[-1:])
    print()
    print_table(results)
    if args.json:
        print(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
