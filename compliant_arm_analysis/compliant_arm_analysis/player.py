"""`player`: play a bag back into the ROS graph (the stand-in for `ros2 bag play`).

    player BAG [-r RATE] [-l] [--topics T ...] [-e REGEX] [-x REGEX] [--exclude-topics T ...]
           [-m OLD:=NEW ...] [--start-offset S] [--playback-duration S]
           [--playback-until-sec S | --playback-until-nsec NS] [-d S] [-p] [--clock [HZ]]
           [--read-ahead-queue-size N] [--wait-for-all-acked MS] [--disable-keyboard-controls]

BAG is a rosbag2 directory or a `.mcap` file. Each message is published as the CDR bytes stored in
the bag (no decode), at its recorded receive time / RATE, on a publisher with the QoS its recorders
saw offered (`offered_qos_profiles`: reliable / transient-local only when every offer was). Options
have rosbag2's names and meaning. While playing, the node `rosbag2_player` offers the services
~/pause, ~/resume, ~/toggle_paused, ~/play_next, ~/is_paused (std_srvs/Trigger; rosbag2 uses its own
rosbag2_interfaces types of the same names) and a `rate` parameter (rosbag2's ~/set_rate and
~/get_rate take a float, which no std_srvs type carries: `param set /rosbag2_player rate 2.0`).
In a terminal: space pauses / resumes, right arrow plays the next message, up / down change the
rate by 0.1, and a status line shows the bag time; nothing is printed when stdout is not a terminal.
Ctrl-C stops and exits 0; a bad argument is one line on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import gc
import importlib
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

from .playback_schedule import (
    NS,
    PlaybackClock,
    SpinMargin,
    check_rate,
    check_regex,
    parse_remaps,
    playback_window,
    select_topics,
    until_timestamp_ns,
    wait_until,
)
from .player_controls import Terminal, add_clock_publisher, add_control_services, add_rate_parameter
from .player_source import BagSource, Record
from .ros2_schemas import type_hash

NODE_NAME = "rosbag2_player"  # rosbag2's player node name
PUBLISHER_DEPTH = 1000  # rosbag2 keeps 10; 1 s of a 1 kHz topic lets a reliable reader lag without loss
PROGRESS_PERIOD_S = 0.1  # the terminal's status line


class UsageError(Exception):
    """A bad command line: one line on stderr, exit 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse prints usage over several lines; we print one
        raise UsageError(message)


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text} is not a positive number")
    return value


def _not_negative(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text} is negative")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="player", description=__doc__.split("\n\n")[0])
    p.add_argument("bag_path", help="rosbag2 bag directory or .mcap file")
    p.add_argument("-s", "--storage", default="mcap", choices=("mcap",), help="storage plugin (mcap)")
    p.add_argument("--read-ahead-queue-size", type=int, default=1000, help="messages held ahead of playback")
    p.add_argument("-r", "--rate", type=_positive, default=1.0, help="playback rate (> 0)")
    p.add_argument("--topics", nargs="+", default=[], metavar="topic", help="topics to play")
    p.add_argument("-e", "--regex", default="", help="play only topics matching this regular expression")
    p.add_argument("-x", "--exclude-regex", default="", help="do not play topics matching this regular expression")
    p.add_argument("--exclude-topics", nargs="+", default=[], metavar="topic", help="topics not to play")
    p.add_argument("-l", "--loop", action="store_true", help="start again at the end, forever")
    p.add_argument("-m", "--remap", nargs="+", default=[], metavar="old:=new", help="topic remappings")
    p.add_argument("--clock", type=_positive, nargs="?", const=40.0, default=0.0, metavar="HZ",
                   help="publish rosgraph_msgs/Clock on /clock at HZ (default 40) for use_sim_time nodes")
    p.add_argument("-d", "--delay", type=_not_negative, default=0.0, help="seconds to wait before playing (each loop)")
    p.add_argument("--playback-duration", type=float, default=-1.0, help="seconds of bag to play (negative: all)")
    until = p.add_mutually_exclusive_group()
    until.add_argument("--playback-until-sec", type=float, default=-1.0, help="stop at this bag time (s since epoch)")
    until.add_argument("--playback-until-nsec", type=int, default=-1, help="stop at this bag time (ns since epoch)")
    p.add_argument("--disable-keyboard-controls", action="store_true", help="ignore the keyboard")
    p.add_argument("-p", "--start-paused", action="store_true", help="start paused")
    p.add_argument("--start-offset", type=_not_negative, default=0.0, help="start this many seconds into the bag")
    p.add_argument("--wait-for-all-acked", type=int, default=1000, metavar="TIMEOUT",
                   help="ms to wait at the end for reliable readers to acknowledge (rosbag2: off by default; "
                        "here 1000 so the last messages are not lost when the player exits)")
    return p


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    args = build_parser().parse_args(list(argv))
    if args.read_ahead_queue_size < 1:
        raise UsageError(f"--read-ahead-queue-size {args.read_ahead_queue_size} must be at least 1")
    check_regex(args.regex, "--regex")
    check_regex(args.exclude_regex, "--exclude-regex")
    args.remaps = parse_remaps(args.remap)
    return args


def message_class(type_name: str) -> Any:
    """The generated Python class of 'pkg/msg/Name' (ImportError/AttributeError when not built)."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def publisher_qos(offered: list[dict[str, Any]]) -> Any:
    """The recorded offers adapted as rosbag2 does: reliable / transient-local only if all offers were."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(o.get("reliability") != "best_effort" for o in offered)
    latched = bool(offered) and all(o.get("durability") == "transient_local" for o in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=PUBLISHER_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Player:
    """Publishes a bag's records on time; pause / resume / rate / play-next from any thread."""

    def __init__(self, node: Any, source: BagSource, args: argparse.Namespace):
        self.node, self.source, self.args = node, source, args
        self.window = playback_window(source.start_ns, args.start_offset, args.playback_duration,
                                      until_timestamp_ns(args.playback_until_sec, args.playback_until_nsec))
        self.clock = PlaybackClock(self.window.start_ns, time.monotonic_ns(), args.rate, args.start_paused)
        self.lock = threading.Lock()
        self.wake = threading.Event()
        self.stopped = False
        self.published = 0
        self._next_request: threading.Event | None = None
        self._next_done = False
        self.publishers = self._make_publishers()
        self._buffer: deque[tuple[Record, Any]] = deque()  # filled by the reader thread, emptied here
        self._window_over = False
        self._margin = SpinMargin()

    def _make_publishers(self) -> dict[str, Any]:
        excluded = list(self.args.exclude_topics) + (["/clock"] if self.args.clock else [])
        names = select_topics(self.source.topics, self.args.topics, self.args.regex,
                              self.args.exclude_regex, excluded)
        publishers = {}
        for name in names:
            topic = self.source.topics[name]
            try:
                msg_type = message_class(topic.type_name)
            except (ImportError, AttributeError, ValueError) as exc:
                print(f"player: ignoring topic {name}: type {topic.type_name} is not available ({exc})",
                      file=sys.stderr)
                continue
            installed = type_hash(topic.type_name)
            if topic.type_hash and installed and topic.type_hash != installed:
                print(f"player: warning: {name}: the bag's {topic.type_name} is not the installed one "
                      f"(type hash {topic.type_hash[:15]}… recorded, {installed[:15]}… installed); "
                      "subscribers may fail to decode it", file=sys.stderr)
            publishers[name] = self.node.create_publisher(msg_type, name, publisher_qos(topic.offered_qos))
        for name, why in self.source.skipped.items():
            print(f"player: ignoring topic {name}: {why}", file=sys.stderr)
        return publishers

    # ------------------------------------------------------------------ controls (any thread)
    def now_bag(self) -> int:
        """Bag time of the playback, held at the window's start during --delay and at its end after."""
        with self.lock:
            t = self.clock.bag_time(time.monotonic_ns())
        end = self.source.end_ns if self.window.stop_ns is None else min(self.window.stop_ns, self.source.end_ns)
        return max(self.window.start_ns, min(t, end))

    def set_paused(self, paused: bool) -> None:
        with self.lock:
            (self.clock.pause if paused else self.clock.resume)(time.monotonic_ns())
        self.wake.set()

    def toggle_paused(self) -> None:
        self.set_paused(not self.clock.paused)

    def set_rate(self, rate: float) -> None:
        check_rate(rate)
        with self.lock:
            self.clock.set_rate(rate, time.monotonic_ns())
        self.wake.set()

    def play_next(self, timeout: float = 2.0) -> bool:
        """Publish the next message now (only while paused, as rosbag2); True when one was published."""
        if not self.clock.paused:
            return False
        done = threading.Event()
        with self.lock:
            self._next_request, self._next_done = done, False
        self.wake.set()
        done.wait(timeout)
        return self._next_done

    def stop(self) -> None:
        self.stopped = True
        self.wake.set()

    # ------------------------------------------------------------------ playback (one thread)
    def run(self) -> None:
        """Play the window once, or forever with --loop, until stop()."""
        while not self.stopped:
            self._play_window()
            if not self.args.loop:
                break
        self._wait_for_acks()

    def _play_window(self) -> None:
        self._start_reader()
        self._wait_for_read_ahead()  # before the clock starts: opening the bag and its first chunks takes
        # from 0.1 s to seconds on a loaded machine, which would make the first messages late
        with self.lock:
            self.clock.jump(self.window.start_ns, time.monotonic_ns() + int(self.args.delay * NS))
        deadline = self._head_deadline
        try:
            while not self.stopped and self._head_ready():
                if wait_until(deadline, self.wake, margin=self._margin):
                    record, publisher = self._buffer.popleft()
                    self._publish(record, publisher)
                    continue
                self.wake.clear()
                if self._next_request is not None:
                    self._answer_play_next()
        finally:
            self._window_over = True
            self._reader.join()

    def _head_deadline(self) -> int | None:
        with self.lock:
            return self.clock.steady_time(self._buffer[0][0].log_time)

    def _publish(self, record: Record, publisher: Any) -> None:
        try:
            publisher.publish(record.data)
            self.published += 1
        except Exception as exc:  # a failed publish skips one message, as rosbag2 does
            print(f"player: failed to publish on {record.topic}: {exc}", file=sys.stderr)

    def _answer_play_next(self) -> None:
        with self.lock:
            request, self._next_request = self._next_request, None
        if self.clock.paused and self._buffer:
            record, publisher = self._buffer.popleft()
            self._publish(record, publisher)
            with self.lock:
                self.clock.jump(record.log_time, time.monotonic_ns())
            self._next_done = True
        request.set()

    def _start_reader(self) -> None:
        """Read the window's records into the buffer on a thread of their own: the mcap reader parses
        a whole chunk (thousands of records, 10-30 ms of Python) in one step, which would hold back
        every message due meanwhile; on its own thread it yields the interpreter lock every
        switch interval (main() makes that 0.5 ms)."""
        self._buffer.clear()
        self._window_over = False
        self._reader_done = threading.Event()
        records = self.source.records(list(self.publishers), self.window)
        publishers, buffer, limit = self.publishers, self._buffer, self.args.read_ahead_queue_size

        def read() -> None:
            try:
                for record in records:
                    while len(buffer) >= limit and not self._window_over:
                        time.sleep(0.001)
                    if self._window_over:
                        break
                    buffer.append((record, publishers[record.topic]))
            finally:
                self._reader_done.set()

        self._reader = threading.Thread(target=read, name="bag reader", daemon=True)
        self._reader.start()

    def _wait_for_read_ahead(self) -> None:
        while len(self._buffer) < self.args.read_ahead_queue_size and not self._reader_done.is_set():
            if self.stopped:
                return
            time.sleep(0.001)

    def _head_ready(self) -> bool:
        """True once the next record is buffered; False at the end of the window."""
        while not self._buffer:
            if self._reader_done.is_set() and not self._buffer:
                return False
            if self.stopped:
                return False
            time.sleep(0.0001)
        return True

    def _wait_for_acks(self) -> None:
        if self.args.wait_for_all_acked <= 0:
            return
        from rclpy.duration import Duration

        for publisher in self.publishers.values():
            publisher.wait_for_all_acked(Duration(nanoseconds=self.args.wait_for_all_acked * 1_000_000))


# ---------------------------------------------------------------------- entry point

def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(player's own arguments, the --ros-args sections). rclpy's remove_ros_args would also take
    the `old:=new` of --remap as a legacy remapping rule."""
    own, ros, inside = [], [], False
    for a in argv:
        if a == "--ros-args":
            inside = True
        elif inside and a == "--":
            inside = False
        elif inside:
            ros.append(a)
        else:
            own.append(a)
    return own, ros


def _ros_args(ros: Sequence[str], remaps: dict[str, str]) -> list[str]:
    """rosbag2 remaps by node remapping rules; the user's own --ros-args pass through."""
    extra = []
    for old, new in remaps.items():
        extra += ["-r", f"{old}:={new}"]
    return ["player", "--ros-args", *ros, *extra]


def _setup(argv: list[str]) -> tuple[argparse.Namespace, BagSource]:
    own, ros = split_ros_args(argv)
    args = parse_args(own)
    args.ros_args = ros
    return args, BagSource(args.bag_path)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `player` executable."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args, source = _setup(argv)
    except (UsageError, ValueError) as exc:  # BagError is a ValueError
        print("player: " + str(exc).replace("\n", "\\n"), file=sys.stderr)  # one line, whatever was typed
        return 2
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=_ros_args(args.ros_args, args.remaps), signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(NODE_NAME)
    player = Player(node, source, args)
    previous = {s: signal.signal(s, lambda *_: player.stop()) for s in (signal.SIGINT, signal.SIGTERM)}
    add_control_services(node, player)
    add_rate_parameter(node, player)
    if args.clock:
        add_clock_publisher(node, player, args.clock)
    terminal = Terminal(player, not args.disable_keyboard_controls)
    node.create_timer(PROGRESS_PERIOD_S, terminal.progress)
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin():
        try:
            executor.spin()
        except (ExternalShutdownException, Exception):  # shutdown races end the spin
            pass

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    gc.freeze()  # what setup made stays out of the collector's scans while playing
    sys.setswitchinterval(0.0005)  # the bag reader thread hands the interpreter back within 0.5 ms
    try:
        player.run()
    finally:
        terminal.close()
        executor.shutdown(timeout_sec=1.0)
        spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
