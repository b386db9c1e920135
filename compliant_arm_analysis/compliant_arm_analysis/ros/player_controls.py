"""What the `player` node does beside publishing: rosbag2's control services, the `rate` parameter,
/clock for use_sim_time nodes, and the terminal's keys and status line."""
from __future__ import annotations

import sys
import threading
from typing import Any

from ..playback_schedule import NS, format_progress


def add_control_services(node: Any, player: Any) -> None:
    """rosbag2's control services under the node's private namespace (rosbag2 PlayerImpl's names and
    semantics). Those without a number to carry are std_srvs/Trigger (rosbag2_interfaces is not part of
    every install); set_rate / get_rate / burst / seek use compliant_arm_msgs types with
    rosbag2_interfaces' fields. ~/set_rate goes through the `rate` parameter, so both agree."""
    _add_trigger_services(node, player)
    _add_number_services(node, player)


def _add_trigger_services(node: Any, player: Any) -> None:
    """~/pause, ~/resume, ~/toggle_paused, ~/is_paused, ~/play_next, ~/stop (std_srvs/Trigger)."""
    from std_srvs.srv import Trigger

    def trigger(name: str, act):
        def callback(_request, response):
            response.success, response.message = act()
            return response
        node.create_service(Trigger, f"~/{name}", callback)

    def pause():
        player.set_paused(True)
        return True, "paused"

    def resume():
        player.set_paused(False)
        return True, "resumed"

    def toggle():
        player.toggle_paused()
        return True, "paused" if player.clock.paused else "resumed"

    def play_next():
        ok = player.play_next()
        return ok, "published the next message" if ok else "not paused, or no message left"

    def stop():
        player.stop()
        return True, "stopping"

    trigger("pause", pause)
    trigger("resume", resume)
    trigger("toggle_paused", toggle)
    trigger("is_paused", lambda: (player.clock.paused, str(player.clock.paused).lower()))
    trigger("play_next", play_next)
    trigger("stop", stop)


def _add_number_services(node: Any, player: Any) -> None:
    """~/set_rate, ~/get_rate, ~/burst, ~/seek (compliant_arm_msgs, rosbag2_interfaces' fields)."""
    from compliant_arm_msgs.srv import Burst, GetRate, Seek, SetRate

    def set_rate(request, response):
        from rclpy.parameter import Parameter

        result = node.set_parameters([Parameter("rate", value=float(request.rate))])[0]
        response.success = result.successful
        if not result.successful:
            node.get_logger().warning(result.reason)
        return response

    def get_rate(_request, response):
        response.rate = float(player.clock.rate)
        return response

    def burst(request, response):
        response.actually_burst = player.burst(int(request.num_messages))
        return response

    def seek(request, response):
        response.success = player.seek(request.time.sec * NS + request.time.nanosec)
        return response

    node.create_service(SetRate, "~/set_rate", set_rate)
    node.create_service(GetRate, "~/get_rate", get_rate)
    node.create_service(Burst, "~/burst", burst)
    node.create_service(Seek, "~/seek", seek)


def add_rate_parameter(node: Any, player: Any) -> None:
    """`rate` parameter (refused when not a finite number > 0, the rate in force kept)."""
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

    node.declare_parameter("rate", float(player.clock.rate),
                           ParameterDescriptor(description="playback rate (> 0); set it to change the rate"))

    def on_set(parameters):
        for p in parameters:
            if p.name == "rate":
                try:
                    player.set_rate(float(p.value))
                except (TypeError, ValueError) as exc:
                    return SetParametersResult(successful=False, reason=f"rate {p.value!r} refused: {exc}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def add_clock_publisher(node: Any, player: Any, hz: float):
    """/clock at hz (wall time) carrying the playback's bag time, as rosbag2's --clock; returns the tick
    function, which main calls once more when the playback is over: bag time then reaches the window's
    end, so a sim-time node's timer (an estimator's fit) also runs after the last message."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    publisher = node.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    msg = Clock()

    def tick():
        t = player.now_bag()
        msg.clock.sec, msg.clock.nanosec = divmod(t, NS)
        publisher.publish(msg)

    node.create_timer(1.0 / hz, tick)
    return tick


class Terminal:
    """Keyboard controls and the status line, only when stdin / stdout are terminals."""

    KEYS = {" ": "toggle", "\x1b[C": "next", "\x1b[A": "faster", "\x1b[B": "slower"}

    def __init__(self, player: Any, keyboard: bool, set_rate=None):
        self.player = player
        self.set_rate = set_rate or player.set_rate  # main passes the `rate` parameter's setter
        self.show = sys.stdout.isatty()
        self._saved = None
        if keyboard and sys.stdin.isatty():
            import termios
            import tty

            self._saved = termios.tcgetattr(sys.stdin.fileno())
            tty.setcbreak(sys.stdin.fileno())
            threading.Thread(target=self._read_keys, daemon=True).start()
            if self.show:
                print("player: space pause/resume, right arrow next message, up/down rate ±0.1", flush=True)

    def _read_keys(self) -> None:
        import os
        import select

        fd = sys.stdin.fileno()
        while not self.player.stopped:
            ready, _, _ = select.select([fd], [], [], 0.2)
            if not ready:
                continue
            key = os.read(fd, 8).decode(errors="replace")
            action = self.KEYS.get(key)
            if action == "toggle":
                self.player.toggle_paused()
            elif action == "next":
                threading.Thread(target=self.player.play_next, daemon=True).start()
            elif action in ("faster", "slower"):
                rate = self.player.clock.rate + (0.1 if action == "faster" else -0.1)
                if rate > 0:
                    self.set_rate(rate)

    def progress(self) -> None:
        if not self.show:
            return
        p = self.player
        position = (p.now_bag() - p.source.start_ns) / NS
        line = format_progress(position, p.source.duration_ns / NS, p.clock.rate, p.clock.paused)
        sys.stdout.write("\r" + line + "  ")
        sys.stdout.flush()

    def close(self) -> None:
        if self.show:
            sys.stdout.write("\n")
            sys.stdout.flush()
        if self._saved is not None:
            import termios

            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._saved)
