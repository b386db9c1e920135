"""Seeded synthetic inputs of the identification fits, and the stored results they gave.

The results in identification_reference.json were computed once from these inputs by the fits as they
stood when the file was made (the formulation from one moments pass and one score pass, itself checked
to 1e-9 relative against the original three-fits, two-passes-each code); test_identification_reference.py
pins every later version of the fits to them. To remake the file (only when an intended change of the
results is reviewed, never to make a failing test pass):

    python compliant_arm_analysis/test/identification_cases.py

It writes identification_reference.json beside this file with the numpy version the inputs came from.
"""
from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).with_name("identification_reference.json")
FIELDS = ("stiffness", "stderr", "stderr_iid", "offset_wrench", "offset_stderr", "damping", "damping_stderr",
          "reference_pose", "residual_rms")
SCALARS = ("samples", "correlation_lag", "effective_samples")
K_TRUE = np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [30.0, 106.0, 113.0]])
D_TRUE = np.diag([9.0, 9.0, 0.4])


def autocorrelated(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(poses, wrenches, velocities) (n, 3): sines about the home pose, W = K dX + D dX/dt + a random walk
    plus white noise (residuals as autocorrelated as 1 kHz data's)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    x = np.column_stack([0.254 + 0.004 * np.sin(2.1 * t), 0.508 + 0.003 * np.sin(3.3 * t + 1),
                         0.02 * np.sin(1.3 * t + 2)])
    v = np.gradient(x, t, axis=0)
    noise = np.cumsum(rng.normal(size=(n, 3)), axis=0) * 1e-3 + rng.normal(size=(n, 3)) * [0.05, 0.05, 0.005]
    w = (x - x.mean(axis=0)) @ K_TRUE.T + v @ D_TRUE.T + noise
    return x, w, v


def from_limbs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(poses, wrenches, velocities) through the kinematics stage: limb lengths on the encoder grid and
    limb forces F = -B^-1 W of the default arm, mapped back by cartesian_samples (eq 1–5, eq 41, eq 44)."""
    from compliant_arm_analysis.batch_kinematics import inverse_kinematics_many, transmission_matrices
    from compliant_arm_analysis.identification import cartesian_samples
    from compliant_arm_control.arm_config import ArmConfig

    geometry = ArmConfig.default().geometry
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    amp, freq = np.array([0.005, 0.005, 0.02]), np.array([0.3, 0.5, 0.7])
    dx = amp * np.sin(2 * np.pi * freq * t[:, None])
    dxdt = amp * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t[:, None])
    poses = geometry.home_pose + dx
    wrench = dx @ K_TRUE.T + rng.normal(size=dx.shape) * [0.05, 0.05, 0.005]
    b = transmission_matrices(geometry, poses)
    forces = -np.linalg.solve(b, wrench[..., None])[..., 0]  # W = -B F (Sugar & Kumar 2002, eq 41)
    rates = np.einsum("nji,nj->ni", b, dxdt)  # dl/dt = B^T dX/dt
    lengths = np.round(inverse_kinematics_many(geometry, poses) / 5.08e-6) * 5.08e-6
    cart = cartesian_samples(geometry, lengths, forces, rates)
    assert cart.valid.all() and cart.velocities is not None
    return cart.poses, cart.wrenches, cart.velocities


# name -> (input maker, n, seed, damping): 300 000 samples are more than the 200 000 stored score batches
# (batches of 2 samples), 50 000 fewer (batches of one).
INPUTS = {
    "autocorrelated_300k": (autocorrelated, 300_000, 8, True),
    "autocorrelated_300k_no_damping": (autocorrelated, 300_000, 8, False),
    "autocorrelated_50k": (autocorrelated, 50_000, 9, True),
    "from_limbs_120k": (from_limbs, 120_000, 7, True),
}


def case_input(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    make, n, seed, damping = INPUTS[name]
    x, w, v = make(n, seed)
    return x, w, v if damping else None


def input_digest(x: np.ndarray, w: np.ndarray, v: np.ndarray | None) -> list[float]:
    """A few sums that tell a changed input (another numpy's random stream) from a changed fit."""
    parts = [x, w] + ([] if v is None else [v])
    return [float(np.sum(a)) for a in parts] + [float(np.sum(a * a)) for a in parts]


def fits_of(x: np.ndarray, w: np.ndarray, v: np.ndarray | None) -> Iterator[tuple[str, object]]:
    """The fits the reference pins: identify_stiffness's symmetric and full, fit_stiffness's full."""
    from compliant_arm_analysis import identification

    both = identification.identify_stiffness(x, w, v)
    yield "symmetric", both.symmetric
    yield "full", both.full
    yield "fit_stiffness_full", identification.fit_stiffness(x, w, v, symmetric=False)


def fit_record(fit: object) -> dict[str, object]:
    out: dict[str, object] = {}
    for name in FIELDS:
        value = getattr(fit, name)
        out[name] = None if value is None else np.asarray(value, float).tolist()
    for name in SCALARS:
        out[name] = getattr(fit, name)
    return out


def main() -> int:
    doc = {"numpy": np.__version__, "cases": {}}
    for name in INPUTS:
        x, w, v = case_input(name)
        doc["cases"][name] = {"input_digest": input_digest(x, w, v),
                              "fits": {kind: fit_record(fit) for kind, fit in fits_of(x, w, v)}}
    REFERENCE.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {REFERENCE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
