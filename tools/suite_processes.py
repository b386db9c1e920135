"""Start and stop the suite's executables as processes (the stand-in for `ros2 launch`).

Used by the demo, the soak, `make bags` and the integration tests; start_layout() starts the suite in
the composed or the separate layout of compliant_arm_control.suite_layout. Each process gets the workspace environment,
loopback-only discovery, the caller's ROS_DOMAIN_ID, and a parameter file per node; it is stopped
with SIGINT first (as Ctrl-C in `ros2 launch` does), then SIGTERM, then SIGKILL.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
INSTALL = ROOT / "install"
SHARED_ARM_PARAMS = ROOT / "compliant_arm_control" / "config" / "arm.yaml"

# executable -> package (the README's table of executables).
PACKAGE_OF = {
    "limb_driver": "compliant_arm_sim",
    "wrench_estimator": "compliant_arm_control",
    "stiffness_controller": "compliant_arm_control",
    "stiffness_estimator": "compliant_arm_control",
    "arm_markers": "compliant_arm_control",
    "param": "compliant_arm_control",
    "topic": "compliant_arm_control",
    "node": "compliant_arm_control",
    "arm_container": "compliant_arm_control",
    "recorder": "compliant_arm_analysis",
    "identify": "compliant_arm_analysis",
    "stack_stiffness": "compliant_arm_analysis",
    "player": "compliant_arm_analysis",
}


_SHARED_ARM_KEY = ("compliant_arm_control", "arm.yaml")


def _config_file(package: str, file_name: str) -> Path:
    """A parameter file of the source tree (what the installed share/PACKAGE/config holds)."""
    return ROOT / package / "config" / file_name


def node_config_files(executable: str, layout: Callable[[], Sequence] | None = None) -> list[Path]:
    """The parameter files of `executable` in the suite's layout (`layout()`: suite_layout's
    simulated_arm_nodes unless given) after the shared arm.yaml, which ProcessGroup.start adds itself."""
    if layout is None:
        from compliant_arm_control.suite_layout import simulated_arm_nodes as layout
    spec = next(s for s in layout() if s.executable == executable)
    return [_config_file(package, name) for package, name in spec.config_files if (package, name) != _SHARED_ARM_KEY]


def executable_path(name: str) -> Path:
    """Installed console script of executable `name` (where `ros2 run` looks)."""
    try:
        package = PACKAGE_OF[name]
    except KeyError:
        raise ValueError(f"unknown executable {name!r}; known: {', '.join(sorted(PACKAGE_OF))}") from None
    path = INSTALL / package / "lib" / package / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: build the workspace first (make setup)")
    return path


def ros_environment(domain_id: int, base: dict[str, str] | None = None,
                    defaults: Sequence[tuple[str, str]] = ()) -> dict[str, str]:
    """Environment for a suite process: loopback-only DDS in its own domain, and the process's own
    `defaults` (suite_layout's ProcessSpec.environment) where `base` does not set them already."""
    env = dict(os.environ if base is None else base)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_STATIC_PEERS="",
        PYTHONUNBUFFERED="1",
    )
    env.pop("ROS_LOCALHOST_ONLY", None)
    for name, value in defaults:
        env.setdefault(name, value)
    return env


def udp_loopback_profile() -> Path:
    """The optional Fast DDS profile suite_layout.UDP_LOOPBACK_PROFILE (user data over UDP loopback)."""
    from compliant_arm_control.suite_layout import UDP_LOOPBACK_PROFILE

    return _config_file(*UDP_LOOPBACK_PROFILE)


def observer_environment(executable: str, transport: str) -> tuple[tuple[str, str], ...]:
    """What `executable` gets for the observers' `transport` (suite_layout.observer_environment, with
    this tree's UDP-loopback profile)."""
    from compliant_arm_control.suite_layout import observer_environment as layout_observer_environment

    return layout_observer_environment(executable, transport, str(udp_loopback_profile()))


def write_params_file(node_name: str, params: dict, directory: Path) -> Path:
    """A ROS parameter file giving `params` to node `node_name`."""
    path = directory / f"{node_name}_overrides.yaml"
    path.write_text(yaml.safe_dump({node_name: {"ros__parameters": params}}, sort_keys=False))
    return path


@dataclass
class SuiteProcess:
    """One running executable with its captured output."""

    name: str
    popen: subprocess.Popen
    log_path: Path
    command: list[str] = field(default_factory=list)

    def output(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def alive(self) -> bool:
        return self.popen.poll() is None


# Six Python processes at 1 kHz ask about 1.9 of 2 cores, so the order in which they get the CPU decides
# what keeps time. As on a robot computer: the 1 kHz loop (limb_driver, stiffness_controller) at a
# real-time priority, then the recorder (which must not drop), both where the machine permits
# SCHED_FIFO (root or CAP_SYS_NICE; else normal scheduling, and scheduling_of() says so); the
# estimators, whose queues can wait, share what is left with everything else at normal priority (a
# positive nice would starve them behind the caller's own node). Whole processes, DDS threads included:
# a real-time executor waiting on a mutex of a normal-priority DDS thread would wait for that thread.
# Priorities below the kernel's threaded interrupts (50).
REALTIME_PRIORITY = {"limb_driver": 20, "stiffness_controller": 20, "arm_container": 20, "recorder": 10}


@dataclass(frozen=True)
class Scheduling:
    """SCHED_FIFO at `realtime_priority` where permitted (0: normal scheduling), on core `cpu` if given."""

    realtime_priority: int = 0
    cpu: int | None = None


def suite_scheduling(executable: str) -> Scheduling:
    """How the suite's runner starts `executable` by default (demo, soak, sample bags)."""
    return Scheduling(realtime_priority=REALTIME_PRIORITY.get(executable, 0))


# Where measuring tests put the 1 kHz loop: a core each, where the machine has two.
LOOP_CORES = {"limb_driver": 0, "stiffness_controller": 1, "arm_container": 0}


def measured_loop_scheduling(executable: str) -> Scheduling:
    """For a test that measures what the loop achieves: the runner's real-time priority, limb_driver
    and stiffness_controller on a core each (the kernel stops real-time tasks that pass 95 % of a core
    for the rest of the second: two of them on one core can)."""
    core = LOOP_CORES.get(executable) if (os.cpu_count() or 1) > 1 else None
    return Scheduling(realtime_priority=suite_scheduling(executable).realtime_priority, cpu=core)


def real_time_permitted() -> bool:
    """SCHED_FIFO can be had here: CAP_SYS_NICE in the effective set (root has it) or an rtprio limit."""
    import resource

    status = Path("/proc/self/status").read_text().splitlines()
    effective = int(next((line.split()[1] for line in status if line.startswith("CapEff:")), "0"), 16)
    cap_sys_nice = 23
    return bool(effective >> cap_sys_nice & 1) or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] > 0


def real_time_environment(pairs: Sequence[tuple[str, str]], scheduling: Scheduling) -> tuple[tuple[str, str], ...]:
    """`pairs` (a ProcessSpec's real_time_environment) for a process started with `scheduling`: all of
    them when it gets its real-time priority here, none at normal scheduling."""
    return tuple(pairs) if scheduling.realtime_priority and real_time_permitted() else ()


def assert_real_time(processes, why: str) -> None:
    """Each of `processes` (SuiteProcess) runs at SCHED_FIFO, as a test that measures the loop needs;
    else fail saying which did not and `why` it matters (a machine-dependent condition is asserted)."""
    for process in processes:
        got = scheduling_of(process.popen.pid)
        assert got.startswith("SCHED_FIFO"), (
            f"{process.name} runs at {got}: {why} needs it at SCHED_FIFO, which needs root or CAP_SYS_NICE")


def scheduling_of(pid: int) -> str:
    """'SCHED_FIFO 20, core 0' or 'nice 0' of a process's main thread (where its executor runs)."""
    try:
        if os.sched_getscheduler(pid) == os.SCHED_FIFO:
            how = f"SCHED_FIFO {os.sched_getparam(pid).sched_priority}"
        else:
            how = f"nice {os.getpriority(os.PRIO_PROCESS, pid)}"
        cores = os.sched_getaffinity(pid)
        return how + (f", core {', '.join(map(str, sorted(cores)))}" if len(cores) < (os.cpu_count() or 1) else "")
    except OSError as exc:
        return f"unknown ({exc.strerror})"


def fastdds_threads(pid: int) -> list[str]:
    """Names of Fast DDS's threads in process `pid` (/proc/PID/task/*/comm): dds.asyn.* senders,
    dds.shm.PORT / dds.udp.PORT listeners of the ports it receives on, dds.shm.wdog, dds.ev.*."""
    names = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            names.append(Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip())
        except OSError:
            pass  # the thread ended meanwhile
    return sorted(name for name in names if name.startswith("dds."))


def shared_memory_listeners(pid: int) -> list[str]:
    """The dds.shm.PORT listener threads of process `pid`: one per shared-memory port it receives on
    (none for a process on the UDP-loopback profile; the watchdog dds.shm.wdog is not one)."""
    return [name for name in fastdds_threads(pid) if name.startswith("dds.shm.") and name != "dds.shm.wdog"]


def machine_cpu_ticks(core: int | None = None) -> tuple[int, int, int]:
    """(busy, steal, total) clock ticks so far of all cores, or of `core` (/proc/stat; idle and iowait
    are not busy; steal is time the hypervisor gave this VM's core to someone else)."""
    label = "cpu" if core is None else f"cpu{core}"
    line = next(line for line in Path("/proc/stat").read_text().splitlines() if line.split()[0] == label)
    # user nice system idle iowait irq softirq steal (guest time is already counted in user and nice)
    values = [int(v) for v in line.split()[1:9]]
    idle, steal = values[3] + values[4], values[7] if len(values) > 7 else 0
    return sum(values) - idle - steal, steal, sum(values)


def pin_threads(pid: int, cores: set[int]) -> None:
    """Keep every thread of process `pid` (and the threads they start later) on `cores`.

    os.sched_setaffinity(pid) moves only the thread with that id; an rclpy process runs its
    middleware in threads it started long before."""
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            os.sched_setaffinity(int(tid), cores)
        except ProcessLookupError:
            pass  # the thread ended meanwhile


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the starting process dies, so a killed test run leaves no node behind."""
    try:
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    except (OSError, AttributeError):
        pass  # not Linux: the group's stop_all() at exit still applies


def _prepare_child(scheduling: Scheduling) -> None:
    """In the child, before exec: die with the parent, then take its scheduling (the core only with the
    real-time priority: a normal-priority process is better left to the kernel's load balancing)."""
    _die_with_parent()
    if scheduling.realtime_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(scheduling.realtime_priority))
        except OSError:
            return  # not permitted here: normal scheduling (scheduling_of() reports it)
        if scheduling.cpu is not None:
            try:
                os.sched_setaffinity(0, {scheduling.cpu})
            except OSError:
                pass  # no such core: any core (scheduling_of() reports it)


class ProcessGroup:
    """Processes started together and stopped together."""

    def __init__(self, domain_id: int, log_dir: Path | None = None, observer_transport: str | None = None):
        """`observer_transport`: how the observers (suite_layout.OBSERVERS) receive, "shm" or "udp"
        (suite_layout.DEFAULT_OBSERVER_TRANSPORT unless given)."""
        from compliant_arm_control.suite_layout import DEFAULT_OBSERVER_TRANSPORT

        self.domain_id = domain_id
        self.observer_transport = observer_transport or DEFAULT_OBSERVER_TRANSPORT
        observer_environment("recorder", self.observer_transport)  # a bad value fails here, not at a start
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix="compliant_arm_logs_"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.processes: list[SuiteProcess] = []

    def start(
        self,
        executable: str,
        *args: str,
        name: str | None = None,
        params: dict | None = None,
        param_files: list[Path] | None = None,
        shared_arm_params: bool = True,
        ros_args: bool = True,
        scheduling: Scheduling | None = None,
        environment: Sequence[tuple[str, str]] = (),
    ) -> SuiteProcess:
        """Start `executable` with the shared arm parameter file, extra files and overrides, scheduled
        as suite_scheduling() says unless `scheduling` is given, with `environment` (and an observer's
        for the group's observer transport) as ros_environment's defaults."""
        if scheduling is None:
            scheduling = suite_scheduling(executable)
        environment = (*environment, *observer_environment(executable, self.observer_transport))
        node_name = name or executable
        command = [str(executable_path(executable)), *args]
        if ros_args:
            files = ([SHARED_ARM_PARAMS] if shared_arm_params else []) + list(param_files or [])
            if params:
                files.append(write_params_file(node_name, params, self.log_dir))
            command += ["--ros-args", "-r", f"__node:={node_name}"]
            for f in files:
                command += ["--params-file", str(f)]
        return self.start_command(node_name, command, scheduling, environment)

    def start_command(self, name: str, command: list[str], scheduling: Scheduling | None = None,
                      environment: Sequence[tuple[str, str]] = ()) -> SuiteProcess:
        """Start any `command` as a process of the group (environment, log, scheduling as start())."""
        scheduling = scheduling or Scheduling()
        log_path = self.log_dir / f"{name}-{len(self.processes)}.log"
        with open(log_path, "wb") as log:
            popen = subprocess.Popen(
                command,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=ros_environment(self.domain_id, defaults=environment),
                start_new_session=True,
                preexec_fn=lambda: _prepare_child(scheduling),
            )
        proc = SuiteProcess(name, popen, log_path, command)
        self.processes.append(proc)
        return proc

    def start_container(
        self,
        nodes: list[str],
        params: dict[str, dict] | None = None,
        param_files: list[Path] | None = None,
        name: str = "arm_container",
        scheduling: Scheduling | None = None,
        ros_args: list[str] | None = None,
        environment: Sequence[tuple[str, str]] | None = None,
    ) -> SuiteProcess:
        """Start `nodes` in one arm_container: the shared arm file, then each node's own file (as
        param_files, keyed by node name), then `params` as {node: {parameter: value}} overrides; with
        `environment` as ros_environment's defaults, else the control process's
        (suite_layout.CONTROL_PROCESS_ENVIRONMENT: asynchronous publication) if it runs real-time."""
        if environment is None:
            from compliant_arm_control.suite_layout import CONTROL_PROCESS_ENVIRONMENT

            environment = real_time_environment(CONTROL_PROCESS_ENVIRONMENT,
                                                scheduling or suite_scheduling("arm_container"))
        files = [SHARED_ARM_PARAMS, *(param_files or [])]
        for node, values in (params or {}).items():
            files.append(write_params_file(node, values, self.log_dir))
        command = [*nodes, "--ros-args", *(ros_args or [])]
        for f in files:
            command += ["--params-file", str(f)]
        return self.start("arm_container", *command, name=name, ros_args=False, scheduling=scheduling,
                          environment=environment)

    def start_layout(self, specs, compose: bool, params: dict[str, dict] | None = None) -> list[SuiteProcess]:
        """Start suite_layout NodeSpecs as separate processes or (compose) as suite_layout.processes()
        groups them, each with its parameter files and the overrides `params` has for its nodes."""
        from compliant_arm_control.suite_layout import processes

        return [self.start_process(proc, params) for proc in processes(specs, compose)]

    def start_process(self, proc, params: dict[str, dict] | None = None,
                      scheduling: Scheduling | None = None) -> SuiteProcess:
        """Start one suite_layout ProcessSpec (a node or a container of nodes) with its parameter files
        and the overrides `params` ({node: {parameter: value}}) has for its nodes."""
        files = [_config_file(pkg, f) for pkg, f in proc.config_files if (pkg, f) != _SHARED_ARM_KEY]
        mine = {n: v for n, v in (params or {}).items() if n in proc.nodes}
        scheduling = scheduling or suite_scheduling(proc.executable)
        environment = real_time_environment(proc.real_time_environment, scheduling)
        if proc.executable == "arm_container":
            return self.start_container(list(proc.nodes), mine, files, scheduling=scheduling,
                                        environment=environment)
        return self.start(proc.executable, *proc.arguments, name=proc.name, param_files=files,
                          params=mine.get(proc.name), scheduling=scheduling, environment=environment)

    def stop(self, proc: SuiteProcess, timeout: float = 5.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL; returns the exit code."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if proc.popen.poll() is not None:
                break
            try:
                proc.popen.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                proc.popen.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        return proc.popen.wait()

    def stop_all(self) -> None:
        for proc in reversed(self.processes):
            self.stop(proc)

    def report(self) -> str:
        """Every process's command, exit state and the tail of its output (for failure messages)."""
        parts = []
        for p in self.processes:
            state = "running" if p.alive() else f"exit {p.popen.returncode}"
            tail = "\n".join(p.output().splitlines()[-30:])
            parts.append(f"--- {p.name} ({state}): {' '.join(p.command)}\n{tail}")
        return "\n".join(parts)


_SIGTERM_BIT = 1 << (signal.SIGTERM - 1)


def stop_handlers_installed(pid: int) -> bool:
    """True once process `pid` catches SIGTERM (Python by default does not) or ignores it (the suite's
    executables do while the interpreter finalises): a suite executable's first statement has run, and
    from then on SIGINT/SIGTERM stop it cleanly. Before, the interpreter is still starting and a signal
    kills it or raises in its start-up imports. True if it is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return True
    masks = {line.split(":")[0]: int(line.split()[1], 16) for line in status.splitlines()
             if line.startswith(("SigCgt:", "SigIgn:"))}
    return bool((masks.get("SigCgt", 0) | masks.get("SigIgn", 0)) & _SIGTERM_BIT)


def wait_until(predicate, timeout: float, interval: float = 0.02) -> bool:
    """Poll `predicate` until it is true or `timeout` seconds have passed."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


def run_script(label: str, body: Callable[[], int]) -> int:
    """Exit code of a script that runs the suite: SIGTERM stops it like Ctrl-C (its ProcessGroup's
    `finally` stops every process), Ctrl-C gives 130, a RuntimeError is printed and gives 1."""
    def interrupt(_signum, _frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    try:
        return body()
    except KeyboardInterrupt:
        print("\ninterrupted: every process was stopped", file=sys.stderr)
        return 130
    except RuntimeError as exc:
        print(f"{label} failed: {exc}", file=sys.stderr)
        return 1
