"""`identify` on bags written with the suite's bag writer from batch simulations of the controlled arm."""

import json

import matplotlib

matplotlib.use("Agg")

from pathlib import Path

import numpy as np
import pytest

from compliant_arm_analysis import ros2_schemas
from compliant_arm_analysis.bag_writer import Ros2BagWriter
from compliant_arm_analysis.identification import relative_error
from compliant_arm_analysis.identify import main
from compliant_arm_analysis.paper_table1 import TABLE1, to_paper_units
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.cdr import encode_message, parse_schema
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness_law import StiffnessLaw
from compliant_arm_sim import batch
from compliant_arm_sim.environment import EnvironmentSettings
from compliant_arm_sim.sensors import SensorSettings
from compliant_arm_sim.simulator import Simulator

MSGS_SOURCE = Path(__file__).resolve().parents[2] / "compliant_arm_msgs"
ORIGIN_NS = 1_700_000_000_000_000_000
CHANGE_AT, RAMP, DURATION = 8.0, 0.5, 16.0
NAMES = ["limb_1", "limb_2", "limb_3"]


class Encoder:
    """The suite's CDR encoder (cdr.encode_message) for one type, from the schema text the bag will carry."""

    def __init__(self, type_name: str):
        self.type_name = type_name
        self.text = ros2_schemas.message_definition(type_name, extra=[MSGS_SOURCE])
        self.defs = parse_schema(type_name, self.text)

    def encode(self, msg: dict) -> bytes:
        return encode_message(self.defs, self.type_name, msg)


def stamp(t: float) -> dict:
    ns = ORIGIN_NS + int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def stiffness_at(t: float, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    alpha = min(max((t - CHANGE_AT) / RAMP, 0.0), 1.0)
    return before + alpha * (after - before)


@pytest.fixture(scope="module")
def simulated():
    """Operator moves the arm; Table 1 experiment 1's K until 8 s, then experiment 3's, ramped over 0.5 s."""
    config = ArmConfig.default()
    law = StiffnessLaw(config)
    l_home = tuple(inverse_kinematics(config.geometry, config.geometry.home_pose))
    k1, k3 = TABLE1[0].desired, TABLE1[2].desired

    def controller(lengths, velocities, forces, t):
        return law.setpoints(lengths, stiffness_at(t, k1, k3), (0.0, 0.0, 0.0), l_home)[0]

    sim = Simulator(config, environment=EnvironmentSettings(mode="operator"),
                    sensors=SensorSettings(noise_length=2e-6, noise_deflection=2e-6, seed=4))
    return batch.run(sim, DURATION, controller), k1, k3


def write_bag(path: Path, res, *, status=None, events=None, limb_states=True, setpoints=True, velocity=True,
              mode="cartesian_stiffness") -> Path:
    """A bag of the batch result: limb_states at 1 kHz, controller_status at 50 Hz (status=(k1, k3)), ..."""
    joint = Encoder("sensor_msgs/msg/JointState")
    with Ros2BagWriter(path) as w:
        if limb_states:
            w.add_topic("/limb_states", joint.type_name, schema_text=joint.text)
        if setpoints:
            w.add_topic("/actuator_setpoints", joint.type_name, schema_text=joint.text)
        if status is not None:
            st = Encoder("compliant_arm_msgs/msg/ControllerStatus")
            w.add_topic("/controller_status", st.type_name, schema_text=st.text)
        if events is not None:
            ev = Encoder("rcl_interfaces/msg/ParameterEvent")
            w.add_topic("/parameter_events", ev.type_name, schema_text=ev.text)
            for t, k in events:
                msg = {"stamp": stamp(t), "node": "/stiffness_controller", "changed_parameters": [
                    {"name": "cartesian_stiffness", "value": {"type": 8, "double_array_value": k.ravel().tolist()}}]}
                w.write("/parameter_events", ev.encode(msg), ORIGIN_NS + int(t * 1e9))
        for i, t in enumerate(res.t):
            log = ORIGIN_NS + int(round(t * 1e9))
            header = {"stamp": stamp(t), "frame_id": ""}
            if limb_states:
                w.write("/limb_states", joint.encode({"header": header, "name": NAMES, "position": res.lengths[i],
                                                      "velocity": res.velocities[i] if velocity else [],
                                                      "effort": res.forces[i]}), log)
            if setpoints:
                w.write("/actuator_setpoints", joint.encode({"header": header, "name": NAMES,
                                                             "position": res.setpoints[i]}), log + 1000)
            if status is not None and i % 20 == 0:
                k1, k3 = status
                target = k1 if t < CHANGE_AT else k3
                w.write("/controller_status", st.encode({
                    "header": header, "mode": mode, "target_stiffness": target.ravel(),
                    "applied_stiffness": stiffness_at(t, k1, k3).ravel(), "joint_stiffness": np.zeros(9),
                    "actuator_setpoints": res.setpoints[i], "limb_lengths": res.lengths[i],
                    "limb_forces": res.forces[i], "stroke_saturated": [False] * 3, "speed_saturated": [False] * 3,
                    "fault": ""}), log + 2000)
    return path


@pytest.fixture(scope="module")
def status_bag(simulated, tmp_path_factory):
    res, k1, k3 = simulated
    return write_bag(tmp_path_factory.mktemp("bags") / "status.mcap", res, status=(k1, k3))


def run_json(capsys, *args) -> tuple[int, dict | None, str]:
    code = main([*map(str, args), "--json"])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code == 0 else None), captured.err


def test_json_has_one_segment_per_commanded_k_with_table1_values_recovered(status_bag, capsys):
    code, doc, err = run_json(capsys, status_bag)
    assert code == 0, err
    segs = doc["segments"]
    assert len(segs) == 2 and doc["skipped"] == []
    for seg in segs:
        assert {"t_start", "t_end", "samples", "stiffness", "stderr", "desired"} <= set(seg)
        assert np.shape(seg["stiffness"]) == (3, 3) and np.shape(seg["stderr"]) == (3, 3)
    first, second = segs
    assert first["t_start"] == pytest.approx(0.0, abs=1e-6)
    assert first["t_end"] == pytest.approx(CHANGE_AT - 0.02, abs=0.005)
    assert second["t_start"] == pytest.approx(CHANGE_AT + RAMP + 1.0, abs=0.025)  # ramp, then settle time
    assert second["t_end"] == pytest.approx(DURATION, abs=0.005)
    assert first["samples"] == pytest.approx(8000, abs=25)
    assert [s["table1_experiment"] for s in segs] == [1, 3]
    for seg, expected in zip(segs, (TABLE1[0], TABLE1[2]), strict=True):
        np.testing.assert_allclose(seg["desired"], expected.desired)
        np.testing.assert_allclose(seg["table1_hardware"], expected.hardware)
        k, se = np.array(seg["stiffness"]), np.array(seg["stderr"])
        assert np.all(se > 0)
        assert np.max(np.abs(relative_error(k, expected.desired))) < 0.02, k
        assert np.max(np.abs(np.array(seg["relative_error"]))) < 0.02
        np.testing.assert_allclose(k, k.T)
        assert np.shape(seg["stiffness_full"]) == (3, 3)


def test_out_writes_report_plots_and_json_with_the_numbers(status_bag, tmp_path, capsys):
    out = tmp_path / "report"
    code, doc, err = run_json(capsys, status_bag, "--out", out)
    assert code == 0, err
    names = {"report.md", "report.html", "identification.json", "segment_1_force_displacement.png",
             "segment_2_force_displacement.png"}
    assert names <= {p.name for p in out.iterdir()}
    for name in names:
        assert (out / name).stat().st_size > 500, name
    text = (out / "report.md").read_text()
    k3 = np.array(doc["segments"][1]["stiffness"])
    kp = to_paper_units(k3)
    assert f"{k3[1, 1]:.4g} ± " in text  # identified Kyy in N/m
    assert f"{kp[1, 1]:.4g} ± " in text  # and in N/cm beside it
    assert "| Kxx | 525 |" in text and "| 5.25 |" in text  # desired, SI and paper units
    assert "4.938" in text and "17.41" in text  # the 2002 hardware's experiment 3
    assert "N/cm" in text and "N·cm/rad" in text and "Table 1 experiment 3" in text
    assert "4.938" in (out / "report.html").read_text()
    assert json.loads((out / "identification.json").read_text())["segments"][1]["stiffness"] == doc["segments"][1]["stiffness"]
    assert (out / "segment_1_force_displacement.png").read_bytes()[:4] == b"\x89PNG"


def test_parameter_events_split_segments_when_there_is_no_status(simulated, tmp_path, capsys):
    res, k1, k3 = simulated
    bag = write_bag(tmp_path / "events.mcap", res, events=[(0.05, k1), (CHANGE_AT, k3)])
    code, doc, err = run_json(capsys, bag, "--settle-time", "1.5")
    assert code == 0, err
    segs = doc["segments"]
    # before the first event K is unknown: 0.05 s of data is skipped as too short
    assert [s["table1_experiment"] for s in segs] == [1, 3]
    assert segs[1]["t_start"] == pytest.approx(CHANGE_AT + 1.5, abs=1e-3)
    assert len(doc["skipped"]) == 1 and doc["skipped"][0]["desired"] is None
    assert np.max(np.abs(relative_error(np.array(segs[1]["stiffness"]), k3))) < 0.02


def test_a_bag_without_commanded_k_is_one_segment(simulated, tmp_path, capsys):
    """No status, no events and no limb velocities (the damping term then uses dX/dt from the poses)."""
    res, _, _ = simulated
    bag = write_bag(tmp_path / "plain.mcap", res, setpoints=False, velocity=False)
    code, doc, err = run_json(capsys, bag)
    assert code == 0, err
    assert len(doc["segments"]) == 1
    seg = doc["segments"][0]
    assert seg["desired"] is None and seg["table1_experiment"] is None
    assert seg["samples"] == len(res.t)
    assert (seg["t_start"], seg["t_end"]) == pytest.approx((0.0, DURATION))
    assert seg["damping"] is not None


def test_passive_mode_is_compared_with_the_motors_still_stiffness(tmp_path, capsys):
    """Motors still: K = B diag(K_act) B^T at the mean pose, the nominal table of Sec. 3.3."""
    config = ArmConfig.default()
    res = batch.run(Simulator(config, environment=EnvironmentSettings(mode="operator")), 6.0)
    zero = np.zeros((3, 3))
    bag = write_bag(tmp_path / "passive.mcap", res, status=(zero, zero), mode="passive")
    code, doc, err = run_json(capsys, bag)
    assert code == 0, err
    seg = doc["segments"][0]
    assert seg["desired_source"] == "passive" and seg["mode"] == "passive"
    desired = np.array(seg["desired"])
    assert desired[0, 0] == pytest.approx(875.5, rel=0.01) and desired[2, 2] == pytest.approx(282.4, rel=0.01)
    assert np.max(np.abs(np.array(seg["relative_error"]))) < 0.02


def test_a_bag_without_limb_states_exits_2_naming_the_topic(simulated, tmp_path, capsys):
    res, _, _ = simulated
    bag = write_bag(tmp_path / "nolimbs.mcap", res, limb_states=False)
    assert main([str(bag), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "limb_states" in captured.err and "/actuator_setpoints" in captured.err


def test_a_missing_file_exits_2(tmp_path, capsys):
    assert main([str(tmp_path / "nothing.mcap")]) == 2
    assert "no such bag file" in capsys.readouterr().err


def test_a_truncated_bag_keeps_what_is_readable(status_bag, tmp_path, capsys):
    data = status_bag.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.45)])
    code, doc, err = run_json(capsys, cut)
    assert code == 0, err
    assert "truncated" in err
    assert len(doc["segments"]) == 1 and doc["segments"][0]["table1_experiment"] == 1
    assert 4000 < doc["segments"][0]["samples"] < 8000


def test_no_motion_exits_2_naming_the_direction(tmp_path, capsys):
    config = ArmConfig.default()
    res = batch.run(Simulator(config, environment=EnvironmentSettings(mode="clamped")), 2.0)
    bag = write_bag(tmp_path / "still.mcap", res)
    assert main([str(bag)]) == 2
    err = capsys.readouterr().err
    assert "too little motion in x: " in err and "m rms, need 0.0002" in err and "θ:" in err


@pytest.fixture(scope="module")
def sweep_bag(tmp_path_factory):
    """End effector clamped; limb 1's setpoint is a 0.5-60 Hz logarithmic sweep (the paper's 24 Hz test)."""
    from scipy.signal import chirp

    config = ArmConfig.default()
    duration = 24.0

    def controller(lengths, velocities, forces, t):
        # 0.5 mm: 2 pi 60 Hz * 0.5 mm = 0.19 m/s stays below the 0.25 m/s speed limit
        return (0.0005 * chirp(t, 0.5, duration, 60.0, method="logarithmic"), 0.0, 0.0)

    res = batch.run(Simulator(config, environment=EnvironmentSettings(mode="clamped"),
                              sensors=SensorSettings(noise_deflection=2e-6, seed=2)), duration, controller)
    return write_bag(tmp_path_factory.mktemp("sweep") / "sweep.mcap", res)


def test_a_single_limb_sweep_is_detected_and_gives_the_24_hz_bandwidth(sweep_bag, tmp_path, capsys):
    out = tmp_path / "fr"
    code, doc, err = run_json(capsys, sweep_bag, "--out", out)
    assert code == 0, err
    assert "frequency-response sweep" in err
    fr = doc["frequency_response"]
    assert fr["limb"] == 1
    assert fr["phase_crossover_hz"] == pytest.approx(24.0, abs=1.0)
    assert fr["model"]["natural_frequency_hz"] == pytest.approx(24.02, abs=0.01)
    assert fr["stiffness"] is None  # the length is clamped
    for name in ("frequency_response_servo.png", "model_fig11_12.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG" and (out / name).stat().st_size > 10_000
    text = (out / "report.md").read_text()
    assert f"| −90° phase (the paper's 24 Hz) | {fr['phase_crossover_hz']:.2f} Hz | 24.02 Hz |" in text


def test_frequency_response_flag_names_the_limb(sweep_bag, capsys):
    code, doc, err = run_json(capsys, sweep_bag, "--frequency-response", "1")
    assert code == 0, err
    assert doc["segments"] == [] and doc["frequency_response"]["limb"] == 1
    assert main([str(sweep_bag), "--frequency-response", "2"]) == 2
    err = capsys.readouterr().err
    assert "limb 2 is not the swept limb, limb 1 is" in err and len(err.splitlines()) == 1, err


def test_help_documents_json_segments_and_frequency_response(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for phrase in ("--json", "--out DIR", "--frequency-response LIMB", "--settle-time", "controller_status",
                   "/parameter_events", "\"segments\"", "exit status"):
        assert phrase in text, phrase


def test_bad_options_exit_2(status_bag, capsys):
    assert main([str(status_bag), "--decimate", "0"]) == 2
    assert "argument --decimate: expected an integer >= 1, got '0'" in capsys.readouterr().err
    assert main([str(status_bag), "--frequency-response", "4"]) == 2


def test_sweep_times_put_each_setpoint_where_the_driver_applied_it():
    """Setpoint i answers sample i but arrives d_i steps late (transport); the sweep's time base must
    hold it from the sample after which it was received, whatever its own receive time says."""
    from compliant_arm_analysis.identify import Recording, sample_clock_times

    rng = np.random.default_rng(4)
    n = 400
    stamps = 5.0 + 1e-3 * np.arange(n)  # the sample clock
    state_log = stamps + rng.uniform(1e-4, 3e-4, n)  # received a little later, with jitter
    late = rng.choice([0, 0, 0, 1, 2], n)  # steps each answer misses
    setpoints_log = stamps + 1e-3 * late + rng.uniform(3.5e-4, 9e-4, n)  # after sample i + late_i, before the next
    values = np.column_stack([np.arange(n) * 1e-6, np.zeros(n), np.zeros(n)])
    order = np.argsort(setpoints_log, kind="stable")
    rec = Recording(t=state_log, lengths=np.zeros((n, 3)), rates=np.zeros((n, 3)), forces=np.zeros((n, 3)),
                    origin_ns=0, status=None, status_t=None, events=[], setpoints=values[order],
                    setpoints_t=setpoints_log[order], warnings=[], stamps=stamps)
    t, sp_t, sp = sample_clock_times(rec)
    np.testing.assert_array_equal(t, stamps)
    # the driver's truth: over step [t_k, t_k+1) it holds the newest arrival among answers i with i + late_i <= k
    arrived_by = (np.arange(n) + late)[order]
    first = int(arrived_by.min())
    in_effect = [values[order][np.flatnonzero(arrived_by <= k)[-1], 0] for k in range(first, n)]
    np.testing.assert_allclose(sp_t - stamps[first:], 1e-6, rtol=0, atol=1e-12)  # just after t_k
    # the last step's setpoint acts on no recorded sample (and may have arrived steps after it)
    np.testing.assert_array_equal(sp[:-1, 0], in_effect[:-1])
    assert np.sum(sp[:, 0] != values[first:, 0]) > 50  # the late answers really moved the staircase
