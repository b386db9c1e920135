"""The sample bags in bags/ (recorded from the running suite by bags/make_bags.py): the `identify`
executable reproduces Table 1 and the servo bandwidth on them, and rosbags opens them."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_analysis.paper_table1 import TABLE1

pytestmark = pytest.mark.integration  # starts processes

ROOT = Path(__file__).resolve().parents[2]
BAGS = ROOT / "bags"
TABLE1_BAGS = {e.number: BAGS / f"table1_experiment_{e.number}" for e in TABLE1}
SWEEP_BAG = BAGS / "sweep_limb_1_clamped"
ALL_BAGS = [*TABLE1_BAGS.values(), SWEEP_BAG]
TOLERANCE = 0.03
MAX_BAG_BYTES = 5_500_000


def identify(*args: str) -> dict:
    import suite_processes  # tools/ is on pytest's pythonpath

    result = subprocess.run([str(suite_processes.executable_path("identify")), *map(str, args), "--json"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@pytest.mark.parametrize("bag", ALL_BAGS, ids=lambda p: p.name)
def test_each_bag_is_a_small_rosbag2_directory(bag):
    files = sorted(p.name for p in bag.iterdir())
    assert files == ["metadata.yaml", f"{bag.name}_0.mcap"]
    assert sum(p.stat().st_size for p in bag.iterdir()) <= MAX_BAG_BYTES


@pytest.mark.parametrize("number", sorted(TABLE1_BAGS))
def test_identify_reproduces_the_desired_table1_stiffness_within_3_percent(number):
    doc = identify(TABLE1_BAGS[number])
    segments = [s for s in doc["segments"] if s["table1_experiment"] == number]
    assert len(segments) == 1 and not doc["skipped"], doc["skipped"]
    seg = segments[0]
    desired = TABLE1[number - 1].desired
    np.testing.assert_allclose(seg["desired"], desired, rtol=1e-12)  # the commanded K is in the bag
    assert seg["samples"] > 10_000
    d = np.sqrt(np.diag(desired))
    error = np.abs(np.array(seg["stiffness"]) - desired) / np.outer(d, d)
    assert error.max() <= TOLERANCE, f"worst entry {100 * error.max():.2f} %:\n{np.array(seg['stiffness'])}"


def test_the_sweep_bag_gives_the_24_hz_servo_bandwidth():
    doc = identify(SWEEP_BAG)
    fr = doc["frequency_response"]
    assert doc["segments"] == [] and fr["limb"] == 1
    assert fr["phase_crossover_hz"] == pytest.approx(24.0, abs=1.0)
    assert fr["model"]["natural_frequency_hz"] == pytest.approx(24.02, abs=0.01)


def test_the_report_of_a_table1_bag_has_the_paper_table_and_plots(tmp_path):
    out = tmp_path / "report"
    identify(TABLE1_BAGS[2], "--out", out)
    text = (out / "report.md").read_text()
    assert "Table 1 experiment 2" in text
    assert "| Kxx | 525 |" in text and "| 493.8 | N/m | 5.25 |" in text  # desired, 2002 hardware, N/cm
    for name in ("segment_1_force_displacement.png", "workspace_map.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG" and (out / name).stat().st_size > 20_000


@pytest.mark.parametrize("bag", ALL_BAGS, ids=lambda p: p.name)
def test_rosbags_opens_every_bag_and_agrees_with_our_reader(bag):
    from rosbags.highlevel import AnyReader

    ours = read_bag(bag)
    with AnyReader([bag]) as reader:
        counts = {c.topic: 0 for c in reader.connections}
        lengths = []
        for conn, _, raw in reader.messages():
            counts[conn.topic] += 1
            if conn.topic == "/limb_states":
                lengths.append(reader.deserialize(raw, conn.msgtype).position)
        types = {c.topic: c.msgtype for c in reader.connections}
    assert counts == {topic: len(data) for topic, data in ours.items()}
    assert types == {topic: data.type_name for topic, data in ours.items()}
    np.testing.assert_array_equal(np.array(lengths), ours["/limb_states"].position)


@pytest.mark.parametrize("bag", ALL_BAGS, ids=lambda p: p.name)
def test_every_bag_carries_todays_message_definitions(bag):
    """A bag recorded before a message gained a field cannot be replayed to today's nodes (its bytes are
    the old layout under the same type name): `make bags` must be rerun when an interface changes."""
    import yaml
    from mcap.reader import make_reader

    from compliant_arm_analysis import ros2_schemas

    with open(next(bag.glob("*.mcap")), "rb") as f:
        schemas = make_reader(f).get_summary().schemas.values()
    stale = [s.name for s in schemas if s.data.decode() != ros2_schemas.message_definition(s.name)]
    assert not stale, f"{bag.name}: recorded with older definitions of {stale}; rerun make bags"
    topics = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["topics_with_message_count"]
    hashes = {t["topic_metadata"]["type"]: t["topic_metadata"]["type_description_hash"] for t in topics}
    stale = [t for t, h in hashes.items() if ros2_schemas.type_hash(t) != h]
    assert not stale, f"{bag.name}: metadata.yaml's type hashes of {stale} are not today's; rerun make bags"
