"""Sine-sweep source for the clamped one-limb bandwidth bag: the only publisher of actuator_setpoints.

    python bags/sweep_publisher.py --duration S [--limb N] [--amplitude M] [--band F0 F1]

Answers every limb_states message with actuator_setpoints (stamped with that message's stamp, as
stiffness_controller does): a logarithmic sine sweep r_des = A sin(phase(tau)) on one limb, 0 on the
others, tau = the limb_states stamp minus the first one answered (the simulator's clock, so the sweep
is exact in simulated time). After `duration` it stops publishing (limb_driver holds the last
setpoint) and exits 0. It starts once `--subscribers` nodes subscribe to actuator_setpoints. Runs in its own process on an EventsExecutor so it keeps up with 1 kHz.
"""
from __future__ import annotations

import argparse
import math
import sys


def sweep_value(tau: float, amplitude: float, f0: float, f1: float, duration: float) -> float:
    """A sin(2 pi f0 (e^{r tau} - 1) / r), r = ln(f1/f0)/duration: instantaneous frequency f0 e^{r tau}."""
    rate = math.log(f1 / f0) / duration
    return amplitude * math.sin(2.0 * math.pi * f0 * math.expm1(rate * tau) / rate)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, required=True, help="sweep duration [s]")
    parser.add_argument("--limb", type=int, choices=(1, 2, 3), default=1, help="driven limb [1]")
    parser.add_argument("--amplitude", type=float, default=0.0005, help="setpoint amplitude [m] [0.0005]")
    parser.add_argument("--band", type=float, nargs=2, default=(0.5, 60.0), metavar=("F0", "F1"),
                        help="start and end frequency [Hz] [0.5 60]")
    parser.add_argument("--subscribers", type=int, default=1,
                        help="wait for this many actuator_setpoints subscribers before starting (limb_driver, "
                             "recorder) [1]")
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("sweep_publisher")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(JointState, "actuator_setpoints", qos)
    out = JointState(name=["limb_1", "limb_2", "limb_3"])
    state = {"t0": None, "sent": 0, "done": False, "go": False}
    limb = args.limb - 1
    f0, f1 = args.band

    def on_state(msg: JointState) -> None:
        if state["done"] or not state["go"]:
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if state["t0"] is None:
            state["t0"] = t
        tau = t - state["t0"]
        if tau > args.duration:
            state["done"] = True
            return
        r = [0.0, 0.0, 0.0]
        r[limb] = sweep_value(tau, args.amplitude, f0, f1, args.duration)
        out.header.stamp = msg.header.stamp
        out.position = r
        pub.publish(out)
        state["sent"] += 1

    node.create_subscription(JointState, "limb_states", on_state, qos)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and pub.get_subscription_count() < args.subscribers:
            executor.spin_once(timeout_sec=0.05)
        state["go"] = True
        while rclpy.ok() and not state["done"]:
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        return 130
    finally:
        print(f"sweep_publisher: {state['sent']} setpoints sent", flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
