"""`player` as a separate process, over ROS: what it publishes, when, and how it is controlled."""
from __future__ import annotations

import signal
import subprocess
import time

import player_fixtures as pf  # shared player test helpers; this folder is on pytest's pythonpath
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import suite_processes
from compliant_arm_analysis.ros import player as player_cli
from compliant_arm_analysis.synthetic_bags import START_NS, write_timed_bag

TOPICS = ("/replay/a", "/replay/b")
HZ = 200.0
SECONDS = 2.0


@pytest.fixture(scope="module")
def timed_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "timed"
    write_timed_bag(path, SECONDS, HZ, TOPICS)
    return path


def test_plays_every_message_in_order_with_its_bytes_at_the_recorded_pace(launch, ros_node, timed_bag):
    inbox = pf.Inbox(ros_node.node, TOPICS)
    proc = pf.play_when_matched(launch, ros_node, timed_bag, TOPICS)
    assert pf.exit_code(proc, 30) == 0, proc.output()
    n = int(SECONDS * HZ)
    assert ros_node.wait_for(lambda: inbox.count() == 2 * n, 5.0), (inbox.count(), proc.output())
    for t in TOPICS:
        assert inbox.ks(t) == list(range(n))  # none lost, none reordered, none repeated
    first, last = inbox.items[TOPICS[0]][0][0], inbox.items[TOPICS[0]][-1][0]
    assert 0.8 * SECONDS < last - first < 1.5 * SECONDS  # paced, not dumped (loose: a loaded machine)
    assert proc.output() == ""  # quiet when stdout is not a terminal


def test_rate_topics_remap_offset_and_duration(launch, ros_node, timed_bag):
    inbox = pf.Inbox(ros_node.node, ["/renamed", TOPICS[1]])
    proc = pf.play_when_matched(launch, ros_node, timed_bag, ["/renamed"], "--rate", "4", "--topics", TOPICS[0],
                  "--remap", f"{TOPICS[0]}:=/renamed", "--start-offset", "0.5", "--playback-duration", "1.0")
    assert pf.exit_code(proc, 30) == 0, proc.output()
    assert ros_node.wait_for(lambda: inbox.count("/renamed") >= 201, 5.0), proc.output()
    time.sleep(0.3)
    assert inbox.ks("/renamed") == list(range(100, 301))  # bag seconds 0.5 .. 1.5 inclusive
    assert inbox.count(TOPICS[1]) == 0
    times = [t for t, _ in inbox.items["/renamed"]]
    assert times[-1] - times[0] < 0.6  # 1 s of bag at rate 4: 0.25 s (loose)


def test_exclude_regex_and_playback_until(launch, ros_node, timed_bag):
    inbox = pf.Inbox(ros_node.node, TOPICS)
    until = START_NS + 250_000_000
    proc = pf.play_when_matched(launch, ros_node, timed_bag, [TOPICS[0]], "-x", ".*/b",
                              "--playback-until-nsec", str(until))
    assert pf.exit_code(proc, 30) == 0, proc.output()
    assert ros_node.wait_for(lambda: inbox.count() >= 51, 5.0)
    time.sleep(0.3)
    assert inbox.ks(TOPICS[0]) == list(range(51)) and inbox.count(TOPICS[1]) == 0


def test_start_paused_play_next_resume_and_is_paused(launch, ros_node, timed_bag):
    inbox = pf.Inbox(ros_node.node, TOPICS)
    proc = pf.start(launch, timed_bag, "--start-paused", "--topics", TOPICS[0])
    assert pf.call(ros_node, "is_paused").success
    time.sleep(1.5)  # discovery; nothing may arrive while paused
    assert inbox.count() == 0
    for _ in range(3):
        assert pf.call(ros_node, "play_next").success
    assert ros_node.wait_for(lambda: inbox.count() == 3, 5.0)
    assert inbox.ks(TOPICS[0]) == [0, 1, 2]
    assert pf.call(ros_node, "toggle_paused").message == "resumed"
    assert not pf.call(ros_node, "play_next").success  # only while paused, as rosbag2
    assert pf.exit_code(proc, 30) == 0, proc.output()
    assert ros_node.wait_for(lambda: inbox.count() == 400, 5.0)
    assert inbox.ks(TOPICS[0]) == list(range(400))


def test_rate_parameter_changes_the_pace_and_refuses_nonsense(launch, ros_node, timed_bag):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    proc = pf.start(launch, timed_bag, "--start-paused", "--loop")
    client = ros_node.node.create_client(SetParameters, "/rosbag2_player/set_parameters")
    assert client.wait_for_service(timeout_sec=10)

    def set_rate(value):
        f = client.call_async(SetParameters.Request(parameters=[Parameter("rate", value=value).to_parameter_msg()]))
        assert ros_node.wait_for(f.done, 10)
        return f.result().results[0]

    refused = set_rate(-2.0)
    assert not refused.successful and "-2.0" in refused.reason and "positive" in refused.reason
    assert set_rate(3.0).successful
    proc.popen.send_signal(signal.SIGINT)
    assert pf.exit_code(proc, 10) == 0


def test_clock_publishes_bag_time_for_sim_time_nodes(launch, ros_node, timed_bag):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    stamps = []
    ros_node.node.create_subscription(
        Clock, "/clock", lambda m: stamps.append(m.clock.sec * 10**9 + m.clock.nanosec),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    proc = pf.play_when_matched(launch, ros_node, timed_bag, ["/clock"], "--clock", "50")
    assert pf.exit_code(proc, 30) == 0, proc.output()
    assert len(stamps) > 50, len(stamps)  # 50 Hz over > 2 s
    assert all(START_NS <= s <= START_NS + int(SECONDS * 1e9) for s in stamps)
    assert stamps == sorted(stamps)
    assert stamps[-1] - stamps[0] > 1.5e9


def test_ctrl_c_while_looping_exits_zero(launch, timed_bag):
    proc = pf.start(launch, timed_bag, "--loop")
    time.sleep(3.0)
    assert proc.alive()
    proc.popen.send_signal(signal.SIGINT)
    assert pf.exit_code(proc, 10) == 0, proc.output()


@pytest.mark.parametrize("args, says", [
    (["no/such/bag"], "no such bag"),
    (["{bag}", "--rate", "0"], "--rate"),
    (["{bag}", "--rate", "fast"], "--rate"),
    (["{bag}", "--remap", "a"], "old_topic:=new_topic"),
    (["{bag}", "-x", "("], "--exclude-regex"),
    (["{bag}", "--start-offset", "-1"], "--start-offset"),
    (["{bag}", "--playback-until-sec", "1", "--playback-until-nsec", "2"], "not allowed with"),
    (["{bag}", "--read-ahead-queue-size", "0"], "--read-ahead-queue-size"),
    (["{bag}", "--qos-profile-overrides-path", "no/such.yaml"], "cannot read it"),
    ([], "bag_path"),
])
def test_bad_arguments_are_one_line_and_exit_two(timed_bag, args, says):
    exe = suite_processes.executable_path("player")
    result = subprocess.run([str(exe), *(a.format(bag=timed_bag) for a in args)],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("player: error: ") and says in lines[0], result.stderr


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(["--rate", "--start-offset", "--playback-duration", "--clock", "-d",
                                 "--remap", "-x", "-e", "--topics", "--read-ahead-queue-size", "--ros-args"])
                | st.text(max_size=8), max_size=6).map(lambda xs: ["no_such_bag", *xs]))
def test_hostile_command_lines_give_one_line_and_exit_two(argv):
    import contextlib
    import io

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = player_cli.main(argv)
    if code == 0:  # --help (or an abbreviation of it) prints the help
        assert out.getvalue().startswith("usage: player") and err.getvalue() == "", (argv, err.getvalue())
        return
    assert code == 2  # the bag does not exist, so a command line that parses is refused too
    text = err.getvalue()
    assert text.count("\n") == 1 and text.startswith("player: error: "), text


def test_terminal_shows_a_status_line_and_space_toggles_pause(timed_bag, ros_domain):
    import os
    import pty
    import select

    master, slave = pty.openpty()
    exe = suite_processes.executable_path("player")
    proc = subprocess.Popen([str(exe), str(timed_bag), "--loop"], stdin=slave, stdout=slave, stderr=slave,
                            env=suite_processes.ros_environment(ros_domain), start_new_session=True)
    os.close(slave)
    seen = b""

    def read_for(seconds):
        nonlocal seen
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if select.select([master], [], [], 0.1)[0]:
                try:
                    seen += os.read(master, 4096)
                except OSError:
                    return

    try:
        read_for(4.0)
        assert b"[RUNNING]  Bag Time" in seen and b"Rate 1.00" in seen, seen[-500:]
        assert b"space pause/resume" in seen
        os.write(master, b" ")
        read_for(1.0)
        tail = seen[-300:]
        assert b"[PAUSED ]" in tail, tail
        os.write(master, b"\x1b[A")  # up arrow: rate + 0.1
        read_for(1.0)
        assert b"Rate 1.10" in seen[-300:], seen[-300:]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
