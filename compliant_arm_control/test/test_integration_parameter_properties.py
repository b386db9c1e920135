"""Hostile parameter updates, sent from outside to the parameter services of the REAL limb_driver,
wrench_estimator and stiffness_estimator processes (hypothesis, derandomized: the same sequences every
run). Each example is a sequence of updates — wrong types and lengths, NaN, ±inf, ±1e308, 0, negative,
empty strings and lists, values at and just past every range, unknown names — interleaved with mode
switches (limb_driver `environment.mode`). For every update: the node answers, a refusal carries a
reason, every parameter after a refusal is bit-identical to before, an acceptance stores exactly what
was sent; after every example the node is alive, and limb_driver still publishes limb_states.
(stiffness_controller's parameters have their own property test.)"""
from __future__ import annotations

import math
import struct
import threading
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.arm_parameters import arm_parameter_specs
from compliant_arm_control.controller_parameters import (
    STIFFNESS_ESTIMATOR_PARAMETERS,
    WRENCH_ESTIMATOR_PARAMETERS,
)
from compliant_arm_sim.driver_parameters import limb_driver_parameter_specs
from compliant_arm_sim.environment import ENVIRONMENT_MODES

ROOT = Path(__file__).resolve().parents[2]
OWN_FILES = {
    "limb_driver": ROOT / "compliant_arm_sim" / "config" / "limb_driver.yaml",
    "wrench_estimator": ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml",
    "stiffness_estimator": ROOT / "compliant_arm_control" / "config" / "stiffness_estimator.yaml",
}
SPECS = {
    "limb_driver": (*limb_driver_parameter_specs(ArmConfig.default()), *arm_parameter_specs()),
    "wrench_estimator": (*WRENCH_ESTIMATOR_PARAMETERS, *arm_parameter_specs()),
    "stiffness_estimator": (*STIFFNESS_ESTIMATOR_PARAMETERS, *arm_parameter_specs()),
}
EXAMPLES = {"limb_driver": 60, "wrench_estimator": 15, "stiffness_estimator": 40}
ANSWER_TIMEOUT_S = 10.0

HOSTILE_FLOATS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, -1.0, 5e-324, 1e-12]),
    st.floats(allow_nan=True, allow_infinity=True))


def edge_values(spec) -> st.SearchStrategy:
    """The spec's limits, the next doubles past them, and its choices with near misses."""
    values = []
    for limit, away in ((spec.min_value, -math.inf), (spec.max_value, math.inf)):
        if limit is not None:
            values += [float(limit), math.nextafter(float(limit), away)]
            if spec.type == "integer":
                values += [int(limit), int(limit) + (1 if away > 0 else -1)]
    values += list(spec.choices) + [c.upper() for c in spec.choices] + [c + " " for c in spec.choices]
    if not values:
        return st.nothing()
    if spec.type == "double_array":
        length = spec.length or 3
        return st.builds(lambda v, i: [v if j == i else float(spec.default[j % len(spec.default)]) if isinstance(
            spec.default, list) and spec.default else v for j in range(length)], st.sampled_from(values),
            st.integers(0, length - 1))
    return st.sampled_from(values)


def in_range(spec) -> st.SearchStrategy:
    """Values a spec accepts by type and range (the node may still refuse them as a whole)."""
    low = -1e3 if spec.min_value is None else spec.min_value
    high = 1e3 if spec.max_value is None else spec.max_value
    if spec.type == "double":
        return st.floats(low, high)
    if spec.type == "integer":
        return st.integers(int(low), int(high))
    if spec.type == "double_array":
        length = st.just(spec.length) if spec.length else st.integers(0, 8)
        return length.flatmap(lambda n: st.lists(st.floats(low, high), min_size=n, max_size=n))
    if spec.type == "bool":
        return st.booleans()
    return st.sampled_from(spec.choices) if spec.choices else st.text(max_size=12)


def same_type_hostile(spec) -> st.SearchStrategy:
    """The right ROS type, hostile contents: reaches the node's own validation."""
    if spec.type == "double":
        return HOSTILE_FLOATS
    if spec.type == "integer":
        return st.sampled_from([0, -1, 2**63 - 1, -2**63, 2**31])
    if spec.type == "double_array":
        return st.one_of(st.lists(HOSTILE_FLOATS, max_size=10),
                         st.lists(HOSTILE_FLOATS, min_size=spec.length or 2, max_size=spec.length or 2))
    if spec.type == "string":
        return st.one_of(st.sampled_from(["", " ", "nan", "free\x00", "ü" * 50]), st.text(max_size=8))
    return st.booleans()


def other_type(spec) -> st.SearchStrategy:
    """Any other ROS type: refused by rclpy's static typing before the node sees it."""
    return st.one_of(HOSTILE_FLOATS, st.integers(-2**63, 2**63 - 1), st.booleans(), st.text(max_size=8),
                     st.lists(st.integers(-10, 10), min_size=1, max_size=4),
                     st.lists(st.text(max_size=3), min_size=1, max_size=3))


def hostile_value(spec) -> st.SearchStrategy:
    return st.one_of(edge_values(spec), same_type_hostile(spec), in_range(spec), other_type(spec))


def updates(node: str) -> st.SearchStrategy:
    specs = SPECS[node]
    update = st.sampled_from(specs).flatmap(lambda s: st.tuples(st.just(s.name), hostile_value(s)))
    unknown = st.tuples(st.sampled_from(["no_such_parameter", "", "rate.", "environment"]), HOSTILE_FLOATS)
    choices = [update, unknown]
    if node == "limb_driver":
        choices.append(st.tuples(st.just("environment.mode"), st.sampled_from(ENVIRONMENT_MODES)))
    return st.lists(st.one_of(*choices), min_size=1, max_size=6)


def to_parameter(name: str, value):
    """rclpy Parameter of exactly that value and its natural type (an empty list as a double array)."""
    from rclpy.parameter import Parameter

    if isinstance(value, list) and not value:
        return Parameter(name, Parameter.Type.DOUBLE_ARRAY, [])
    return Parameter(name, value=value)


def bits(value_msg) -> tuple:
    """A ParameterValue as comparable bits (NaN == NaN, -0.0 != 0.0)."""
    def f(x):
        return struct.pack("<d", x)
    return (value_msg.type, value_msg.bool_value, value_msg.integer_value, f(value_msg.double_value),
            value_msg.string_value, tuple(value_msg.bool_array_value), tuple(value_msg.integer_array_value),
            tuple(f(x) for x in value_msg.double_array_value), tuple(value_msg.string_array_value))


class Client:
    """Synchronous calls on an AsyncParameterClient whose node spins in the test node's thread."""

    def __init__(self, ros_node, target: str):
        from rclpy.parameter_client import AsyncParameterClient

        self.client = AsyncParameterClient(ros_node.node, target)
        assert self.client.wait_for_services(timeout_sec=30.0), f"{target}: no parameter services"
        self.names = sorted(self.wait(self.client.list_parameters()).result.names)

    @staticmethod
    def wait(future):
        done = threading.Event()
        future.add_done_callback(lambda _f: done.set())
        assert done.wait(ANSWER_TIMEOUT_S), "the node did not answer a parameter request"
        return future.result()

    def state(self) -> dict[str, tuple]:
        values = self.wait(self.client.get_parameters(self.names)).values
        return {name: bits(v) for name, v in zip(self.names, values, strict=True)}

    def set(self, parameter):
        return self.wait(self.client.set_parameters([parameter])).results[0]


def _limb_states_counter(ros_node):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    count = [0]
    ros_node.node.create_subscription(JointState, "limb_states", lambda _m: count.__setitem__(0, count[0] + 1),
                                      QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE), raw=True)
    return count


@pytest.mark.parametrize("node", list(EXAMPLES))
def test_hostile_updates_are_answered_refused_with_a_reason_and_change_nothing(launch, ros_node, node):
    proc = launch(node, param_files=[OWN_FILES[node]])
    client = Client(ros_node, f"/{node}")
    published = _limb_states_counter(ros_node) if node == "limb_driver" else None
    if published is not None:
        assert ros_node.wait_for(lambda: published[0] > 100, 20.0), "limb_driver publishes no limb_states"

    @settings(max_examples=EXAMPLES[node], derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(updates(node))
    def check(sequence):
        for name, value in sequence:
            try:
                parameter = to_parameter(name, value)
            except TypeError:
                continue  # not expressible as a ROS parameter (e.g. mixed list); nothing to send
            before = client.state()
            result = client.set(parameter)
            after = client.state()
            if name not in client.names:
                assert not result.successful and after == before, f"undeclared {name!r} = {value!r}: {result}"
            elif result.successful:
                sent = bits(parameter.to_parameter_msg().value)
                assert after[name] == sent, f"{name} = {value!r} accepted but stored {after[name]}"
            else:
                assert result.reason.strip(), f"{name} = {value!r} refused without a reason"
                assert after == before, f"{name} = {value!r} refused ({result.reason}) but the state changed"
        assert proc.alive(), proc.output()[-3000:]
        if published is not None:
            seen = published[0]
            assert ros_node.wait_for(lambda: published[0] > seen + 50, 5.0), \
                f"limb_driver stopped publishing after {sequence}"

    check()
    assert proc.alive(), proc.output()[-3000:]
