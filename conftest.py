"""Fixtures shared by every package's tests: isolated ROS domains, real processes, a test-side node.

Integration tests start the suite's installed executables as separate processes (as `ros2 run`
would) and talk to them over ROS from a node that lives in the test process.
"""
from __future__ import annotations

import itertools
import os
import random
import subprocess
import threading
from pathlib import Path

import pytest

import suite_processes

# One domain per test, starting from a per-run random base so parallel runs cannot cross-talk
# even outside a network namespace (Fast DDS domains 0..232 fit the port range).
_DOMAIN_BASE = int(os.environ.get("CA_TEST_DOMAIN_BASE", random.randrange(1, 200)))
_domains = itertools.count()


@pytest.fixture
def ros_domain() -> int:
    """A ROS_DOMAIN_ID of this test's own."""
    return 1 + (_DOMAIN_BASE + next(_domains)) % 230


@pytest.fixture
def launch(ros_domain, tmp_path, request):
    """launch(executable, *args, name=, params=, param_files=) -> SuiteProcess; all stopped at teardown.

    At normal priority, as `ros2 run` starts a node: the tests check the nodes, not the runner's
    real-time scheduling (whose throttling, when real-time tasks take 95 % of a core, would stall the
    loop for tens of milliseconds at unpredictable times). A test that measures what the loop achieves
    passes its own `scheduling=` (the live-estimate test: real-time, one core each)."""
    group = suite_processes.ProcessGroup(ros_domain, tmp_path / "logs")

    def start(executable, *args, **kwargs):
        kwargs.setdefault("scheduling", suite_processes.Scheduling())
        return group.start(executable, *args, **kwargs)

    yield start
    failed = getattr(request.node, "rep_call", None)
    group.stop_all()
    if failed is not None and failed.failed:
        print(group.report())


# Tests that start processes or talk over ROS are "integration"; `make unit` leaves them out.
_PROCESS_FIXTURES = {"launch", "ros_node", "ros_domain"}


def pytest_collection_modifyitems(items):
    for item in items:
        uses_processes = _PROCESS_FIXTURES & set(getattr(item, "fixturenames", ()))
        if uses_processes or Path(str(item.path)).name.startswith("test_integration_"):
            item.add_marker(pytest.mark.integration)


@pytest.fixture(autouse=True)
def _unit_tests_start_no_process(request, monkeypatch):
    """Under `make unit` (CA_UNIT_ONLY=1) a test not marked integration cannot start a process, so the
    marker, not a name, decides what is a unit test."""
    if not os.environ.get("CA_UNIT_ONLY") or request.node.get_closest_marker("integration"):
        return

    def refuse(self, args, *rest, **kwargs):
        raise RuntimeError(f"{request.node.nodeid} starts a process ({args!r}): mark it @pytest.mark.integration")

    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if rep.when == "call":
        item.rep_call = rep


class TestNode:
    """An rclpy node in a private context on the test's domain, spun in a background thread."""

    def __init__(self, domain_id: int, name: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # shutdown races end the spin
            pass

    def wait_for(self, predicate, timeout: float) -> bool:
        return suite_processes.wait_until(predicate, timeout)

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)
        self._thread.join(timeout=2.0)


@pytest.fixture
def ros_node(ros_domain, request):
    """TestNode whose `.node` is an rclpy Node on the test's domain."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_STATIC_PEERS"] = ""
    test_node = TestNode(ros_domain, "test_" + request.node.name.split("[")[0][:40])
    yield test_node
    test_node.close()
