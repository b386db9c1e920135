"""Property test of the REAL stiffness_controller's parameter service, driven from outside over ROS.

limb_driver feeds the controller at 1 kHz; a hypothesis state machine sends sequences of updates
(one parameter or several at once): wrong lengths, wrong types, NaN, +-inf, 1e308, 0, negative,
empty strings and arrays, impossible and singular poses, values at and past every range of
controller_parameters, read-only and unset parameters, interleaved with mode switches and valid
updates. After every request it checks that:
- the request was answered, the process is alive and actuator_setpoints keep coming;
- a refusal carries a reason that names what is wrong;
- after a refusal every parameter (list_parameters + get_parameters) is bit-identical to before, and
  so are the target K and, once no ramp is running, the applied K on controller_status.
Seeded (derandomize) so every run sends the same sequences.
"""
from __future__ import annotations

import math
import threading
import time

import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule, run_state_machine_as_test

from compliant_arm_control.controller_parameters import CONTROL_MODES, STIFFNESS_CONTROLLER_PARAMETERS
from suite_processes import node_config_files

SPECS = {s.name: s for s in STIFFNESS_CONTROLLER_PARAMETERS}
HOME = [0.254, 0.508, 0.0]
K_TABLE1 = [175.0, 0.0, 0.0, 0.0, 350.0, 0.0, 0.0, 0.0, 22.6]
NASTY = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, -1.0, 1e-300, 1e12]
POSES = [[0.0, 0.0, 0.0], [10.0, 10.0, 0.0], [0.254, 0.508, 3.0], [0.254, -0.508, 0.0], [0.508, 0.0, 0.0],
         [0.26, 0.51, 0.02], HOME]
ANSWER_TIMEOUT = 10.0  # [s] for the parameter service to answer one request


def _edges(spec) -> list[float]:
    out = []
    for bound in (spec.min_value, spec.max_value):
        if bound is not None:
            out += [float(bound), math.nextafter(float(bound), -math.inf), math.nextafter(float(bound), math.inf)]
    return out


def _ros_value(name: str):
    """Values a ROS parameter can carry, hostile to `name`'s declaration (type, length, range)."""
    spec = SPECS[name]
    floats = st.sampled_from(NASTY + _edges(spec))
    other_types = st.one_of(st.none(), st.booleans(), st.integers(-2**63, 2**63 - 1), st.sampled_from(["", "x", "nan"]),
                            st.lists(st.integers(-5, 5), min_size=1, max_size=3), st.lists(st.booleans(), min_size=1, max_size=3))
    if spec.type == "string":
        return st.one_of(st.sampled_from(list(CONTROL_MODES) + ["", "stiffest", "PASSIVE"]), floats, other_types)
    if spec.type == "double":
        return st.one_of(floats, st.floats(allow_nan=True, allow_infinity=True), other_types)
    length = spec.length or 3
    near = {"cartesian_stiffness": K_TABLE1, "home_pose": HOME}.get(name, [0.0] * length)
    arrays = st.one_of(
        st.lists(floats, min_size=1, max_size=length + 1),
        st.tuples(st.integers(0, length - 1), floats).map(lambda iv: [iv[1] if i == iv[0] else v for i, v in enumerate(near)]),
        st.just("empty double array"),
    )
    if name == "home_pose":
        arrays = st.one_of(arrays, st.sampled_from(POSES))
    if name == "cartesian_stiffness":
        arrays = st.one_of(arrays, st.sampled_from([0.5, 1.0, 3.0, 50.0]).map(lambda s: [s * v for v in K_TABLE1]))
    return st.one_of(arrays, other_types)


def _parameter(name: str, value):
    from rclpy.parameter import Parameter

    if isinstance(value, str) and value == "empty double array":
        return Parameter(name, Parameter.Type.DOUBLE_ARRAY, [])
    return Parameter(name, value=value)


class Arm:
    """The processes, the test's view of their topics, and parameter calls that must be answered."""

    def __init__(self, launch, ros_node):
        from rclpy.parameter_client import AsyncParameterClient
        from sensor_msgs.msg import JointState

        from compliant_arm_msgs.msg import ControllerStatus

        self.ros = ros_node
        self.lock = threading.Lock()
        self.setpoints = 0
        self.status = None
        node = ros_node.node
        node.create_subscription(JointState, "actuator_setpoints", self._on_setpoint, 10, raw=True)
        node.create_subscription(ControllerStatus, "controller_status", self._on_status, 10)
        self.driver = launch("limb_driver", param_files=node_config_files("limb_driver"))
        self.controller = launch("stiffness_controller", param_files=node_config_files("stiffness_controller"))
        self.params = AsyncParameterClient(node, "stiffness_controller")
        assert self.params.wait_for_services(timeout_sec=20.0), self.controller.output()[-2000:]
        assert ros_node.wait_for(lambda: self.setpoints > 500, 40.0), "the loop is not running"

    def _on_setpoint(self, _raw):
        with self.lock:
            self.setpoints += 1

    def _on_status(self, msg):
        with self.lock:
            self.status = msg

    def _answer(self, future):
        assert self.ros.wait_for(future.done, ANSWER_TIMEOUT), "the parameter service did not answer"
        return future.result()

    def set(self, parameters) -> tuple[bool, str]:
        if len(parameters) == 1:
            result = self._answer(self.params.set_parameters(parameters)).results[0]
        else:
            result = self._answer(self.params.set_parameters_atomically(parameters)).result
        return result.successful, result.reason

    def all_parameters(self) -> str:
        """Every parameter's name and value, exactly (repr keeps every bit; NaN compares equal)."""
        from rclpy.parameter import parameter_value_to_python

        names = sorted(self._answer(self.params.list_parameters()).result.names)
        values = self._answer(self.params.get_parameters(names)).values
        return repr([(n, parameter_value_to_python(v)) for n, v in zip(names, values, strict=True)])

    def get(self, name: str):
        from rclpy.parameter import parameter_value_to_python

        return parameter_value_to_python(self._answer(self.params.get_parameters([name])).values[0])

    def fresh_status(self):
        """A controller_status published after this call."""
        t = time.time_ns()

        def newer():
            with self.lock:
                s = self.status
            return s if s is not None and s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec > t else None

        assert self.ros.wait_for(lambda: newer() is not None, 5.0), "controller_status stopped"
        return newer()

    def loop_running(self) -> bool:
        with self.lock:
            n = self.setpoints
        return self.ros.wait_for(lambda: self.setpoints > n + 5, 5.0)


NAMES = sorted(SPECS) + ["arm.spring_stiffness"]


def make_machine(arm: Arm):
    class ParameterService(RuleBasedStateMachine):
        def __init__(self):
            super().__init__()
            self.ramp_done_at = 0.0  # wall time after which applied K equals target

        def _send(self, parameters):
            before = arm.all_parameters()
            status = arm.fresh_status()
            ok, reason = arm.set(parameters)
            if ok:
                if any(p.name == "cartesian_stiffness" for p in parameters):
                    ramp = arm.get("stiffness_ramp_time")
                    self.ramp_done_at = time.monotonic() + ramp + 0.1
                return
            names = [p.name for p in parameters]
            assert reason.strip() and (any(n in reason for n in names) or "K" in reason or "pose" in reason
                                       or "limb" in reason or "parameter" in reason), (names, reason)
            assert "internal error" not in reason and "Traceback" not in reason, reason
            assert arm.all_parameters() == before, f"parameters changed by a refused update of {names}: {reason}"
            after = arm.fresh_status()
            assert list(after.target_stiffness) == list(status.target_stiffness)
            if time.monotonic() > self.ramp_done_at and list(status.applied_stiffness) == list(status.target_stiffness):
                assert list(after.applied_stiffness) == list(status.applied_stiffness)

        @rule(name=st.sampled_from(NAMES[:-1]), data=st.data())
        def set_one(self, name, data):
            self._send([_parameter(name, data.draw(_ros_value(name)))])

        @rule(data=st.data(), names=st.lists(st.sampled_from(NAMES), min_size=2, max_size=3, unique=True))
        def set_together(self, data, names):
            self._send([_parameter(n, data.draw(_ros_value(n)) if n in SPECS else [1.0, 2.0, 3.0]) for n in names])

        @rule(mode=st.sampled_from(CONTROL_MODES))
        def switch_mode(self, mode):
            self._send([_parameter("mode", mode)])

        @rule(scale=st.sampled_from([0.5, 1.0, 2.0]))
        def valid_stiffness(self, scale):
            self._send([_parameter("cartesian_stiffness", [scale * v for v in K_TABLE1])])

        @invariant()
        def alive_and_looping(self):
            assert arm.controller.alive(), arm.controller.output()[-3000:]
            assert arm.loop_running(), "actuator_setpoints stopped"

    return ParameterService


@pytest.mark.timeout(240)
def test_parameter_service_survives_any_update_sequence(launch, ros_node):
    arm = Arm(launch, ros_node)
    run_state_machine_as_test(make_machine(arm), settings=settings(
        max_examples=25, stateful_step_count=15, deadline=None, derandomize=True, database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much]))
    output = arm.controller.output()
    assert "Traceback" not in output and "bug in the parameter update path" not in output, output[-3000:]
    assert arm.controller.alive() and arm.driver.alive()
