"""`player`: play a bag back into the ROS graph (the stand-in for `ros2 bag play`).

    player BAG [-r RATE] [-l] [--topics T ...] [-e REGEX] [-x REGEX] [--exclude-topics T ...]
           [-m OLD:=NEW ...] [--start-offset S] [--playback-duration S]
           [--playback-until-sec S | --playback-until-nsec NS] [-d S] [-p] [--clock [HZ]]
           [--qos-profile-overrides-path FILE] [--read-ahead-queue-size N] [--wait-for-all-acked MS]
           [--disable-keyboard-controls]

BAG is a rosbag2 directory or a `.mcap` file. Each message is published as the CDR bytes stored in
the bag (no decode), at its recorded receive time / RATE, on a publisher with the QoS its recorders
saw offered (`offered_qos_profiles`: reliable / transient-local only when every offer was) or the
one --qos-profile-overrides-path gives. Options have rosbag2's names and meaning. While playing, the
node `rosbag2_player` offers rosbag2's control services under its name: ~/pause, ~/resume,
~/toggle_paused, ~/is_paused, ~/play_next, ~/stop (std_srvs/Trigger), ~/set_rate, ~/get_rate,
~/burst, ~/seek (compliant_arm_msgs/srv/SetRate, GetRate, Burst, Seek: rosbag2_interfaces' fields),
and a `rate` parameter. In a terminal: space pauses / resumes, right arrow plays the next message,
up / down change the rate by 0.1, and a status line shows the bag time; nothing is printed when
stdout is not a terminal. Ctrl-C stops and exits 0; a bad argument is one line on stderr, exit 2.
"""
from __future__ import annotations

import argparse
import gc
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from compliant_arm_control.command_line import OneLineParser, UsageError, exit_status, fail, finite_number
from compliant_arm_control.graph_cli import check_ros_args, init_ros

from ..playback_schedule import check_regex, parse_remaps, playback_window, until_timestamp_ns
from ..player_source import BagSource
from ..qos_overrides import read_qos_overrides

NODE_NAME = "rosbag2_player"  # rosbag2's player node name
PROGRESS_PERIOD_S = 0.1  # the terminal's status line


def build_parser() -> argparse.ArgumentParser:
    positive, not_negative = finite_number(float, positive=True), finite_number(float, minimum=0.0)
    p = OneLineParser(prog="player", description=__doc__.split("\n\n")[0])
    p.add_argument("bag_path", help="rosbag2 bag directory or .mcap file")
    p.add_argument("-s", "--storage", default="mcap", choices=("mcap",), help="storage plugin (mcap)")
    p.add_argument("--read-ahead-queue-size", type=int, default=1000, help="messages held ahead of playback")
    p.add_argument("-r", "--rate", type=positive, default=1.0, help="playback rate (> 0)")
    p.add_argument("--topics", nargs="+", default=[], metavar="topic", help="topics to play")
    p.add_argument("-e", "--regex", default="", help="play only topics matching this regular expression")
    p.add_argument("-x", "--exclude-regex", default="", help="do not play topics matching this regular expression")
    p.add_argument("--exclude-topics", nargs="+", default=[], metavar="topic", help="topics not to play")
    p.add_argument("--qos-profile-overrides-path", default="", metavar="FILE",
                   help="YAML file of QoS profiles for specific topics (as ros2 bag play)")
    p.add_argument("-l", "--loop", action="store_true", help="start again at the end, forever")
    p.add_argument("-m", "--remap", nargs="+", default=[], metavar="old:=new", help="topic remappings")
    p.add_argument("--clock", type=positive, nargs="?", const=40.0, default=0.0, metavar="HZ",
                   help="publish rosgraph_msgs/Clock on /clock at HZ (default 40) for use_sim_time nodes")
    p.add_argument("-d", "--delay", type=not_negative, default=0.0, help="seconds to wait before playing (each loop)")
    p.add_argument("--playback-duration", type=float, default=-1.0, help="seconds of bag to play (negative: all)")
    until = p.add_mutually_exclusive_group()
    until.add_argument("--playback-until-sec", type=float, default=-1.0, help="stop at this bag time (s since epoch)")
    until.add_argument("--playback-until-nsec", type=int, default=-1, help="stop at this bag time (ns since epoch)")
    p.add_argument("--disable-keyboard-controls", action="store_true", help="ignore the keyboard")
    p.add_argument("-p", "--start-paused", action="store_true", help="start paused")
    p.add_argument("--start-offset", type=not_negative, default=0.0, help="start this many seconds into the bag")
    p.add_argument("--wait-for-all-acked", type=int, default=1000, metavar="TIMEOUT",
                   help="ms to wait at the end for reliable readers to acknowledge (rosbag2: off by default; "
                        "here 1000 so the last messages are not lost when the player exits)")
    return p


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """The player's options, checked (a usage error exits 2 with one line), and its ROS arguments
    (`ros_args`)."""
    args = build_parser().parse_args(list(argv))
    if args.read_ahead_queue_size < 1:
        raise UsageError(f"--read-ahead-queue-size {args.read_ahead_queue_size} must be at least 1")
    check_regex(args.regex, "--regex")
    check_regex(args.exclude_regex, "--exclude-regex")
    args.remaps = parse_remaps(args.remap)
    args.qos_overrides = read_qos_overrides(args.qos_profile_overrides_path) if args.qos_profile_overrides_path else {}
    return args


def _ros_args(ros: Sequence[str], remaps: dict[str, str]) -> list[str]:
    """rosbag2 remaps by node remapping rules; the user's own --ros-args sections pass through. (rclpy's
    remove_ros_args is not used on the player's own arguments: it would take `--remap old:=new` as a
    legacy remapping rule.)"""
    extra = [arg for old, new in remaps.items() for arg in ("-r", f"{old}:={new}")]
    return ["player", *ros, *(["--ros-args", *extra] if extra else [])]


def _setup(argv: list[str]) -> tuple[argparse.Namespace, BagSource]:
    args = parse_args(argv)
    check_ros_args(_ros_args(args.ros_args, args.remaps)[1:])
    return args, BagSource(args.bag_path)


def _make_player(node: Any, source: BagSource, args: argparse.Namespace) -> Any:
    from .player_engine import Player
    from .player_publishers import make_publishers

    for note in source.notes:
        print(f"player: warning: {note}", file=sys.stderr)
    window = playback_window(source.start_ns, args.start_offset, args.playback_duration,
                             until_timestamp_ns(args.playback_until_sec, args.playback_until_nsec))
    publishers = make_publishers(node, source, args, args.qos_overrides)
    return Player(source, publishers, window, rate=args.rate, paused=args.start_paused, loop=args.loop,
                  delay_s=args.delay, read_ahead=args.read_ahead_queue_size)


def _wait_for_acks(publishers: dict[str, Any], timeout_ms: int) -> None:
    if timeout_ms <= 0:
        return
    from rclpy.duration import Duration

    for publisher in publishers.values():
        publisher.wait_for_all_acked(Duration(nanoseconds=timeout_ms * 1_000_000))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `player` executable."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args, source = _setup(argv)
    except SystemExit as stop:  # --help (0) or a usage error (2, already said on one line)
        return exit_status(stop)
    except (UsageError, ValueError) as exc:  # BagError is a ValueError
        return fail("player", exc)
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from .player_controls import Terminal, add_clock_publisher, add_control_services, add_rate_parameter

    try:
        init_ros("player", _ros_args(args.ros_args, args.remaps)[1:], signal_handler_options=SignalHandlerOptions.NO)
    except UsageError as exc:  # what only rcl's init checks (an enclave name)
        return fail("player", exc)
    node = rclpy.create_node(NODE_NAME)
    player = _make_player(node, source, args)
    previous = {s: signal.signal(s, lambda *_: player.stop()) for s in (signal.SIGINT, signal.SIGTERM)}
    add_rate_parameter(node, player)
    add_control_services(node, player)
    last_clock_tick = add_clock_publisher(node, player, args.clock) if args.clock else None
    terminal = Terminal(player, not args.disable_keyboard_controls,
                        set_rate=lambda rate: node.set_parameters([Parameter("rate", value=float(rate))]))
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
        if last_clock_tick is not None:
            last_clock_tick()
        _wait_for_acks(player.publishers, args.wait_for_all_acked)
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
