"""stiffness_estimator's batch path (LimbStateBatch.samples + SampleWindow.add_many) gives the very floats,
the same refusals and the same drop counts as its one-sample-at-a-time path (JointStateDecoder,
PoseWrenchEstimator.from_limb_state, SampleWindow.add), on any mix of good, hostile and malformed
limb_states, for the square arm and for a geometry with another closed-form plan."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig, ArmGeometry
from compliant_arm_control.joint_state_cdr import JointStateDecoder, encode_joint_state
from compliant_arm_control.kinematics import ForwardKinematics
from compliant_arm_control.limb_state_batch import LimbStateBatch
from compliant_arm_control.online_estimator import SampleWindow
from compliant_arm_control.pose_wrench import PoseWrenchEstimator
from compliant_arm_control.ros.drops import InputDrops

SQUARE = ArmConfig.default()


def _with_geometry(geometry: ArmGeometry) -> ArmConfig:
    """The default limbs on another geometry, free lengths set so the home pose is mid-stroke."""
    limbs = SQUARE.limbs
    home_lengths = np.array(ForwardKinematics(geometry).lengths(*geometry.home_pose))
    free = home_lengths - 0.5 * (limbs.stroke_min + limbs.stroke_max)
    return dataclasses.replace(SQUARE, geometry=geometry, limbs=dataclasses.replace(limbs, free_length=free))


# the shared pivot on limbs 2 and 3 instead of 1 and 2, a tilted base: another plan of the closed form
OTHER = _with_geometry(ArmGeometry(
    ground_pivots=np.array([[0.0, 0.0], [0.6, 0.1], [0.3, -0.05]]),
    moving_pivots=np.array([[0.2, 0.0], [-0.2, 0.0], [-0.2, 0.0]]), home_pose=np.array([0.3, 0.5, 0.1])))
# no shared moving pivot: Newton, which the batch path leaves to the general one
NEWTON = _with_geometry(ArmGeometry(
    ground_pivots=np.array([[0.0, 0.0], [0.508, 0.0], [0.254, 0.6]]),
    moving_pivots=np.array([[-0.1, 0.0], [0.1, 0.0], [0.0, 0.1]]), home_pose=np.array([0.254, 0.3, 0.0])))
NAMES = ("limb_1", "limb_2", "limb_3")
BASE_NS = 1_797_000_000_000_000_000

hostile = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.3, 1e300, 5.0])
offset = st.floats(-0.06, 0.06)
force = st.floats(-400.0, 400.0)


@st.composite
def limb_state(draw, config: ArmConfig) -> bytes:
    """A limb state near the home pose, now and then hostile, renamed, reframed, resized or garbage."""
    home = config.geometry.home_pose
    pose = (home[0] + draw(offset), home[1] + draw(offset), home[2] + 3 * draw(offset))
    lengths = list(ForwardKinematics(config.geometry).lengths(*pose))
    forces = [draw(force) for _ in range(3)]
    kind = draw(st.sampled_from(["good"] * 8 + ["hostile", "names", "frame", "short", "garbage", "four"]))
    names = NAMES
    if kind == "hostile":
        values = lengths + forces
        values[draw(st.integers(0, 5))] = draw(hostile)
        lengths, forces = values[:3], values[3:]
    elif kind == "names":
        names = draw(st.sampled_from([("limb_2", "limb_1", "limb_3"), ("limb_1", "limb_2", "limb_x")]))
    stamp = BASE_NS + draw(st.integers(-10**9, 10**9))
    frame = "elsewhere" if kind == "frame" else ""
    if kind == "four":
        return encode_joint_state(stamp, frame, names + ("limb_4",), lengths + [0.5], [0.0] * 4, forces + [0.0])
    data = encode_joint_state(stamp, frame, names, lengths, [0.0] * 3, forces)
    if kind == "short":
        return data[:draw(st.integers(0, len(data) - 1))]
    if kind == "garbage":
        return draw(st.binary(min_size=len(data), max_size=len(data)))
    return data


def one_at_a_time(config: ArmConfig, batches: list[list[bytes]]) -> tuple[SampleWindow, InputDrops]:
    """The node's former path: each raw sample decoded, checked, solved and added on its own."""
    estimator, decode, drops, window = PoseWrenchEstimator(config), JointStateDecoder(), InputDrops(), SampleWindow(64)
    for batch in batches:
        for data in batch:
            accepted = drops.accept(data, decode, lambda s: estimator.from_limb_state(s.name, s.position, s.effort))
            if accepted is not None:
                sample, (pose, wrench) = accepted
                window.add(sample.stamp_ns * 1e-9, pose, wrench)
    return window, drops


def in_batches(config: ArmConfig, batches: list[list[bytes]]) -> tuple[SampleWindow, InputDrops]:
    """The node's path now: each take in columns, the samples it does not take one at a time."""
    estimator, decode, drops, window = PoseWrenchEstimator(config), JointStateDecoder(), InputDrops(), SampleWindow(64)
    columns = LimbStateBatch(config)

    def general(data):
        accepted = drops.accept(data, decode, lambda s: estimator.from_limb_state(s.name, s.position, s.effort))
        if accepted is None:
            return None
        sample, (pose, wrench) = accepted
        return sample.stamp_ns * 1e-9, pose, wrench

    for batch in batches:
        window.add_many(*columns.samples(batch, general))
    return window, drops


def assert_same(a: tuple[SampleWindow, InputDrops], b: tuple[SampleWindow, InputDrops]) -> None:
    (wa, da), (wb, db) = a, b
    assert len(wa) == len(wb)
    assert wa._next == wb._next
    for name in ("_t", "_x", "_w"):
        assert np.array_equal(getattr(wa, name), getattr(wb, name), equal_nan=True), name
    assert da.counts == db.counts
    assert da.last == db.last


@pytest.mark.parametrize("config", [SQUARE, OTHER, NEWTON], ids=["square", "other_plan", "newton"])
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_batches_give_the_floats_and_refusals_of_one_sample_at_a_time(config, data):
    batches = data.draw(st.lists(st.lists(limb_state(config), max_size=40), max_size=5))
    assert_same(in_batches(config, batches), one_at_a_time(config, batches))


def test_a_clean_batch_takes_the_fast_path_for_every_sample():
    fk = ForwardKinematics(SQUARE.geometry)
    home = SQUARE.geometry.home_pose
    batch = [encode_joint_state(BASE_NS + k * 1_000_000, "", NAMES,
                                fk.lengths(home[0] + 1e-4 * k, home[1], home[2]), [0.0] * 3, [1.0, -2.0, 0.5])
             for k in range(100)]
    t, X, W = LimbStateBatch(SQUARE).samples(batch, lambda data: pytest.fail("the general path was used"))
    assert len(t) == 100
    assert_same(in_batches(SQUARE, [batch]), one_at_a_time(SQUARE, [batch]))


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(0, 150), max_size=6), st.integers(2, 40))
def test_add_many_leaves_the_ring_as_adding_one_by_one(sizes, capacity):
    one, many = SampleWindow(capacity), SampleWindow(capacity)
    k = 0
    for n in sizes:
        t = np.arange(k, k + n) * 1e-3
        X, W = np.random.default_rng(n).normal(size=(2, n, 3))
        for r in range(n):
            one.add(float(t[r]), X[r], W[r])
        many.add_many(t, X, W)
        k += n
        assert len(one) == len(many) and one._next == many._next
        assert np.array_equal(one._t, many._t, equal_nan=True)
        assert np.array_equal(one._x, many._x) and np.array_equal(one._w, many._w)


@pytest.mark.parametrize("config", [SQUARE, OTHER], ids=["square", "other_plan"])
def test_thousands_of_poses_to_the_last_bit(config):
    """Rounding differences are rare (numpy's hypot differs from math's in about 1 call of 200): many
    samples, each compared with PoseWrenchEstimator's floats."""
    fk, home = ForwardKinematics(config.geometry), config.geometry.home_pose
    estimator, rng = PoseWrenchEstimator(config), np.random.default_rng(7)
    batch, expected = [], []
    for k in range(5000):
        lengths = list(fk.lengths(*(home + rng.uniform(-0.06, 0.06, 3) * [1.0, 1.0, 3.0])))
        forces = list(rng.uniform(-50.0, 50.0, 3))
        batch.append(encode_joint_state(BASE_NS + k, "", NAMES, lengths, [0.0] * 3, forces))
        try:
            expected.append(estimator.from_limb_state(NAMES, lengths, forces))
        except ValueError:
            pass
    t, X, W = LimbStateBatch(config).samples(batch, lambda data: None)
    assert len(t) == len(expected) > 1000
    assert np.array_equal(X, [pose for pose, _ in expected])
    assert np.array_equal(W, [wrench for _, wrench in expected])
