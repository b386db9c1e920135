"""A node's set_parameters services answered in its control loop's slack, one request at a time.

rclpy answers `~/set_parameters` and `~/set_parameters_atomically` on the node's executor as soon as a
request arrives, so requests arriving faster than one per cycle take the loop's thread: in one process
with the driver, a flood of updates (20 in flight) cut the 1 kHz loop to 574 steps/s, and each update
delayed the next limb state (docs/loop_cpu.md). The validation must stay on the loop's thread (it reads
and commits the state the loop uses), so instead the two services are taken from DDS by the loop itself:
right after a cycle's setpoint is published, at most one request, answered in a task queued behind the
events already waiting, and at most every MIN_INTERVAL (DDS is asked every POLL_INTERVAL while none
waits). A flood is then answered at that rate, each request in turn (the services' queue is rclpy's,
depth 1000), and the loop keeps its time. While no cycle runs, the node's timer answers every waiting
request (`serve_all`).

The services keep their names, types and QoS and are made on the node's own handle, so `ros2 param`,
`ros2 service list` and `ros2 node info` see them as before; the get/list/describe services stay on the
executor (cheap, and a client's read must not wait for a cycle). The answer is rclpy's own
(ParameterService's callbacks: the node's on-set-parameters callbacks, descriptors, read-only checks).
"""

from __future__ import annotations

import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import qos_profile_parameters
from rclpy.validate_topic_name import TOPIC_SEPARATOR_STRING

# [s] between two answered updates in the loop: 1 per 2 cycles at 1 kHz; an update's validation takes
# 0.3-0.9 ms of the thread (benchmarks/bench_container_parameters.py measures the flood)
MIN_INTERVAL = 0.002
# [s] between two asks of DDS while no request waits: an ask is two service takes, about 5 us of every
# 1 kHz cycle; a request then waits at most this much longer before it is taken
POLL_INTERVAL = 0.01


class SlackParameterUpdates:
    """`node`'s set_parameters and set_parameters_atomically, answered on demand (`serve_next`, `serve_all`)."""

    def __init__(self, node: Any, min_interval: float = MIN_INTERVAL) -> None:
        parameter_service = getattr(node, "_parameter_service", None)
        if parameter_service is None:
            raise ValueError(f"{node.get_name()} has no parameter services to answer in its slack")
        self._node = node
        self._min_interval = float(min_interval)
        self._last = -float("inf")
        self._next_poll = -float("inf")
        self._pending: tuple | None = None  # a request taken (as _take_one returns it), its answer queued
        self._services = []
        callbacks = {"set_parameters": (SetParameters, parameter_service._set_parameters_callback),
                     "set_parameters_atomically": (SetParametersAtomically,
                                                   parameter_service._set_parameters_atomically_callback)}
        for suffix, (srv_type, callback) in callbacks.items():
            name = TOPIC_SEPARATOR_STRING.join((node.get_name(), suffix))
            for service in [s for s in node.services if s.srv_name == name]:
                node.destroy_service(service)  # rclpy's, answered on the executor
            with node.handle:
                handle = _rclpy.Service(node.handle, srv_type, name, qos_profile_parameters.get_c_qos_profile())
            self._services.append((handle, srv_type, callback))
        self._turn = 0  # the service taken from first, alternating so neither starves the other
        self.answered = 0

    def serve_next(self, now: float | None = None) -> bool:
        """In a cycle's slack: take one waiting request, if its turn has come, and queue its answer behind
        the events waiting on the node's executor (at once without an executor). True if one was taken."""
        now = time.monotonic() if now is None else now
        if self._pending is not None or now - self._last < self._min_interval or now < self._next_poll:
            return False
        taken = self._take_one()
        if taken is None:
            self._next_poll = now + POLL_INTERVAL
            return False
        self._last = now
        executor = self._node.executor
        if executor is None:
            self._answer(*taken)
        else:
            self._pending = taken
            executor.create_task(self._answer_pending)
        return True

    def serve_all(self) -> int:
        """While no cycle runs: answer every waiting request now. Returns how many."""
        count = 0
        if self._pending is not None:
            self._answer_pending()
            count += 1
        while (taken := self._take_one()) is not None:
            self._answer(*taken)
            count += 1
        return count

    def _take_one(self) -> tuple | None:
        for i in range(len(self._services)):
            handle, srv_type, callback = self._services[(self._turn + i) % len(self._services)]
            with handle:
                request, header = handle.service_take_request(srv_type.Request)
            if header is not None:
                self._turn = (self._turn + i + 1) % len(self._services)
                return handle, srv_type, callback, request, header
        return None

    def _answer_pending(self) -> None:
        if self._pending is not None:
            taken, self._pending = self._pending, None
            self._answer(*taken)

    def _answer(self, handle, srv_type, callback, request, header) -> None:
        try:
            response = callback(request, srv_type.Response())
        except Exception as exc:  # a malformed request (e.g. an unknown type code) must not take the node down
            response = _refusal(srv_type, request, f"malformed request: {type(exc).__name__}: {exc}")
        request_id = header.request_id if isinstance(header, _rclpy.rmw_service_info_t) else header
        with handle:
            handle.service_send_response(response, request_id)
        self.answered += 1

    def destroy(self) -> None:
        for handle, _type, _callback in self._services:
            handle.destroy_when_not_in_use()
        self._services = []


def _refusal(srv_type, request, reason: str):
    """The answer refusing the whole request, in the shape of its service's response."""
    response = srv_type.Response()
    if srv_type is SetParametersAtomically:
        response.result = SetParametersResult(successful=False, reason=reason)
    else:
        response.results = [SetParametersResult(successful=False, reason=reason) for _ in request.parameters]
    return response
