"""arm_markers' pictures and messages: geometry against the square arm's pivots computed here, ellipses against
numpy.linalg.eigh, force colours by the sign of eq 23, and the serialized MarkerArray decoded by rosbags."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import SQUARE_SIDE, ArmConfig
from compliant_arm_control.arm_drawing import (
    COMPRESSION_COLOUR,
    EXTENSION_COLOUR,
    SATURATED_COLOUR,
    ZERO_FORCE_COLOUR,
    ArmDrawer,
    default_force_range,
    force_colour,
    is_reachable,
    stiffness_ellipse,
    workspace_outline,
)
from compliant_arm_control.kinematics import inverse_kinematics

A = SQUARE_SIDE
CONFIG = ArmConfig.default()
DRAWER = ArmDrawer(CONFIG)


def square_arm_pivots(x: float, y: float, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """Ground and moving pivots of limbs 1..3 of the default square arm (config/arm.yaml) at pose X, written out here:
    G1 = G2 = (a, 0), G3 = (0, 0); P1 = c + R(θ)(a/2, 0), P2 = P3 = c + R(θ)(-a/2, 0)."""
    half = 0.5 * A * np.array([math.cos(theta), math.sin(theta)])
    p1, p2 = np.array([x, y]) + half, np.array([x, y]) - half
    return np.array([[A, 0.0], [A, 0.0], [0.0, 0.0]]), np.array([p1, p2, p2])


def limb_lengths(x: float, y: float, theta: float) -> list[float]:
    g, p = square_arm_pivots(x, y, theta)
    return [float(v) for v in np.linalg.norm(p - g, axis=1)]


poses = st.tuples(st.floats(-0.03, 0.03), st.floats(-0.03, 0.03), st.floats(-0.08, 0.08)).map(
    lambda d: (A / 2 + d[0], A + d[1], d[2]))
forces = st.lists(st.floats(-80.0, 80.0), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(poses, forces)
def test_limb_endpoints_are_the_forward_kinematics_of_the_limb_lengths(pose, f):
    lengths = limb_lengths(*pose)
    picture = DRAWER.picture(lengths, f)
    ground, moving = square_arm_pivots(*pose)
    for i, limb in enumerate(picture.limbs):
        assert np.max(np.abs(limb.ground - ground[i])) < 1e-6  # 1 µm
        assert np.max(np.abs(limb.moving - moving[i])) < 1e-6
        assert np.linalg.norm(limb.moving - limb.ground) == pytest.approx(lengths[i], abs=1e-9)
        np.testing.assert_allclose(limb.spring[-1], limb.moving, atol=1e-12)  # the spring ends at P_i
    assert picture.pose == pytest.approx(pose, abs=1e-9)


def test_spring_is_shorter_in_compression_and_stroke_ends_are_unloaded_limb_lengths():
    lengths = [float(v) for v in inverse_kinematics(CONFIG.geometry, CONFIG.geometry.home_pose)]
    k = CONFIG.limbs.spring_stiffness[0]
    loaded = DRAWER.picture(lengths, [10.0, 0.0, -10.0])
    scales = DRAWER.scales

    def drawn(limb):
        return float(np.linalg.norm(limb.spring[-1] - limb.spring[0]))

    # Sugar & Kumar 2002, eq 23: F > 0 compresses the spring by F / K_act
    assert loaded.limbs[0].deflection == pytest.approx(10.0 / k)
    assert drawn(loaded.limbs[0]) == pytest.approx(scales.spring_length - scales.deflection_scale * 10.0 / k)
    assert drawn(loaded.limbs[1]) == pytest.approx(scales.spring_length)
    assert drawn(loaded.limbs[2]) == pytest.approx(scales.spring_length + scales.deflection_scale * 10.0 / k)
    for i, limb in enumerate(loaded.limbs):
        reach = np.linalg.norm(limb.stroke_ends - limb.ground, axis=1)
        d = CONFIG.limbs.free_length[i]
        np.testing.assert_allclose(reach, [d + CONFIG.limbs.stroke_min, d + CONFIG.limbs.stroke_max], atol=1e-12)


def test_wrench_is_the_estimators_minus_b_f():
    from compliant_arm_control.transmission import force_transmission_matrix

    pose = (A / 2 + 0.004, A - 0.003, 0.02)
    f = [12.0, -7.0, 3.0]
    picture = DRAWER.picture(limb_lengths(*pose), f)
    b = force_transmission_matrix(CONFIG.geometry, pose)
    np.testing.assert_allclose(picture.wrench, -b @ f, atol=1e-9)  # Sugar & Kumar 2002, eq 41


def test_force_colours_follow_the_sign_of_eq_23():
    full = default_force_range(CONFIG)
    assert full == pytest.approx(1751.0 * 0.05)
    assert force_colour(0.0, full) == pytest.approx(ZERO_FORCE_COLOUR)
    assert force_colour(full, full) == pytest.approx(COMPRESSION_COLOUR)  # compression
    assert force_colour(-2 * full, full) == pytest.approx(EXTENSION_COLOUR)  # extension, clipped
    half = force_colour(0.5 * full, full)
    assert half == pytest.approx([0.5 * (z + e) for z, e in zip(ZERO_FORCE_COLOUR, COMPRESSION_COLOUR, strict=True)])
    assert force_colour(1.0, full, saturated=True) == SATURATED_COLOUR
    assert force_colour(math.nan, full) == pytest.approx(ZERO_FORCE_COLOUR)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-5000.0, 5000.0), min_size=9, max_size=9), st.floats(1e-6, 1e-3))
def test_ellipse_axes_are_the_eigen_decomposition_of_k_tt(values, scale):
    k = np.array(values).reshape(3, 3)
    ellipse = stiffness_ellipse(k, (0.2, 0.5), scale)
    block = 0.5 * (k[:2, :2] + k[:2, :2].T)
    lam, vec = np.linalg.eigh(block)
    np.testing.assert_allclose(ellipse.eigenvalues, lam, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ellipse.semi_axes, np.abs(lam) * scale, rtol=1e-12, atol=1e-15)
    # the outline is {K_tt u : |u| = 1} · scale about the centre: its farthest point is the largest |λ|
    radius = np.linalg.norm(ellipse.outline - [0.2, 0.5], axis=1)
    assert radius.max() == pytest.approx(np.abs(lam).max() * scale, rel=1e-2, abs=1e-12)
    for i in range(2):  # the outline passes through centre ± |λ_i| v_i
        tip = np.array([0.2, 0.5]) + abs(lam[i]) * scale * vec[:, i]
        gap = np.min(np.linalg.norm(ellipse.outline - tip, axis=1))
        tip2 = np.array([0.2, 0.5]) - abs(lam[i]) * scale * vec[:, i]
        gap = min(gap, np.min(np.linalg.norm(ellipse.outline - tip2, axis=1)))
        assert gap <= 0.07 * np.abs(lam).max() * scale + 1e-15
    assert ellipse.definite == bool(np.all(lam > 0))


def test_ellipse_of_the_passive_stiffness_reads_the_paper_table():
    """Sugar & Kumar 2002, sec 3.3: motors-off Kxx 875.5, Kxy -875.5, Kyy 4377.5 N/m at home."""
    k = np.array([[875.5, -875.5, 222.4], [-875.5, 4377.5, -222.4], [222.4, -222.4, 282.4]])
    ellipse = stiffness_ellipse(k, (0.0, 0.0), 1.0)
    lam = np.linalg.eigvalsh(k[:2, :2])
    np.testing.assert_allclose(ellipse.semi_axes, lam)
    with pytest.raises(ValueError, match="finite"):
        stiffness_ellipse(np.full(9, np.nan), (0, 0), 1.0)


def test_workspace_outline_lies_on_the_reachable_boundary():
    outline = workspace_outline(CONFIG, rays=24)
    home = CONFIG.geometry.home_pose
    assert np.allclose(outline[0], outline[-1])
    for point in outline[:-1]:
        direction = (point - home[:2]) / np.linalg.norm(point - home[:2])
        assert is_reachable(CONFIG, (*(point - 1e-4 * direction), 0.0))
        assert not is_reachable(CONFIG, (*(point + 1e-4 * direction), 0.0))


def test_reachability_is_the_workspace_maps():
    from compliant_arm_control.design import workspace_map

    xs, ys = np.linspace(0.1, 0.42, 33), np.linspace(0.42, 0.6, 19)
    for theta in (0.0, 0.05):
        _, _, reachable = workspace_map(CONFIG, xs, ys, theta)
        mine = np.array([[is_reachable(CONFIG, (x, y, theta)) for x in xs] for y in ys])
        np.testing.assert_array_equal(mine, reachable)
        assert 0 < reachable.sum() < reachable.size


# ------------------------------------------------------------------------------------- messages

def _markers(**kw):
    from std_msgs.msg import Header

    from compliant_arm_control.arm_markers import MarkerStyle, arm_markers

    pose = (A / 2 + 0.005, A - 0.002, 0.03)
    picture = DRAWER.picture(limb_lengths(*pose), [20.0, -30.0, 5.0])
    args = dict(force_range=87.55, saturated=(False, True, False), commanded=np.eye(3).ravel() * 1000.0,
                estimate=None, workspace=workspace_outline(CONFIG, rays=12), style=MarkerStyle())
    args.update(kw)
    return pose, arm_markers(Header(frame_id="arm_base"), picture, **args)


def test_markers_decode_with_rosbags_and_keep_their_geometry():
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore

    from compliant_arm_control.arm_markers import MARKER_IDS

    pose, msg = _markers()
    store = get_typestore(Stores.ROS2_JAZZY)
    decoded = store.deserialize_cdr(serialize_message(msg), "visualization_msgs/msg/MarkerArray")
    by_key = {(m.ns, m.id): m for m in decoded.markers}
    assert set(by_key) == {(ns, i) for ns, ids in MARKER_IDS.items() for i in ids}
    assert all(m.header.frame_id == "arm_base" for m in decoded.markers)
    ground, moving = square_arm_pivots(*pose)
    for i in range(3):
        limb = by_key[("limbs", i)]
        assert (limb.points[0].x, limb.points[0].y) == pytest.approx(tuple(ground[i]), abs=1e-6)
        spring = by_key[("springs", i)]
        assert (spring.points[-1].x, spring.points[-1].y) == pytest.approx(tuple(moving[i]), abs=1e-6)
    # limb 2 saturated: warning colour; limb 1 compressed (F > 0): reddish; markers are in the plane
    sat = by_key[("limbs", 1)].color
    assert (sat.r, sat.g, sat.b) == pytest.approx(SATURATED_COLOUR)
    assert by_key[("limbs", 0)].color.r > by_key[("limbs", 0)].color.b
    assert "SAT" in by_key[("limb_forces", 1)].text
    assert all(p.z == 0.0 for m in decoded.markers for p in m.points)
    # commanded K = 1000 I: a circle of radius 1000 · 3e-5 m about the reference point
    ring = np.array([(p.x, p.y) for p in by_key[("stiffness_commanded", 0)].points])
    np.testing.assert_allclose(np.linalg.norm(ring - pose[:2], axis=1), 0.03, rtol=1e-9)
    assert by_key[("stiffness_estimate", 0)].action == 2  # DELETE: no estimate yet


def test_markers_decode_with_mcap_ros2_and_deleteall_clears():
    from mcap_ros2.decoder import DecoderFactory
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header

    from compliant_arm_analysis.ros2_schemas import message_definition
    from compliant_arm_control.arm_markers import clear_markers

    schema = message_definition("visualization_msgs/msg/MarkerArray")
    decoder = _mcap_decoder(DecoderFactory(), schema)
    _, msg = _markers(estimate=[500.0, 0, 0, 0, -200.0, 0, 0, 0, 10.0])
    decoded = decoder(serialize_message(msg))
    texts = {m.ns: m.text for m in decoded.markers if m.type == 9}
    assert "indefinite" in texts["stiffness_estimate"]
    cleared = decoder(serialize_message(clear_markers(Header(frame_id="arm_base"))))
    assert [m.action for m in cleared.markers] == [3]


def _mcap_decoder(factory, schema_text: str):
    from mcap.records import Schema

    schema = Schema(id=1, name="visualization_msgs/msg/MarkerArray", encoding="ros2msg", data=schema_text.encode())
    return factory.decoder_for("cdr", schema)


hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e6, 1e6), st.just(0.0))


HOME_LENGTHS = [float(v) for v in inverse_kinematics(CONFIG.geometry, CONFIG.geometry.home_pose)]
near_home = st.lists(st.floats(-0.004, 0.004), min_size=3, max_size=3).map(
    lambda d: [h + e for h, e in zip(HOME_LENGTHS, d, strict=True)])


@settings(max_examples=300, deadline=None)
@given(st.one_of(near_home, st.lists(st.one_of(hostile, st.floats(0.45, 0.75)), min_size=3, max_size=3)),
       st.one_of(st.lists(st.floats(-50.0, 50.0), min_size=3, max_size=3), st.lists(hostile, min_size=3, max_size=3)),
       st.permutations(["limb_1", "limb_2", "limb_3"]))
def test_hostile_limb_states_are_refused_as_the_wrench_estimator_refuses_them_or_drawn_finite(l, f, names):
    from compliant_arm_control.pose_wrench import PoseWrenchEstimator
    from compliant_arm_control.safety import InvalidLimbState

    try:
        expected = PoseWrenchEstimator(CONFIG).from_limb_state(names, l, f)
    except InvalidLimbState:
        with pytest.raises(InvalidLimbState):
            DRAWER.picture_of_state(names, l, f)
        return
    picture = DRAWER.picture_of_state(names, l, f)
    assert picture.pose == expected[0] and picture.wrench == expected[1]
    arrays = [picture.link] + [a for limb in picture.limbs for a in (limb.spring, limb.stroke_ends)]
    assert all(np.all(np.isfinite(a)) for a in arrays)
    by_name = dict(zip(names, f, strict=True))
    assert [limb.force for limb in picture.limbs] == [by_name[n] for n in ("limb_1", "limb_2", "limb_3")]
