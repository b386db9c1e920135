"""The chain a user runs: the live nodes -> `recorder` -> `identify`, each its own process.

limb_driver (the simulated operator moves the arm through a stiff grip) and stiffness_controller run
the 1 kHz loop; K is set at runtime through the controller's parameter service to Table 1 experiment 1,
then experiment 3, while `recorder` records. `identify BAG --json` must find exactly those two
segments, with the commanded K from controller_status, and identify each within the demo's 3 %.
"""
from __future__ import annotations

import json
import signal
import subprocess
import threading
import time

import numpy as np

import suite_processes
from compliant_arm_analysis.identification import relative_error
from compliant_arm_analysis.paper_table1 import TABLE1
from suite_processes import node_config_files

EXPERIMENTS = (TABLE1[0], TABLE1[2])  # two different K, one after the other in one bag
# Entry-wise |K_hat - K| / sqrt(K_ii K_jj), as `make demo` and `make bags` demand of the same chain.
TOLERANCE = 0.03
MOTION_S = 13.0  # [s] of operator motion recorded per K
RAMP_S = 0.5  # stiffness_controller's stiffness_ramp_time (config/stiffness_controller.yaml)
# After the first K, before recording: going from the stiff default K to experiment 1's soft one under
# the operator's grip, the actuators catch up at their speed limit for up to a second after the ramp
# (setpoint steps of 40 um per sample in one recording), a transient the first segment would include
# since no K change in the bag tells identify to let it settle.
SETTLE_S = 3.0
# What identify needs (limb_states; controller_status for the commanded K) and what shows the run, all
# with a publisher in this two-node suite (the default list also names the estimators' topics).
TOPICS = ("limb_states", "actuator_setpoints", "controller_status", "/parameter_events", "/diagnostics")
MIN_SAMPLES = 5000  # per segment: 1 kHz over MOTION_S less ramp and identify's settle time


class StatusWatch:
    """ControllerStatus messages as they arrive (50 Hz)."""

    def __init__(self, node):
        from compliant_arm_msgs.msg import ControllerStatus

        self.lock = threading.Lock()
        self.messages: list = []
        node.create_subscription(ControllerStatus, "controller_status", self._keep, 100)

    def _keep(self, msg):
        with self.lock:
            self.messages.append(msg)

    def applied(self, k: np.ndarray) -> bool:
        """The latest status has `k` commanded and fully applied (its ramp is over)."""
        with self.lock:
            last = self.messages[-1] if self.messages else None
        return (last is not None and list(last.target_stiffness) == list(k.ravel())
                and list(last.applied_stiffness) == list(k.ravel()))


def _start_loop(launch):
    """limb_driver and stiffness_controller real-time, one core each, as the live-estimate test runs
    them: at normal priority a 2-core machine busy with other work delays the loop's answers enough to
    bias the identified K by more than 3 %. Asserted, not assumed."""
    loop = [launch(name, param_files=node_config_files(name), scheduling=suite_processes.measured_loop_scheduling(name))
            for name in ("limb_driver", "stiffness_controller")]
    suite_processes.assert_real_time(loop, "identifying K within 3 % of the 1 kHz loop")
    return loop


def _start_recorder(launch, bag):
    """`recorder -o BAG TOPICS...`, returned once it has subscribed to every topic."""
    recorder = launch("recorder", "-o", str(bag), *TOPICS, ros_args=False,
                      scheduling=suite_processes.suite_scheduling("recorder"))
    wanted = [t if t.startswith("/") else "/" + t for t in TOPICS]
    subscribed = suite_processes.wait_until(
        lambda: all(f"recording {t} (" in recorder.output() for t in wanted) or not recorder.alive(), 20.0)
    assert subscribed and recorder.alive(), f"recorder did not subscribe to {wanted}:\n{recorder.output()}"
    return recorder


def _stop(recorder) -> int:
    recorder.popen.send_signal(signal.SIGINT)  # as Ctrl-C
    try:
        return recorder.popen.wait(15.0)
    except subprocess.TimeoutExpired:
        return -1


def _bag_topics(bag) -> dict[str, int]:
    """{topic: messages} of the bag's MCAP files, read with the `mcap` library (not the suite's reader)."""
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None and summary.statistics is not None, f"{path.name} has no summary"
        for channel_id, n in summary.statistics.channel_message_counts.items():
            topic = summary.channels[channel_id].topic
            counts[topic] = counts.get(topic, 0) + n
    return counts


def _loop_holds(bag) -> list[str]:
    """The stale-input holds controller_status reports in the bag ("t = 15.95 s: limb_states stale: …"):
    each one is a stall of the 1 kHz loop, and a hold ends a segment (identify would split the K there)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    holds, first = [], None
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, _channel, message, status in reader.iter_decoded_messages(topics=["/controller_status"]):
                first = message.log_time if first is None else first
                if status.input_stale or status.mode == "hold":
                    holds.append(f"t = {(message.log_time - first) * 1e-9:.2f} s: {status.fault}")
    return holds


def test_recorded_live_suite_identifies_the_commanded_stiffness(launch, ros_node, tmp_path):
    started = time.monotonic()
    loop = _start_loop(launch)
    status = StatusWatch(ros_node.node)
    clients = ros_node.parameter_clients("limb_driver", "stiffness_controller", timeout=20.0)
    assert ros_node.wait_for(lambda: len(status.messages) > 10, 20.0), "no controller_status"
    ros_node.set_parameter(clients["limb_driver"], "environment.mode", "operator")

    bag = tmp_path / "chain_bag"
    recorder = None
    for experiment in EXPERIMENTS:
        k = experiment.desired
        ros_node.set_parameter(clients["stiffness_controller"], "cartesian_stiffness", [float(v) for v in k.ravel()])
        assert ros_node.wait_for(lambda k=k: status.applied(k), 5.0 + RAMP_S), (
            f"experiment {experiment.number}'s K never fully applied; last status: {status.messages[-1]}")
        if recorder is None:  # from the first K on, so the bag holds exactly the two commanded K
            time.sleep(SETTLE_S)
            recorder = _start_recorder(launch, bag)
        time.sleep(MOTION_S)
    assert all(p.alive() for p in loop), "a loop node died while recording"
    code = _stop(recorder)
    assert code == 0, f"recorder exited {code} on SIGINT:\n{recorder.output()}"

    counts = _bag_topics(bag)
    missing = [t for t in TOPICS if counts.get(t if t.startswith("/") else "/" + t, 0) == 0]
    assert not missing, f"the bag has no messages on {missing}; it has {counts}"

    holds = _loop_holds(bag)
    assert not holds, ("the 1 kHz loop stalled while recording (real-time limb_driver and stiffness_controller "
                       "starved by the machine's load), so the controller held the actuators: "
                       + "; ".join(holds[:5]))

    result = subprocess.run([str(suite_processes.executable_path("identify")), str(bag), "--json"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    segments = json.loads(result.stdout)["segments"]
    assert len(segments) == len(EXPERIMENTS), [(s["t_start"], s["t_end"], s["desired"]) for s in segments]

    errors = []
    for seg, experiment in zip(segments, EXPERIMENTS, strict=True):
        assert seg["desired_source"] == "controller_status", seg["desired_source"]
        np.testing.assert_array_equal(np.array(seg["desired"]), experiment.desired)
        assert seg["samples"] > MIN_SAMPLES, seg["samples"]
        identified, stderr = np.array(seg["stiffness"]), np.array(seg["stderr"])
        error = float(np.max(np.abs(relative_error(identified, experiment.desired))))
        errors.append(f"experiment {experiment.number} {100 * error:.2f} %")
        assert error <= TOLERANCE, (
            f"experiment {experiment.number}: identified {identified} vs desired {experiment.desired}: "
            f"{100 * error:.2f} % of sqrt(K_ii K_jj)")
        assert np.all(np.isfinite(stderr)) and np.all(stderr > 0.0), stderr
        assert seg["damping"] is not None and np.all(np.isfinite(seg["damping"])), seg.get("damping")
    print(f"worst entry error of sqrt(K_ii K_jj): {', '.join(errors)}; "
          f"{time.monotonic() - started:.0f} s; bag topics {counts}")
