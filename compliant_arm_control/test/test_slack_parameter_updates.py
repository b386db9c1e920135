"""SlackParameterUpdates: a node's set_parameters services answered only when its loop says so.

In one process (a node with a declared parameter and a validating callback, a parameter client, one
EventsExecutor), because what is pinned is when a request is answered: not on arrival, but at the next
`serve_next` whose turn has come (at most one per MIN_INTERVAL), or all at once by `serve_all`; with
rclpy's own answer (the callback's verdict and reason, read-only and undeclared names refused), get/list
still on the executor, and a malformed request refused without harm to the node. The controller's use
over ROS: test_integration_parameters.py, test_integration_controller_parameter_properties.py.
"""
from __future__ import annotations

import time

import pytest
import rclpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterValue, SetParametersResult
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.signals import SignalHandlerOptions

from compliant_arm_control.ros.slack_parameter_updates import SlackParameterUpdates


@pytest.fixture(scope="module")
def setup():
    """('gain' >= 0 accepted, 'fixed' read-only) a served node, a client node, one EventsExecutor."""
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("served", context=context)
    node.declare_parameter("gain", 1.0)
    from rcl_interfaces.msg import ParameterDescriptor
    node.declare_parameter("fixed", 2.0, ParameterDescriptor(read_only=True))

    def check(parameters):
        for p in parameters:
            if p.name == "gain" and not (isinstance(p.value, float) and p.value >= 0.0):
                return SetParametersResult(successful=False, reason=f"gain must be a float >= 0, not {p.value!r}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(check)
    updates = SlackParameterUpdates(node)
    client_node = rclpy.create_node("client", context=context)
    client = AsyncParameterClient(client_node, "served")
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    executor.add_node(client_node)
    assert client.wait_for_services(5.0), "the served node's parameter services are not visible"
    yield node, updates, client, client_node, executor
    updates.destroy()
    client_node.destroy_node()
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def _spin(executor, seconds: float, until=lambda: False) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end and not until():
        executor.spin_once(timeout_sec=0.01)


def _serve_when_taken(updates, executor, future, timeout=5.0) -> None:
    """serve_next until a request was taken (it may still be in DDS), then spin until its answer arrives."""
    deadline = time.monotonic() + timeout
    while not updates.serve_next() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    _spin(executor, timeout, future.done)
    assert future.done(), "no answer after the request was taken"


def test_a_request_is_answered_only_in_the_slack(setup):
    node, updates, client, _client_node, executor = setup
    node.set_parameters([Parameter("gain", value=1.0)])
    future = client.set_parameters([Parameter("gain", value=3.5)])
    _spin(executor, 0.5)
    assert not future.done() and node.get_parameter("gain").value == 1.0
    _serve_when_taken(updates, executor, future)
    assert future.result().results[0].successful
    assert node.get_parameter("gain").value == 3.5


def test_one_request_per_min_interval(setup):
    node, updates, client, _client_node, executor = setup
    futures = [client.set_parameters([Parameter("gain", value=float(i))]) for i in range(3)]
    _spin(executor, 0.3)
    start = time.monotonic() + 10.0  # beyond any earlier call's time
    assert updates.serve_next(start)
    assert not updates.serve_next(start + 0.5 * updates._min_interval)  # too soon, and one still queued
    _spin(executor, 2.0, futures[0].done)
    assert not updates.serve_next(start + 0.5 * updates._min_interval)
    assert updates.serve_next(start + 1.5 * updates._min_interval)
    assert updates.serve_all() == 2  # the second (its queued answer, given now) and the third
    _spin(executor, 2.0, lambda: all(f.done() for f in futures))
    assert [f.result().results[0].successful for f in futures] == [True] * 3
    assert node.get_parameter("gain").value == 2.0  # in the order sent


def test_refusals_keep_rclpys_answer_and_the_last_good_value(setup):
    node, updates, client, _client_node, executor = setup
    node.set_parameters([Parameter("gain", value=4.0)])
    refused = client.set_parameters([Parameter("gain", value=-1.0)])
    read_only = client.set_parameters([Parameter("fixed", value=5.0)])
    atomic = client.set_parameters_atomically([Parameter("gain", value=-2.0)])
    _spin(executor, 0.3)
    deadline = time.monotonic() + 5.0
    while not all(f.done() for f in (refused, read_only, atomic)) and time.monotonic() < deadline:
        updates.serve_all()
        executor.spin_once(timeout_sec=0.01)
    assert "gain must be a float >= 0" in refused.result().results[0].reason
    assert not read_only.result().results[0].successful
    assert not atomic.result().result.successful and "gain must be" in atomic.result().result.reason
    assert node.get_parameter("gain").value == 4.0 and node.get_parameter("fixed").value == 2.0


def test_reads_stay_on_the_executor(setup):
    _node, _updates, client, _client_node, executor = setup
    future = client.get_parameters(["gain"])
    _spin(executor, 5.0, future.done)  # nobody serves the slack
    assert future.done() and future.result().values[0].type == 3


def test_without_an_executor_the_answer_is_given_at_once(setup):
    node, _updates, _client, client_node, executor = setup
    lonely = rclpy.create_node("lonely", context=node.context)  # on no executor
    lonely.declare_parameter("gain", 1.0)
    updates = SlackParameterUpdates(lonely)
    client = AsyncParameterClient(client_node, "lonely")
    try:
        assert client.wait_for_services(5.0)
        future = client.set_parameters([Parameter("gain", value=7.0)])
        deadline = time.monotonic() + 5.0
        while not updates.serve_next(time.monotonic() + 100.0) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        assert lonely.get_parameter("gain").value == 7.0  # answered inside serve_next
        _spin(executor, 5.0, future.done)
        assert future.result().results[0].successful
    finally:
        updates.destroy()
        lonely.destroy_node()


def _raw_request(srv_type, parameters):
    if srv_type is SetParametersAtomically:
        return SetParametersAtomically.Request(parameters=parameters)
    return SetParameters.Request(parameters=parameters)


names = st.sampled_from(["gain", "fixed", "undeclared", "", "a/b", "gain" * 40])
values = st.builds(ParameterValue, type=st.integers(0, 255),
                   double_value=st.floats(allow_nan=True, allow_infinity=True),
                   integer_value=st.integers(-2**63, 2**63 - 1), bool_value=st.booleans(),
                   string_value=st.text(max_size=20),
                   double_array_value=st.lists(st.floats(allow_nan=True), max_size=4))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(srv=st.sampled_from([SetParameters, SetParametersAtomically]),
       parameters=st.lists(st.builds(ParameterMsg, name=names, value=values), max_size=3))
def test_hostile_requests_are_answered_and_harm_nothing(setup, srv, parameters):
    """Any request (unknown type codes, undeclared or read-only names, NaN) gets an answer of its
    service's shape; gain ends a float >= 0 or where it was; the node keeps serving."""
    node, updates, _client, client_node, executor = setup
    node.set_parameters([Parameter("gain", value=1.5)])
    client = client_node.create_client(srv, "/served/" + ("set_parameters_atomically" if srv is SetParametersAtomically
                                                          else "set_parameters"))
    try:
        assert client.wait_for_service(5.0)
        future = client.call_async(_raw_request(srv, parameters))
        deadline = time.monotonic() + 5.0
        while not future.done() and time.monotonic() < deadline:
            updates.serve_all()
            executor.spin_once(timeout_sec=0.01)
        assert future.done(), "a request went unanswered"
        response = future.result()
        if srv is SetParameters:
            assert len(response.results) == len(parameters)
        gain = node.get_parameter("gain").value
        assert isinstance(gain, float) and gain >= 0.0
        assert node.get_parameter("fixed").value == 2.0
    finally:
        client_node.destroy_client(client)
