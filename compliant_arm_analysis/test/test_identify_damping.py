"""`identify` reports the commanded damping D beside the identified one, from controller_status in a bag.

A batch simulation at Table 1 experiment 1's K (operator moving the arm) with the impedance law in the
loop: D = 0 until CHANGE_AT, then D = diag(10, 10, 1). The bag's controller_status carries
target_stiffness (constant) and target_damping (the change); identify must cut two segments there,
report each segment's desired D, the identified D with standard errors, and the difference D.
"""

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from compliant_arm_analysis import ros2_schemas
from compliant_arm_analysis.bag_writer import Ros2BagWriter
from compliant_arm_analysis.identify import main
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.cdr import encode_message, parse_schema
from compliant_arm_control.impedance import ImpedanceLaw
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_sim import batch
from compliant_arm_sim.environment import EnvironmentSettings
from compliant_arm_sim.sensors import SensorSettings
from compliant_arm_sim.simulator import Simulator

MSGS_SOURCE = Path(__file__).resolve().parents[2] / "compliant_arm_msgs"
ORIGIN_NS = 1_700_000_000_000_000_000
CHANGE_AT, DURATION = 7.0, 14.0
CONFIG = ArmConfig.default()
K_EXP1 = np.diag([175.0, 350.0, 22.6])
D_ON = np.diag([10.0, 10.0, 1.0])
NAMES = ["limb_1", "limb_2", "limb_3"]


class Encoder:
    """cdr.encode_message for one type, from the schema text the bag carries (optionally edited)."""

    def __init__(self, type_name: str, drop_field: str | None = None):
        self.type_name = type_name
        self.text = ros2_schemas.message_definition(type_name, extra=[MSGS_SOURCE])
        if drop_field:  # a bag of the message as it was before the field existed
            self.text = "\n".join(line for line in self.text.splitlines() if not line.endswith(f" {drop_field}"))
        self.defs = parse_schema(type_name, self.text)

    def encode(self, msg: dict) -> bytes:
        return encode_message(self.defs, self.type_name, msg)


def _stamp(t: float) -> dict:
    ns = ORIGIN_NS + int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


@pytest.fixture(scope="module")
def simulated():
    law = ImpedanceLaw(CONFIG)
    l_home = tuple(inverse_kinematics(CONFIG.geometry, CONFIG.geometry.home_pose))
    last = [math.nan]

    def controller(lengths, velocities, forces, t):
        if t >= CHANGE_AT and not np.any(law.D):
            law.set_damping(D_ON)
        dt, last[0] = t - last[0], t
        return law.setpoints(lengths, K_EXP1, (0.0, 0.0, 0.0), l_home, dt)[0]

    sim = Simulator(CONFIG, environment=EnvironmentSettings(mode="operator"),
                    sensors=SensorSettings(noise_length=2e-6, noise_deflection=2e-6, seed=4))
    return batch.run(sim, DURATION, controller)


def write_bag(path: Path, res, drop_field: str | None = None) -> Path:
    joint = Encoder("sensor_msgs/msg/JointState")
    status = Encoder("compliant_arm_msgs/msg/ControllerStatus", drop_field)
    with Ros2BagWriter(path) as w:
        w.add_topic("/limb_states", joint.type_name, schema_text=joint.text)
        w.add_topic("/controller_status", status.type_name, schema_text=status.text)
        for i, t in enumerate(res.t):
            log = ORIGIN_NS + int(round(t * 1e9))
            header = {"stamp": _stamp(t), "frame_id": ""}
            w.write("/limb_states", joint.encode({"header": header, "name": NAMES, "position": res.lengths[i],
                                                  "velocity": res.velocities[i], "effort": res.forces[i]}), log)
            if i % 20 == 0:
                msg = {"header": header, "mode": "cartesian_stiffness", "target_stiffness": K_EXP1.ravel(),
                       "applied_stiffness": K_EXP1.ravel(), "stroke_saturated": [False] * 3,
                       "speed_saturated": [False] * 3, "fault": ""}
                if drop_field is None:
                    msg["target_damping"] = (D_ON if t >= CHANGE_AT else np.zeros((3, 3))).ravel()
                w.write("/controller_status", status.encode(msg), log + 2000)
    return path


@pytest.fixture(scope="module")
def identified(simulated, tmp_path_factory):
    """The bag and a folder for the report."""
    folder = tmp_path_factory.mktemp("damping")
    return write_bag(folder / "damping.mcap", simulated), folder


def _run(capsys, *args):
    code = main([*map(str, args)])
    out = capsys.readouterr()
    assert code == 0, out.err
    return out.out


def test_a_change_of_the_commanded_damping_starts_a_segment_and_each_reports_its_desired_d(identified, capsys):
    bag, _ = identified
    doc = json.loads(_run(capsys, bag, "--json"))
    first, second = doc["segments"]
    assert first["t_end"] == pytest.approx(CHANGE_AT - 0.02, abs=0.005)
    assert second["t_start"] == pytest.approx(CHANGE_AT + 1.0, abs=0.025)  # the settle time after the change
    assert first["desired"] == second["desired"] == K_EXP1.tolist()
    np.testing.assert_array_equal(first["desired_damping"], np.zeros((3, 3)))
    np.testing.assert_array_equal(second["desired_damping"], D_ON)
    for seg in (first, second):
        assert np.shape(seg["damping"]) == (3, 3) and np.shape(seg["damping_stderr"]) == (3, 3)
        assert np.all(np.asarray(seg["damping_stderr"]) > 0.0)
    added = np.asarray(second["damping"]) - np.asarray(first["damping"])
    np.testing.assert_allclose(np.diag(added), np.diag(D_ON), rtol=0.15)  # the 15 % per entry


def test_report_and_text_summary_give_the_damping_table(identified, capsys):
    bag, folder = identified
    text = _run(capsys, bag, "--out", folder / "report")
    assert "desired D [N·s/m" in text and "identified D ± stderr" in text
    assert text.count("desired D: not recorded") == 0
    report = (folder / "report" / "report.md").read_text(encoding="utf-8")
    assert report.count("| entry | desired | identified ± stderr | identified − desired | SI unit |") == 2
    dxx = [line for line in report.splitlines() if line.startswith("| Dxx |")]
    assert [line.split("|")[2].strip() for line in dxx] == ["0", "10"]
    assert "| Dθθ | 1 |" in report and "N·m·s/rad" in report
    saved = json.loads((folder / "report" / "identification.json").read_text(encoding="utf-8"))
    assert saved["segments"][1]["desired_damping"] == D_ON.tolist()


def test_a_bag_from_before_target_damping_has_one_segment_and_no_desired_d(simulated, tmp_path, capsys):
    bag = write_bag(tmp_path / "old.mcap", simulated, drop_field="target_damping")
    doc = json.loads(_run(capsys, bag, "--json"))
    assert len(doc["segments"]) == 1
    assert doc["segments"][0]["desired_damping"] is None and np.shape(doc["segments"][0]["damping"]) == (3, 3)
    assert "desired D: not recorded" in _run(capsys, bag)
