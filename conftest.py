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

    def parameter_clients(self, *names: str, timeout: float = 10.0) -> dict:
        """Name -> AsyncParameterClient of each node, its services found (asserted) within `timeout` s."""
        from rclpy.parameter_client import AsyncParameterClient

        clients = {name: AsyncParameterClient(self.node, name) for name in names}
        for name, client in clients.items():
            assert client.wait_for_services(timeout_sec=timeout), f"{name} offers no parameter services"
        return clients

    def set_parameter(self, client, name: str, value) -> None:
        """Set one parameter through `client`; asserted answered within 10 s and accepted."""
        from rclpy.parameter import Parameter

        future = client.set_parameters([Parameter(name, value=value)])
        assert self.wait_for(future.done, 10.0), f"no answer to setting {name}"
        result = future.result().results[0]
        assert result.successful, f"{name} refused: {result.reason}"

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


LIVE_ESTIMATE_NODES = ("limb_driver", "wrench_estimator", "stiffness_controller", "stiffness_estimator")


@pytest.fixture
def live_estimate_arm(launch):
    """The simulated arm with the live estimator, four processes with their parameter files, as the
    tests of the live estimate run it -> the SuiteProcesses. It measures the stiffness the loop
    achieves, so the 1 kHz loop runs real-time, one core each (suite_processes.measured_loop_scheduling):
    at normal priority a 2-core machine busy with these four nodes and the test delayed the answers
    enough to bias K by up to 16 %. Asserted, not assumed."""
    processes = [launch(name, param_files=suite_processes.node_config_files(name),
                        scheduling=suite_processes.measured_loop_scheduling(name))
                 for name in LIVE_ESTIMATE_NODES]
    suite_processes.assert_real_time([p for p in processes if p.name in ("limb_driver", "stiffness_controller")],
                                     "the live estimate of the stiffness the 1 kHz loop achieves")
    return processes
