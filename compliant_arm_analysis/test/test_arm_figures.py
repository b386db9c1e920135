"""Report figures drawn with the markers' geometry: limb states recovered from a segment's poses and wrenches,
the snapshot instants, the stiffness ellipses' inputs, the workspace map's zoom panel and its labels."""
import struct

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from compliant_arm_analysis.arm_figures import (
    plot_arm_snapshots,
    plot_stiffness_ellipses,
    segment_limb_states,
    segment_stiffnesses,
    snapshot_indices,
)
from compliant_arm_analysis.design_plots import angle_text, plot_workspace_map
from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_analysis.report import SegmentResult, share_label
from compliant_arm_analysis.segments import Segment
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.pose_wrench import PoseWrenchEstimator

CONFIG = ArmConfig.default()


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.fixture
def segment():
    """A segment recorded as limb states: lengths and forces -> (pose, wrench) by the wrench estimator's core."""
    t = np.arange(0.0, 4.0, 0.002)
    home = CONFIG.geometry.home_pose
    poses = home + np.column_stack([0.004 * np.sin(2.0 * t), 0.003 * np.sin(3.1 * t + 1), 0.01 * np.sin(1.3 * t)])
    lengths = np.array([inverse_kinematics(CONFIG.geometry, x) for x in poses])
    forces = np.column_stack([2.0 * np.sin(2.0 * t), -1.5 * np.cos(3.1 * t), 0.7 * np.sin(5 * t)])
    core = PoseWrenchEstimator(CONFIG)
    est = [core.estimate(list(l_), list(f_)) for l_, f_ in zip(lengths, forces, strict=True)]
    x = np.array([p for p, _ in est])
    w = np.array([q for _, q in est])
    return SegmentResult(1, Segment(0.0, 4.0, TABLE1[0].desired), None, TABLE1[0].desired, "controller_status",
                         TABLE1[0], None, x, w, None), lengths, forces, t


def test_limb_states_are_recovered_exactly_from_poses_and_wrenches(segment):
    r, lengths, forces, _ = segment
    got_l, got_f = segment_limb_states(r, CONFIG)
    np.testing.assert_allclose(got_l, lengths, atol=1e-9)
    np.testing.assert_allclose(got_f, forces, atol=1e-9)
    r.lengths, r.forces = lengths + 1.0, forces  # recorded ones win when the result carries them
    np.testing.assert_array_equal(segment_limb_states(r, CONFIG)[0], lengths + 1.0)


def test_snapshots_are_spread_over_the_motion():
    # a figure-of-eight whose x and y extremes coincide in pairs: the picks must still be four distinct poses
    t = np.linspace(0.0, 10.0, 5001)
    poses = np.column_stack([0.005 * np.sin(2 * np.pi * 0.2 * t), 0.005 * np.sin(2 * np.pi * 0.4 * t + 1.0),
                             0.02 * np.sin(2 * np.pi * 0.2 * t)])
    picks = snapshot_indices(poses)
    assert len(picks) == 4 and list(picks) == sorted(set(picks))
    d = (poses - poses.mean(axis=0)) / poses.std(axis=0)
    assert np.linalg.norm(d, axis=1).argmax() in picks  # the farthest pose from the mean is one of them
    gaps = [np.linalg.norm(d[a] - d[b]) for i, a in enumerate(picks) for b in picks[i + 1:]]
    assert min(gaps) > 1.0  # RMS units: no two snapshots show the same pose
    assert len(snapshot_indices(np.zeros((0, 3)))) == 0
    assert list(snapshot_indices(np.zeros((5, 3)))) == [0]  # no motion: one snapshot


def test_snapshot_and_ellipse_figures_are_written(segment, tmp_path):
    r, lengths, forces, t = segment
    r.lengths, r.forces = lengths, forces
    png = plot_arm_snapshots(tmp_path / "snap.png", r, CONFIG, t)
    assert _png_size(png)[0] > 1200 and png.stat().st_size > 40_000
    assert list(segment_stiffnesses(r)) == ["desired", "2002 hardware"]  # not identified: nothing else to draw
    png = plot_stiffness_ellipses(tmp_path / "ellipses.png", r)
    assert png.stat().st_size > 20_000


def test_workspace_map_zooms_on_the_recorded_motion_and_prints_no_negative_zero(segment, tmp_path):
    r = segment[0]
    assert angle_text(-1e-7) == "0.0000 rad" and angle_text(-0.00031) == "-0.0003 rad"
    with_motion = plot_workspace_map(tmp_path / "a.png", CONFIG, -1e-7, poses=r.poses)
    without = plot_workspace_map(tmp_path / "b.png", CONFIG, 0.0)
    assert _png_size(with_motion)[0] > 1.3 * _png_size(without)[0]  # the third (zoom) panel


def test_force_plot_y_labels_say_what_is_subtracted():
    assert share_label(0, False) == "ΔFx − Kxy·Δy − Kxθ·Δθ [N]"
    assert share_label(2, True) == "ΔM − Kθx·Δx − Kθy·Δy − (D·Ẋ)θ [N·m]"
