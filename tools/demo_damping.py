"""`make demo`, experiment 4: Table 1 experiment 1's K with the Cartesian damping D off and on.

Live part (`run_experiment`): at K of experiment 1, D = diag(10, 10, 1) (N·s/m, N·s/m, N·m·s/rad) is set
through the parameter service (a refusal names the largest acceptable scale: that scale is used and
said); the operator moves the arm as in experiments 1-3; then, in free space, a 1 N step of
sim/external_wrench in x with D on, and the same step with D = 0. Experiment 1 itself is the D = 0
recording for identification. Offline part (`report`): identify's segments at K1 with D = 0 and with D,
their identified K and D, and the recorded step responses (sim/ee_pose, ground truth) on one figure.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_analysis.step_response import (
    plot_step_responses,
    step_metrics,
    step_response,
    value_at,
    wrench_steps,
)

D_DEMO = np.diag([10.0, 10.0, 1.0])  # within the passivity limit at experiment 1 (docs/damping.md)
STEP_FORCE = 1.0  # [N] along x
SETTLE = 1.5  # [s] before each step: the operator's or the last step's motion dies out, D's ramp is done
HOLD = 4.0  # [s] each step is held (D = 0 rings for about 4 s), then released
RELEASE = 2.5  # [s] after the release
_SCALE = re.compile(r"scale D by at most ([0-9.eE+-]+)")


def set_damping(demo, D: np.ndarray) -> tuple[np.ndarray, str]:
    """Set cartesian_damping = D, or 0.999 of the largest scale a refusal names; (D in force, note)."""
    ok, reason = demo.set_parameter("stiffness_controller", "cartesian_damping", [float(v) for v in D.ravel()])
    if ok:
        return D, "accepted"
    match = _SCALE.search(reason)
    if not match:
        raise RuntimeError(f"experiment 4: D = {D.ravel().tolist()} refused: {reason}")
    scale = 0.999 * float(match.group(1))
    ok, again = demo.set_parameter("stiffness_controller", "cartesian_damping", [float(v) for v in (scale * D).ravel()])
    if not ok:
        raise RuntimeError(f"experiment 4: D scaled by {scale:.3g} refused too: {again}")
    return scale * D, f"refused at full size ({reason}); using {scale:.3g} x D, the largest acceptable scale"


def _wrench_publisher(demo):
    from geometry_msgs.msg import WrenchStamped

    pub = demo.node.create_publisher(WrenchStamped, "sim/external_wrench", 10)

    def send(fx: float) -> None:
        msg = WrenchStamped()
        msg.header.frame_id = "arm_base"
        msg.header.stamp = demo.node.get_clock().now().to_msg()
        msg.wrench.force.x = float(fx)
        pub.publish(msg)

    demo.wait_for(lambda: pub.get_subscription_count() > 0, 5.0)
    return send


def _step(demo, send) -> None:
    """SETTLE s still, STEP_FORCE for HOLD s, released for RELEASE s."""
    demo.spin_for(SETTLE)
    send(STEP_FORCE)
    demo.spin_for(HOLD)
    send(0.0)
    demo.spin_for(RELEASE)


def run_experiment(demo, seconds: float, say) -> np.ndarray:
    """The live part; returns the D that was in force."""
    k1 = TABLE1[0].desired
    ok, reason = demo.set_parameter("stiffness_controller", "cartesian_stiffness", [float(v) for v in k1.ravel()])
    if not ok:
        raise RuntimeError(f"experiment 4: K of experiment 1 refused: {reason}")
    D, note = set_damping(demo, D_DEMO)
    say(f"experiment 4: K of experiment 1 with D = diag({', '.join(f'{v:.3g}' for v in np.diag(D))}) "
        f"(N·s/m, N·s/m, N·m·s/rad): {note}; operator moves the arm for {seconds:.0f} s")
    demo.spin_for(seconds)
    ok, reason = demo.set_parameter("limb_driver", "environment.mode", "free")
    if not ok:
        raise RuntimeError(f"limb_driver refused free mode: {reason}")
    send = _wrench_publisher(demo)
    say(f"  free space: {STEP_FORCE:g} N step in x on sim/external_wrench with D on, held {HOLD:g} s")
    _step(demo, send)
    ok, reason = demo.set_parameter("stiffness_controller", "cartesian_damping", [0.0] * 9)
    if not ok:
        raise RuntimeError(f"experiment 4: D = 0 refused: {reason}")
    say("  the same step with D = 0")
    _step(demo, send)
    return D


# ------------------------------------------------------------------------------------------ offline
def _is_zero(d) -> bool:
    return d is None or not np.any(np.asarray(d, float))


def segments_at_k1(segments: list[dict]) -> tuple[dict | None, dict | None]:
    """The longest segment at experiment 1's K with no commanded D, and the longest with D."""
    k1 = TABLE1[0].desired
    at_k1 = [s for s in segments if s.get("desired") is not None and np.allclose(s["desired"], k1, rtol=1e-9)]
    undamped = [s for s in at_k1 if _is_zero(s.get("desired_damping"))]
    damped = [s for s in at_k1 if not _is_zero(s.get("desired_damping"))]

    def longest(c):
        return max(c, key=lambda s: s["samples"], default=None)

    return longest(undamped), longest(damped)


def _rows(m) -> list[str]:
    return ["      " + "  ".join(f"{v:9.2f}" for v in row) for row in np.asarray(m, float)]


def print_identified(segments: list[dict]) -> None:
    undamped, damped = segments_at_k1(segments)
    print("\nExperiment 4: K of experiment 1, damping off and on (identified; D in N·s/m, N·s/rad; N·s, N·m·s/rad)")
    for title, seg in (("D = 0 (experiment 1's recording)", undamped), ("D on", damped)):
        print(f"  {title}:")
        if seg is None:
            print("    no segment of the bag carries it")
            continue
        desired_d = np.zeros((3, 3)) if seg.get("desired_damping") is None else np.asarray(seg["desired_damping"])
        for name, m in (("identified K [SI]", seg["stiffness"]), ("desired D", desired_d),
                        ("identified D", seg["damping"]), ("stderr of D", seg.get("damping_stderr"))):
            if m is not None:
                print(f"    {name}:")
                print("\n".join(_rows(m)))
    if undamped is not None and damped is not None:
        added = np.asarray(damped["damping"]) - np.asarray(undamped["damping"])
        print("  identified D(on) - D(0), diagonal: " + ", ".join(f"{v:.2f}" for v in np.diag(added))
              + "  (commanded: " + ", ".join(f"{v:.3g}" for v in np.diag(damped["desired_damping"])) + ")")


def step_curves(bag: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Label -> (time since step, displacement (n, 3)) of each recorded up-step in x, labelled by its D.

    Timed by the header stamps (each sender's clock, one machine): a receive time can lag by a busy
    recorder's scheduling (up to 0.1 s seen under load), a stamp is when the step was sent."""
    data = read_bag(bag, ["sim/ee_pose", "sim/external_wrench", "controller_status"])
    pose, wrench, status = data["sim/ee_pose"], data["sim/external_wrench"], data["controller_status"]
    origin = float(min(pose.stamp[0], wrench.stamp[0], status.stamp[0]))

    def seconds(d):
        return np.asarray(d.stamp, float) - origin

    poses = np.column_stack([pose.position[:, 0], pose.position[:, 1], pose.yaw])
    forces = np.column_stack([wrench.force[:, 0], wrench.force[:, 1], wrench.torque[:, 2]])
    curves = {}
    for step in wrench_steps(seconds(wrench), forces, 0):
        if not step.after > step.before:
            continue
        D = value_at(seconds(status), status["target_damping"], step.time)
        label = "D = 0" if _is_zero(D) else "D = diag(" + ", ".join(f"{v:.3g}" for v in np.diag(np.reshape(D, (3, 3)))) + ")"
        curves[label] = step_response(seconds(pose), poses, step.time, HOLD - 0.05)
    return curves


def report_steps(bag: Path, out: Path) -> Path | None:
    """Print each step's overshoot and draw them on one figure in `out`; the figure's path."""
    curves = step_curves(bag)
    if not curves:
        print("  no wrench step in the bag")
        return None
    lines = []
    for label, (t, d) in curves.items():
        m = step_metrics(t, d[:, 0])
        lines.append(f"{label}: final {1e3 * m.final:.2f} mm, peak {1e3 * m.peak:.2f} mm at {1e3 * m.peak_time:.0f} ms, "
                     f"overshoot {100 * m.overshoot:.0f} %")
    print(f"  {STEP_FORCE:g} N step in x (free space), sim/ee_pose:\n" + "\n".join(f"    {line}" for line in lines))
    k = TABLE1[0].desired
    figure = plot_step_responses(out / "damping_step_response.png", curves, 0,
                                 f"{STEP_FORCE:g} N step in x at Table 1 exp 1's K (Kxx {k[0, 0]:.0f} N/m)")
    add_to_report(out, "\n".join([
        "## Experiment 4: damping off and on, step response", "",
        f"A {STEP_FORCE:g} N step of sim/external_wrench in x, free space, at Table 1 experiment 1's K; "
        "displacement of the end effector (sim/ee_pose, ground truth) after the step:", "",
        *(f"- {line}" for line in lines), "", f"![step responses with D off and on]({figure.name})", ""]))
    return figure


def add_to_report(out: Path, section: str) -> None:
    """Append a Markdown section to identify's report.md and its rendering to report.html (when present)."""
    from compliant_arm_analysis.report import markdown_to_html

    md, page = out / "report.md", out / "report.html"
    if md.exists():
        md.write_text(md.read_text(encoding="utf-8") + "\n" + section, encoding="utf-8")
    if page.exists():
        body = markdown_to_html(section, "").split("<body>\n", 1)[1].rsplit("\n</body>", 1)[0]
        text = page.read_text(encoding="utf-8")
        page.write_text(text.replace("</body>", body + "\n</body>"), encoding="utf-8")
