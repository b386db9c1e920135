"""The `recorder` fixture shared by the recorder's integration tests: the executable as a process of its own."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def start_recorder(domain_id: int, log_path: Path, *args: str) -> subprocess.Popen:
    """`recorder ARGS` in its own process on the test's domain (stdout+stderr to log_path), run as the
    module from the source tree."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_STATIC_PEERS="", PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(PACKAGE_ROOT), os.environ.get("PYTHONPATH", "")]))
    env.pop("ROS_LOCALHOST_ONLY", None)
    with open(log_path, "wb") as log:
        return subprocess.Popen([sys.executable, "-m", "compliant_arm_analysis.recorder_node", *args],
                                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                start_new_session=True)


@pytest.fixture
def recorder(ros_domain, tmp_path):
    """recorder(*args) -> Popen, logging to tmp_path/recorder-K.log; any still running is killed at teardown."""
    procs = []

    def start(*args: str) -> subprocess.Popen:
        proc = start_recorder(ros_domain, tmp_path / f"recorder-{len(procs)}.log", *args)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
