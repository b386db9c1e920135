"""Table 1 in SI, the matcher, unit conversion, JSON records and the written report."""

import json

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from compliant_arm_analysis.identification import identify_stiffness
from compliant_arm_analysis.paper_table1 import (
    PAPER_NOMINAL_STIFFNESS,
    TABLE1,
    from_paper_units,
    match_table1_experiment,
    to_paper_units,
)
from compliant_arm_analysis.report import (
    SegmentResult,
    entry_table,
    markdown_to_html,
    result_json,
    segment_json,
    write_report,
)
from compliant_arm_analysis.segments import Segment
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.stiffness import passive_stiffness
from compliant_arm_control.transmission import force_transmission_matrix


def test_table1_in_si():
    e1, e2, e3 = TABLE1
    assert e1.desired[0, 0] == pytest.approx(175.0)  # 1.75 N/cm
    assert e1.desired[2, 2] == pytest.approx(22.6)  # 2260 N cm/rad
    assert e2.desired[0, 2] == pytest.approx(22.2)  # N/rad does not change
    assert e2.desired[1, 1] == pytest.approx(1751.0)  # 17.51 N/cm = K_act
    assert e3.hardware[0, 0] == pytest.approx(493.8)
    assert e3.hardware[0, 1] == pytest.approx(-168.0)
    for e in TABLE1:
        np.testing.assert_array_equal(e.desired, e.desired.T)
        np.testing.assert_array_equal(e.hardware, e.hardware.T)


def test_unit_conversion_round_trip_and_units():
    k = np.arange(1.0, 10.0).reshape(3, 3)
    np.testing.assert_allclose(from_paper_units(to_paper_units(k)), k)
    np.testing.assert_allclose(to_paper_units(np.full((3, 3), 100.0)),
                               [[1.0, 1.0, 100.0], [1.0, 1.0, 100.0], [100.0, 100.0, 10000.0]])


def test_paper_nominal_table_matches_the_square_arm_where_it_is_consistent():
    """The motors-off stiffness of the reference geometry reproduces four of the paper's six entries."""
    config = ArmConfig.default()
    b = force_transmission_matrix(config.geometry, config.geometry.home_pose)
    k = passive_stiffness(b, config.limbs.spring_stiffness)
    for i, j in ((0, 0), (1, 1), (0, 1), (2, 2)):
        assert k[i, j] == pytest.approx(PAPER_NOMINAL_STIFFNESS[i, j], rel=2e-3)
    assert match_table1_experiment(k) is None


def test_matcher_tells_the_experiments_apart():
    e1, e2, e3 = TABLE1
    assert match_table1_experiment(e2.desired).number == 2
    assert match_table1_experiment(e3.desired * 1.005).number == 3
    flipped = e3.desired.copy()
    flipped[0, 1] = flipped[1, 0] = 0.0  # neither +1.75 nor -1.75 N/cm
    assert match_table1_experiment(flipped) is None
    assert match_table1_experiment(e1.desired.ravel().tolist()).number == 1
    assert match_table1_experiment(e1.desired * 1.05) is None
    assert match_table1_experiment(np.full((3, 3), np.nan)) is None
    with pytest.raises(ValueError, match="9 entries"):
        match_table1_experiment(np.zeros(4))


@pytest.fixture
def identified():
    """A segment with Table 1 experiment 3's K identified from synthetic motion."""
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 10.0, 0.002)
    x = np.column_stack([0.01 * np.sin(2.1 * t), 0.008 * np.sin(3.3 * t + 1), 0.03 * np.sin(4.4 * t + 2)])
    x += [0.254, 0.508, 0.0]
    k = TABLE1[2].desired * 1.02
    w = (x - x.mean(axis=0)) @ k.T + rng.normal(size=x.shape) * [0.2, 0.2, 0.01]
    ident = identify_stiffness(x, w, None)
    seg = Segment(2.0, 12.0, TABLE1[2].desired, mode="cartesian_stiffness", command_time=1.0)
    return SegmentResult(1, seg, ident, TABLE1[2].desired, "controller_status", TABLE1[2], None, x, w, None), k


def test_segment_json_carries_the_interface_keys_and_relative_error(identified):
    r, k = identified
    doc = segment_json(r)
    assert doc["t_start"] == 2.0 and doc["t_end"] == 12.0 and doc["samples"] == 5000
    np.testing.assert_allclose(doc["stiffness"], r.identification.symmetric.stiffness)
    np.testing.assert_allclose(doc["desired"], TABLE1[2].desired)
    assert doc["table1_experiment"] == 3
    # K is 2 % above the desired one on every entry: relative error K_des,ij / sqrt(K_ii K_jj) * 0.02
    scale = np.sqrt(np.outer(np.diag(TABLE1[2].desired), np.diag(TABLE1[2].desired)))
    np.testing.assert_allclose(doc["relative_error"], 0.02 * TABLE1[2].desired / scale, atol=2e-3)
    json.dumps(doc)  # plain JSON types only


def test_failed_segments_go_to_skipped(identified):
    r, _ = identified
    failed = SegmentResult(2, Segment(12.0, 13.0, None), None, None, None, None, "too little motion in θ")
    doc = result_json([r, failed], {"bag": "x.mcap"})
    assert len(doc["segments"]) == 1 and doc["bag"] == "x.mcap"
    assert doc["skipped"] == [{"t_start": 12.0, "t_end": 13.0, "samples": 0, "desired": None,
                               "reason": "too little motion in θ"}]


def test_entry_table_has_si_and_paper_units_side_by_side(identified):
    r, _ = identified
    fit = r.identification.symmetric
    text = entry_table(fit, r.desired, r.table1.hardware)
    row = next(line for line in text.splitlines() if line.startswith("| Kyy |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "1751" and cells[3] == "1741" and cells[4] == "N/m"
    assert cells[5] == "17.51" and cells[7] == "17.41" and cells[8] == "N/cm"
    assert cells[2].startswith(f"{fit.stiffness[1, 1]:.4g} ± ")
    assert cells[6].startswith(f"{fit.stiffness[1, 1] / 100:.4g} ± ")
    rel = (fit.stiffness[1, 1] - 1751.0) / 1751.0
    assert cells[9] == f"{100 * rel:+.1f} %"
    assert cells[10] == f"{100 * (1741.0 - 1751.0) / 1751.0:+.1f} %"


def test_write_report_files(identified, tmp_path):
    r, _ = identified
    paths = write_report(tmp_path / "out", [r])
    names = sorted(p.name for p in paths)
    assert names == ["identification.json", "report.html", "report.md", "segment_1_force_displacement.png",
                     "segment_1_snapshots.png", "segment_1_stiffness_ellipses.png"]
    png = tmp_path / "out" / "segment_1_force_displacement.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    md = (tmp_path / "out" / "report.md").read_text()
    assert "Table 1 experiment 3" in md and "![force versus displacement, segment 1]" in md
    assert "4.938" in md  # the 2002 hardware's Kxx in N/cm
    page = (tmp_path / "out" / "report.html").read_text()
    assert page.count("<table>") == 3 and "<img src=\"segment_1_force_displacement.png\"" in page
    assert "![stiffness ellipses, segment 1](segment_1_stiffness_ellipses.png)" in md
    assert "![snapshots, segment 1](segment_1_snapshots.png)" in md
    assert '<img src="segment_1_snapshots.png" alt="snapshots, segment 1"' in page
    for name in ("segment_1_snapshots.png", "segment_1_stiffness_ellipses.png"):
        assert (tmp_path / "out" / name).stat().st_size > 20_000


def test_markdown_subset_to_html():
    page = markdown_to_html("# T\n\n| a | b |\n|---|---|\n| 1 | <2> |\n\n- item\n\n![alt](p.png)\n", "t")
    assert "<h1>T</h1>" in page
    assert "<tr><th>a</th><th>b</th></tr><tr><td>1</td><td>&lt;2&gt;</td></tr>" in page
    assert "<ul><li>item</li></ul>" in page and '<img src="p.png" alt="alt"' in page


def test_workspace_map_plot(tmp_path):
    from compliant_arm_analysis.design_plots import default_grid, plot_workspace_map
    from compliant_arm_control.design import workspace_map

    config = ArmConfig.default()
    xs, ys = default_grid(config, half_width=0.1, points=41)
    assert xs[20] == pytest.approx(0.254) and ys[20] == pytest.approx(0.508)
    det, _, reachable = workspace_map(config, xs, ys, 0.0)
    b = force_transmission_matrix(config.geometry, config.geometry.home_pose)
    assert det[20, 20] == pytest.approx(np.linalg.det(b))  # the map's home cell is the home pose
    assert reachable[20, 20] and not reachable.all()
    png = plot_workspace_map(tmp_path / "map.png", config, 0.0, xs, ys)
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 20_000


def test_workspace_section_maps_the_recorded_motion_and_gives_det_b_at_its_mean_pose(identified, tmp_path):
    from compliant_arm_analysis.design_plots import angle_text, workspace_section
    from compliant_arm_control.transmission import condition_number

    r, _ = identified
    config = ArmConfig.default()
    png, text = workspace_section(tmp_path / "out", config, [r])
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 20_000
    mean = r.poses.mean(axis=0)
    b = force_transmission_matrix(config.geometry, mean)
    row = next(line for line in text.splitlines() if line.startswith("| 1 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == f"{np.linalg.det(b):.4g}" and cells[3] == f"{condition_number(b):.4g}"
    assert f"θ = {angle_text(mean[2])} (the recorded mean)" in text and "![det B and condition number map]" in text
    _, home_only = workspace_section(tmp_path / "sweep", config, [])
    assert "(home)" in home_only and "| segment |" not in home_only
