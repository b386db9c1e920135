"""The runner's scheduling: the 1 kHz loop real-time; a core where a caller asks for one."""
import os
import subprocess
import sys
import time

import pytest

import suite_processes
from suite_processes import Scheduling, scheduling_of, suite_scheduling

pytestmark = pytest.mark.integration  # starts processes


def _started_with(scheduling: Scheduling) -> str:
    child = subprocess.Popen(["sleep", "5"], preexec_fn=lambda: suite_processes._prepare_child(scheduling))
    try:
        return scheduling_of(child.pid)
    finally:
        child.kill()
        child.wait()


def test_the_loop_gets_a_real_time_priority():
    assert suite_scheduling("limb_driver") == suite_scheduling("stiffness_controller") == Scheduling(20)
    assert suite_scheduling("recorder") == Scheduling(realtime_priority=10)
    assert suite_scheduling("wrench_estimator") == suite_scheduling("stiffness_estimator") == Scheduling()


def test_a_child_is_pinned_only_with_its_real_time_priority():
    normal = _started_with(Scheduling(cpu=0))
    assert normal.startswith("nice ") and ", core" not in normal  # normal priority: left to the kernel
    pinned = _started_with(Scheduling(realtime_priority=20, cpu=0))
    if pinned.startswith("SCHED_FIFO"):  # permitted here (root or CAP_SYS_NICE)
        assert pinned == ("SCHED_FIFO 20, core 0" if os.cpu_count() > 1 else "SCHED_FIFO 20")
    else:
        assert pinned.startswith("nice ") and ", core" not in pinned  # not permitted: as ros2 run starts it


def test_pin_threads_moves_every_thread_of_a_process():
    # a Python child with a second thread, like a node's middleware threads
    child = subprocess.Popen([sys.executable, "-c", "import threading, time; "
                              "threading.Thread(target=time.sleep, args=(5,)).start(); time.sleep(5)"])
    try:
        assert suite_processes.wait_until(lambda: len(os.listdir(f"/proc/{child.pid}/task")) == 2, 5.0)
        suite_processes.pin_threads(child.pid, {0})
        threads = [int(t) for t in os.listdir(f"/proc/{child.pid}/task")]
        assert [os.sched_getaffinity(t) for t in threads] == [{0}, {0}]
    finally:
        child.kill()
        child.wait()


def test_cpu_ticks_of_one_core_are_a_part_of_all_cores():
    before_all, before_one = suite_processes.machine_cpu_ticks(), suite_processes.machine_cpu_ticks(0)
    time.sleep(0.05)
    after_all, after_one = suite_processes.machine_cpu_ticks(), suite_processes.machine_cpu_ticks(0)
    for (busy, steal, total), (busy1, steal1, total1) in ((before_all, before_one), (after_all, after_one)):
        assert 0 <= busy1 <= busy <= total and 0 <= steal1 <= steal <= total and 0 < total1 <= total
    assert after_one[2] >= before_one[2] and after_all[2] >= before_all[2]
