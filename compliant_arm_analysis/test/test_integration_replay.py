"""Bag replay for identification, over ROS: `player` replays a sample bag into wrench_estimator and
stiffness_estimator (sim time, `--clock`) while `recorder` records the replay.

- The live estimate at the end of the replay agrees with `identify` on the same bag within 1 % per
  entry (relative to sqrt(K_ii K_jj)).
- `identify` on the re-recorded bag gives the original's K to 0.1 %.
- Replayed at --rate 2 it gives the same live estimate as at rate 1 (sim time: the estimator's
  stamps and timer follow the bag's clock), and a recorder under sim time records the replay with
  the original's time span.
- Under sim time the controller and both estimators stamp with bag time.
"""
from __future__ import annotations

import json
import math
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

import suite_processes

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "table1_experiment_2"
# the whole bag in the window; a queue for 2 kHz of limb states while a 20 000-sample fit runs
ESTIMATOR_PARAMS = {"window_s": 120.0, "max_samples": 100_000, "input_queue": 20_000, "use_sim_time": True}
# Only limb_states is replayed: the sample bags' controller_status predates fields the message has
# gained since (the player warns of the type hash mismatch), and identify needs limb_states alone.
RECORDED = ("/limb_states", "/ee_pose", "/ee_wrench", "/stiffness_estimate")


def identified_stiffness(bag: Path) -> list[list[float]]:
    out = subprocess.run([str(suite_processes.executable_path("identify")), str(bag), "--json"],
                         capture_output=True, text=True, timeout=120, env=suite_processes.ros_environment(0))
    assert out.returncode == 0, out.stderr
    segments = json.loads(out.stdout)["segments"]
    assert len(segments) == 1
    return segments[0]["stiffness"]


def worst_relative_difference(a, b) -> float:
    """max_ij |a_ij - b_ij| / sqrt(b_ii b_jj)."""
    return max(abs(a[i][j] - b[i][j]) / math.sqrt(b[i][i] * b[j][j]) for i in range(3) for j in range(3))


def _call(ros_node, name: str) -> None:
    from std_srvs.srv import Trigger

    client = ros_node.node.create_client(Trigger, f"/rosbag2_player/{name}")
    assert client.wait_for_service(timeout_sec=30)
    future = client.call_async(Trigger.Request())
    assert ros_node.wait_for(future.done, 10)


def replay(launch, ros_node, rate: float, record_to: Path | None = None, recorder_sim_time: bool = False,
           recorded=RECORDED, sim_time: bool = True) -> list:
    """Replay BAG at `rate`; returns the last stiffness_estimate and the bag's time span."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from compliant_arm_msgs.msg import StiffnessEstimate

    node, lock, estimates = ros_node.node, threading.Lock(), []

    def keep(msg):
        with lock:
            estimates.append(msg)

    node.create_subscription(StiffnessEstimate, "/stiffness_estimate", keep,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    nodes = [launch("wrench_estimator", params={"use_sim_time": sim_time},
                    param_files=[ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml"]),
             launch("stiffness_estimator", params={**ESTIMATOR_PARAMS, "use_sim_time": sim_time})]
    readers = 2
    recorder = None
    if record_to is not None:
        sim = ["--ros-args", "-p", "use_sim_time:=true"] if recorder_sim_time else []
        recorder = launch("recorder", "-o", str(record_to), *recorded, *sim, ros_args=False)
        readers += 1
    player = launch("player", str(BAG), "--start-paused", "--clock", "--rate", str(rate),
                    "--topics", "/limb_states", "--disable-keyboard-controls",
                    ros_args=False)
    assert ros_node.wait_for(lambda: node.count_subscribers("/limb_states") >= readers
                             and node.count_publishers("/limb_states") >= 1
                             and node.count_publishers("/stiffness_estimate") >= 1, 60.0)
    time.sleep(3.0)  # the other direction of each match (the player's writers; seconds on a loaded machine)
    _call(ros_node, "resume")
    assert player.popen.wait(120) == 0, player.output()
    time.sleep(1.0)  # the estimator's last fits
    if recorder is not None:
        recorder.popen.send_signal(signal.SIGINT)
        assert recorder.popen.wait(30) == 0, recorder.output()
    for proc in nodes:  # so a second replay in the same test starts from fresh nodes
        proc.popen.send_signal(signal.SIGINT)
        assert proc.popen.wait(30) == 0, proc.output()
    with lock:
        valid = [e for e in estimates if e.valid]
    assert valid, f"{len(estimates)} estimates, none valid: {estimates[-1].message if estimates else ''}"
    return [_summary(e) for e in valid]


def _summary(estimate) -> dict:
    def seconds(t):
        return t.sec + 1e-9 * t.nanosec

    return {"K": [list(estimate.stiffness[3 * i:3 * i + 3]) for i in range(3)], "samples": estimate.samples,
            "stamp": seconds(estimate.header.stamp), "window_end": seconds(estimate.window_end)}


@pytest.fixture(scope="module")
def original_k():
    return identified_stiffness(BAG)


def test_replay_gives_identify_live_and_the_recording_of_the_replay_identifies_the_same(
        launch, ros_node, tmp_path, original_k):
    from compliant_arm_analysis.bag_reader import read_bag

    recorded = tmp_path / "replay"
    # wall time: the estimator's timer keeps fitting after the replay, so its last estimate has every
    # sample (under sim time its timer stops with the bag's clock, whatever the last fit had)
    live = replay(launch, ros_node, 1.0, record_to=recorded, sim_time=False)[-1]
    bag = read_bag(BAG, ["limb_states"])["limb_states"]
    assert live["samples"] >= 0.99 * len(bag)  # the window holds (nearly) the whole bag
    print(f"live estimate vs identify: {worst_relative_difference(live['K'], original_k):.3%}")
    assert worst_relative_difference(live["K"], original_k) < 0.01, (live["K"], original_k)

    again = read_bag(recorded, ["limb_states", "ee_pose", "ee_wrench"])
    assert len(again["limb_states"]) == len(bag)  # nothing lost on the way
    assert len(again["ee_pose"]) == len(again["ee_wrench"]) == len(bag)  # one pose and wrench per sample
    rerecorded = worst_relative_difference(identified_stiffness(recorded), original_k)
    print(f"identify(re-recorded) vs identify(original): {rerecorded:.4%}")
    assert rerecorded < 0.001


def test_replay_at_rate_two_gives_the_same_live_estimate_as_at_rate_one(launch, ros_node, tmp_path):
    from compliant_arm_analysis.bag_reader import read_bag

    at_one = replay(launch, ros_node, 1.0)
    at_two = replay(launch, ros_node, 2.0, record_to=tmp_path / "replay_x2", recorder_sim_time=True,
                    recorded=["/limb_states"])  # 2 kHz of one topic: what a loaded test machine records whole
    # compare estimates over the same stretch of the bag: the last one at rate 2 and the one at rate 1
    # whose window ends closest (each run fits at its own instants of bag time)
    last = at_two[-1]
    same = min(at_one, key=lambda e: abs(e["window_end"] - last["window_end"]))
    assert abs(same["window_end"] - last["window_end"]) < 0.1, (same, last)
    original = read_bag(BAG, ["limb_states"])["limb_states"]
    t0, t1 = original.log_time[0] * 1e-9, original.log_time[-1] * 1e-9
    assert t0 <= last["stamp"] <= t1 + 0.5, (last["stamp"], t0, t1)  # stamped with the bag's clock
    assert last["samples"] > 0.9 * 19967  # most of the bag, so the comparison means something
    assert abs(same["samples"] - last["samples"]) <= 0.01 * last["samples"]
    print(f"rate 2 vs rate 1: {worst_relative_difference(last['K'], same['K']):.4%} "
          f"({last['samples']} / {same['samples']} samples)")
    assert worst_relative_difference(last["K"], same["K"]) < 0.002, (last, same)

    # the recorder under sim time stamps receive times with the bag's clock: a replay at rate 2,
    # played in half the time, is recorded with the original's time span
    recorded = read_bag(tmp_path / "replay_x2", ["limb_states"])
    assert recorded["limb_states"].log_time[0] - original.log_time[0] < 200_000_000  # from the start
    assert len(recorded["limb_states"]) == len(original)
    span = (original.log_time[-1] - original.log_time[0]) * 1e-9
    recorded_span = (recorded["limb_states"].log_time[-1] - recorded["limb_states"].log_time[0]) * 1e-9
    assert abs(recorded_span - span) < 0.2, (recorded_span, span)  # /clock at 40 Hz: 50 ms of bag a tick


def test_every_node_of_the_replay_follows_the_bags_clock(launch, ros_node):
    """use_sim_time:=true on the controller and both estimators: what they stamp with their clock
    (controller_status, /diagnostics) carries bag time while the player plays with --clock."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from compliant_arm_analysis.bag_reader import read_bag
    from compliant_arm_msgs.msg import ControllerStatus

    node, lock, stamps = ros_node.node, threading.Lock(), {}

    def keep(msg):
        ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        names = [s.name.split(":")[0] for s in msg.status] if hasattr(msg, "status") else ["stiffness_controller"]
        with lock:
            for name in names:
                stamps.setdefault(name, []).append(ns)

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(ControllerStatus, "/controller_status", keep, qos)
    node.create_subscription(DiagnosticArray, "/diagnostics", keep, qos)
    sim = {"use_sim_time": True}
    launch("stiffness_controller", params=sim)
    launch("wrench_estimator", params=sim,
           param_files=[ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml"])
    launch("stiffness_estimator", params=sim)
    player = launch("player", str(BAG), "--start-paused", "--clock", "--topics", "/limb_states",
                    "--playback-duration", "5", "--disable-keyboard-controls", ros_args=False)
    assert ros_node.wait_for(lambda: node.count_subscribers("/limb_states") >= 3
                             and node.count_publishers("/limb_states") >= 1, 60.0)
    time.sleep(1.0)
    _call(ros_node, "resume")
    assert player.popen.wait(60) == 0, player.output()
    time.sleep(0.5)
    bag = read_bag(BAG, ["limb_states"])["limb_states"]
    t0, t1 = int(bag.log_time[0]), int(bag.log_time[0]) + 6 * 10**9
    with lock:
        seen = {name: [t for t in ts if t0 <= t <= t1] for name, ts in stamps.items()}
    for name in ("stiffness_controller", "wrench_estimator", "stiffness_estimator"):
        assert len(seen.get(name, [])) >= 3, (name, {k: len(v) for k, v in stamps.items()})
