"""Controller core, the two-stage update a stiffness_command stream uses: prevalidate() reaches the verdict,
request_update() of exactly those changes commits it without checking twice while nothing the verdict
depends on changed, and checks in full otherwise. Either way the state is the one-stage path's, bit for bit.
"""

import hypothesis.strategies as st
import pytest
from hypothesis import HealthCheck, given, settings

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters

CONFIG = ArmConfig.default()
PASSIVE = default_parameters(CONFIG)["cartesian_stiffness"]
IDENTITY = (0.0, 0.0, 0.0, 1.0)
HOME = CONFIG.geometry.home_pose


def feed(core, first: int, count: int) -> None:
    """`count` limb states 1 ms apart from sample `first` on, a little off home (setpoints depend on K)."""
    lengths = list(core._fk.lengths(0.256, 0.507, 0.01))
    for n in range(first, first + count):
        core.step(lengths, [0.0, 0.0, 0.0], n * 1_000_000, n * 1e-3)


def running_core(**params) -> StiffnessControllerCore:
    core = StiffnessControllerCore(CONFIG, params)
    feed(core, 0, 50)
    return core


def state(core, t: float = 1.0) -> str:
    """Everything a user can read back, exactly (repr keeps every bit of a float), and what the loop runs on."""
    return repr((core.params, core.snapshot(t), core._ramp.__dict__, core._home_lengths, core._joint_preload,
                 core._damping.D))


def _k(scale: float, coupling: float = 1.0) -> list[float]:
    """A K: the passive one scaled, its off-diagonal terms scaled again (kept symmetric); valid for scale <= 1."""
    return [scale * v * (1.0 if i in (0, 4, 8) else coupling) for i, v in enumerate(PASSIVE)]


def _counting_checks(core) -> list[int]:
    """Count the core's full checks of an update from now on."""
    calls = [0]
    check = core._check_update

    def counted(*args, **kwargs):
        calls[0] += 1
        return check(*args, **kwargs)

    core._check_update = counted
    return calls


valid_k = st.builds(_k, st.floats(0.05, 0.95), st.floats(0.0, 1.0))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(K=valid_k, preload=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
       mode=st.sampled_from(["cartesian_stiffness", "force"]))
def test_the_verdict_path_commits_the_state_of_the_full_path(K, preload, mode):
    changes = {"cartesian_stiffness": K, "preload_wrench": preload}
    full, staged = running_core(mode=mode), running_core(mode=mode)
    before = state(staged)
    expected = full.request_update(changes, 0.0)
    assert staged.prevalidate(changes) == expected
    assert state(staged) == before  # the verdict alone changes nothing a user reads
    calls = _counting_checks(staged)
    assert staged.request_update(changes, 0.0) == expected
    assert calls[0] == (0 if expected.successful else 1)  # an accepted verdict is reused, not checked twice
    assert state(staged) == state(full)
    feed(full, 50, 20)
    feed(staged, 50, 20)
    assert state(staged) == state(full)  # and the loop runs on identically


def test_a_refused_verdict_changes_nothing_and_is_not_kept():
    core = running_core()
    before = state(core)
    result = core.prevalidate({"cartesian_stiffness": _k(3.0)})
    assert not result.successful and "more than its spring" in result.reason
    assert state(core) == before
    calls = _counting_checks(core)
    assert core.request_update({"cartesian_stiffness": _k(3.0)}, 0.0) == result
    assert calls[0] == 1 and state(core) == before


STALE_BY = {
    "another update": lambda core: core.request_update({"stiffness_ramp_time": 0.3}, 0.0),
    "two cycles": lambda core: feed(core, 50, 2),
    "a streamed target_pose": lambda core: core.request_target_pose(
        "arm_base", (HOME[0] + 0.002, HOME[1], 0.0), IDENTITY, 10**12),
}


@pytest.mark.parametrize("event", sorted(STALE_BY))
def test_a_stale_verdict_falls_back_to_the_full_check(event):
    full, staged = running_core(), running_core()
    changes = {"cartesian_stiffness": _k(0.6, 0.5)}
    assert staged.prevalidate(changes).successful
    for core in (full, staged):
        STALE_BY[event](core)
    calls = _counting_checks(staged)
    assert staged.request_update(changes, 0.0) == full.request_update(changes, 0.0)
    assert calls[0] == 1
    assert state(staged) == state(full)


def test_one_cycle_between_the_verdict_and_its_commit_keeps_it():
    core = running_core()
    changes = {"cartesian_stiffness": _k(0.6, 0.5)}
    assert core.prevalidate(changes).successful
    feed(core, 50, 1)
    calls = _counting_checks(core)
    assert core.request_update(changes, 0.0).successful
    assert calls[0] == 0


def test_other_changes_than_the_verdicts_are_checked_in_full():
    core = running_core()
    assert core.prevalidate({"cartesian_stiffness": _k(0.6)}).successful
    calls = _counting_checks(core)
    assert core.request_update({"cartesian_stiffness": _k(0.6), "stiffness_ramp_time": 0.2}, 0.0).successful
    assert calls[0] == 1


def test_a_verdict_made_unsafe_by_a_later_update_is_refused_at_commit():
    """Accepted under a loose symmetry_tolerance; the tolerance tightened in between: the commit refuses."""
    core = running_core(symmetry_tolerance=0.01)
    K = _k(0.5)
    K[1] += 1.0  # K[0][1] != K[1][0] by 1 N/m
    assert core.prevalidate({"cartesian_stiffness": K}).successful
    assert core.request_update({"symmetry_tolerance": 1e-6}, 0.0).successful
    before = state(core)
    result = core.request_update({"cartesian_stiffness": K}, 0.0)
    assert not result.successful and "must be symmetric" in result.reason
    assert state(core) == before


def test_the_last_line_guard_still_holds_on_the_verdict_path():
    core = running_core()
    changes = {"cartesian_stiffness": _k(0.6)}
    assert core.prevalidate(changes).successful
    before = state(core)

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    core._commit = broken
    result = core.request_update(changes, 0.0)
    assert not result.successful and result.internal_error == "RuntimeError: boom"
    del core._commit
    assert state(core) == before


operation = st.one_of(
    st.tuples(st.just("command"), valid_k),  # a stream message: verdict, one other event, commit
    st.tuples(st.just("parameter"), st.sampled_from([
        {"stiffness_ramp_time": 0.2}, {"cartesian_stiffness": _k(0.4)}, {"cartesian_stiffness": _k(3.0)},
        {"symmetry_tolerance": 1e-4}])),
    st.tuples(st.just("pose"), st.floats(-0.004, 0.004)),
    st.tuples(st.just("cycles"), st.integers(0, 3)),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ops=st.lists(operation, min_size=1, max_size=8), between=st.lists(operation, min_size=8, max_size=8))
def test_interleaved_updates_and_stream_messages_end_in_the_full_paths_state(ops, between):
    """Each stream message's verdict, with one other event between it and its commit, gives the state the
    one-stage path gives for the same events in the same order."""
    cores = running_core(), running_core()  # full path, staged path
    cycle = [50, 50]
    stamp = [10**12, 10**12]

    def apply(i, op, staged_command):
        kind, value = op
        core = cores[i]
        if kind == "command":
            if staged_command:
                core.prevalidate({"cartesian_stiffness": value})
            return value
        if kind == "parameter":
            core.request_update(value, 0.0)
        elif kind == "pose":
            stamp[i] += 1
            core.request_target_pose("arm_base", (HOME[0] + value, HOME[1], 0.0), IDENTITY, stamp[i])
        else:
            feed(core, cycle[i], value)
            cycle[i] += value
        return None

    for op, other in zip(ops, between, strict=False):
        results = []
        for i in (0, 1):
            command = apply(i, op, staged_command=i == 1)
            if command is not None:
                apply(i, other, staged_command=False)
                results.append(cores[i].request_update({"cartesian_stiffness": command}, 0.0))
        assert results[:1] == results[1:]
        assert state(cores[1]) == state(cores[0])
