"""Forward and inverse kinematics and B(X) of the planar 3-limb arm for many samples at once (numpy).

The offline twin of compliant_arm_control.kinematics.ForwardKinematics, which is written with plain
floats for the 1 kHz control loop: a few microseconds per sample, a quarter of a minute for an hour
of limb_states (3.6 M samples), where this takes well under a second (benchmarks/bench_identify.py).
Same conventions and the same assembly branch: the closed form (two circle intersections, eq 1–5)
on the home pose's branch when two limbs share a moving pivot; otherwise Newton on the inverse
kinematics from the home pose, vectorised, with the scalar solver continuing from the previous sample
wherever that fails or jumps to another assembly (so the result is the scalar solver's, sample by
sample).
"""

from __future__ import annotations

import numpy as np

from compliant_arm_control.arm_config import ArmGeometry
from compliant_arm_control.kinematics import TRIANGLE_TOLERANCE, ForwardKinematics, KinematicsError

# Consecutive samples (1 kHz) move far less than this [m, rad]; a bigger step between Newton-from-home
# solutions means another assembly was found, and the sample is solved again by continuation.
CONTINUITY = 0.05


def inverse_kinematics_many(geometry: ArmGeometry, poses: np.ndarray) -> np.ndarray:
    """Limb lengths (N, 3) [m] at poses (N, 3): l_i = |c + R(theta) p_i - G_i|."""
    # Sugar & Kumar 2002, eq 3–5 inverted
    x = np.asarray(poses, float)
    c, s = np.cos(x[:, 2:3]), np.sin(x[:, 2:3])
    body, ground = geometry.moving_pivots, geometry.ground_pivots
    dx = x[:, 0:1] + c * body[:, 0] - s * body[:, 1] - ground[:, 0]
    dy = x[:, 1:2] + s * body[:, 0] + c * body[:, 1] - ground[:, 1]
    return np.hypot(dx, dy)


def limb_directions(geometry: ArmGeometry, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The columns of B(X) as three (N, 3) arrays, limb i in column i: u_x, u_y and (p_i - c) x u_i."""
    # Sugar & Kumar 2002, eq 6 (eq 35–40 for the built arm)
    x = np.asarray(poses, float)
    c, s = np.cos(x[:, 2:3]), np.sin(x[:, 2:3])
    body = geometry.moving_pivots
    arm_x = c * body[:, 0] - s * body[:, 1]  # (N, 3) moving pivot minus reference point
    arm_y = s * body[:, 0] + c * body[:, 1]
    dx = x[:, 0:1] + arm_x - geometry.ground_pivots[:, 0]
    dy = x[:, 1:2] + arm_y - geometry.ground_pivots[:, 1]
    length = np.hypot(dx, dy)
    ux, uy = dx / length, dy / length
    return ux, uy, arm_x * uy - arm_y * ux


def transmission_matrices(geometry: ArmGeometry, poses: np.ndarray) -> np.ndarray:
    """B(X) for many poses (N, 3, 3), column i = [u_i; (p_i - c) x u_i]; batched force_transmission_matrix."""
    # Sugar & Kumar 2002, eq 6 (eq 35–40 for the built arm)
    return np.stack(limb_directions(geometry, poses), axis=1)


def _intersect(ax, ay, ra, bx, by, rb, side):
    """Points at distance ra from A and rb from B on `side` (+1/-1) of A->B, and where they exist."""
    # Sugar & Kumar 2002, eq 1–4 (inside angles by the law of cosines, any quadrant)
    dx, dy = bx - ax, by - ay
    d = np.hypot(dx, dy)
    ok = (ra + rb >= d - TRIANGLE_TOLERANCE) & (np.abs(ra - rb) <= d + TRIANGLE_TOLERANCE) & (d > 0)
    d = np.where(d > 0, d, 1.0)
    ex, ey = dx / d, dy / d
    t = (ra * ra - rb * rb + d * d) / (2.0 * d)
    h = side * np.sqrt(np.maximum(ra * ra - t * t, 0.0))
    return ax + t * ex - h * ey, ay + t * ey + h * ex, ok


class BatchForwardKinematics:
    """Poses of many limb-length samples: `fk(lengths (N, 3)) -> (poses (N, 3), valid (N,), first_error)`.

    Invalid samples (no assembly, non-positive or non-finite lengths) get NaN poses; `first_error`
    is the scalar solver's message for the first of them (None when all are valid).
    """

    def __init__(self, geometry: ArmGeometry, max_iterations: int = 50, tolerance: float = 1e-12):
        self.geometry = geometry
        self.scalar = ForwardKinematics(geometry, max_iterations, tolerance)
        self.max_iterations = max_iterations
        self.tolerance = tolerance
        self.plan = self.scalar._plan
        self._previous: np.ndarray | None = None
        self.home = np.asarray(geometry.home_pose, float)
        if self.plan is not None:
            i, j, k = self.plan
            body = geometry.moving_pivots
            self.link = float(np.hypot(*(body[k] - body[i])))  # |S P_k| on the end effector
            self.link_angle = float(np.arctan2(body[k, 1] - body[i, 1], body[k, 0] - body[i, 0]))
            self.branch = self.scalar._home_branch

    def __call__(self, lengths: np.ndarray, previous: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, str | None]:
        """`previous`: the pose of the sample before the first (continuation across blocks, Newton case)."""
        lens = np.asarray(lengths, float)
        if lens.ndim != 2 or lens.shape[1] != 3:
            raise KinematicsError(f"lengths must have shape (N, 3), got {lens.shape}")
        usable = np.isfinite(lens).all(axis=1) & (lens > 0).all(axis=1)
        safe = np.where(usable[:, None], lens, 1.0)
        if self.plan is not None:
            poses, valid = self._closed_form(safe)
        else:
            poses, valid = self._newton(safe)
        valid &= usable
        if self.plan is None:
            self._continue_where_needed(lens, poses, valid, previous)
        poses[~valid] = np.nan
        first_error = None
        if not valid.all():
            first_error = self._error_of(lens[int(np.argmin(valid))])
        return poses, valid, first_error

    def _closed_form(self, lens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Sugar & Kumar 2002, eq 1–5 generalised to any pivots and quadrant (as ForwardKinematics)
        i, j, k = self.plan
        ground = self.geometry.ground_pivots
        px, py, ok_p = _intersect(ground[i, 0], ground[i, 1], lens[:, i], ground[j, 0], ground[j, 1], lens[:, j],
                                  self.branch[0])
        qx, qy, ok_q = _intersect(px, py, self.link, ground[k, 0], ground[k, 1], lens[:, k], self.branch[1])
        # Sugar & Kumar 2002, eq 5 (theta = direction of the moving link; reference point from P)
        angle = np.arctan2(qy - py, qx - px) - self.link_angle
        ref = self.home[2]
        theta = ref + (angle - ref) - 2 * np.pi * np.round((angle - ref) / (2 * np.pi))
        c, s = np.cos(theta), np.sin(theta)
        sx, sy = self.geometry.moving_pivots[i]
        return np.column_stack([px - (c * sx - s * sy), py - (s * sx + c * sy), theta]), ok_p & ok_q

    def _newton(self, lens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Newton steps dX = -B^-T (l(X) - l) (eq 44) from the home pose, with per-sample backtracking."""
        x = np.tile(self.home, (len(lens), 1))
        done = np.zeros(len(lens), bool)
        for _ in range(self.max_iterations):
            e = inverse_kinematics_many(self.geometry, x) - lens
            residual = np.linalg.norm(e, axis=1)
            done |= residual < self.tolerance
            active = np.flatnonzero(~done)
            if len(active) == 0:
                break
            b = transmission_matrices(self.geometry, x[active])
            with np.errstate(all="ignore"):
                good = np.linalg.cond(b) < 1e14  # singular B: no step (that sample fails, as the scalar one)
            step_dir = np.zeros((len(active), 3))
            # Δl = B^T ΔX, so ΔX = -B^-T e
            step_dir[good] = -np.linalg.solve(np.transpose(b[good], (0, 2, 1)), e[active[good]][..., None])[..., 0]
            scale = np.ones(len(active))
            pending = good.copy()
            while pending.any():  # backtrack so no residual grows (keeps the start's branch)
                idx = np.flatnonzero(pending)
                trial = x[active[idx]] + scale[idx, None] * step_dir[idx]
                better = np.linalg.norm(inverse_kinematics_many(self.geometry, trial) - lens[active[idx]],
                                        axis=1) < residual[active[idx]]
                pending[idx[better]] = False
                worse = idx[~better]
                scale[worse] *= 0.5
                pending[worse[scale[worse] <= 1e-4]] = False
            x[active] += scale[:, None] * step_dir
        return x, done

    def _continue_where_needed(self, lens, poses, valid, previous=None) -> None:
        """Where Newton from home failed or jumped away from the previous sample, redo the sample with the
        scalar solver started from the previous pose (the continuation ForwardKinematics.solve uses)."""
        n = len(lens)
        if n == 0:
            return
        jump = np.zeros(n, bool)
        jump[1:] = np.max(np.abs(poses[1:] - poses[:-1]), axis=1) > CONTINUITY
        self._previous = None if previous is None else np.asarray(previous, float)
        if self._previous is not None:
            jump[0] = np.max(np.abs(poses[0] - self._previous)) > CONTINUITY
        suspects = np.flatnonzero(~valid | jump)
        k = 0
        while k < len(suspects):
            r = int(suspects[k])
            self._continue_from_previous(lens, poses, valid, r)
            while r + 1 < n and not (valid[r + 1] and valid[r]
                                     and np.max(np.abs(poses[r + 1] - poses[r])) <= CONTINUITY):
                r += 1
                self._continue_from_previous(lens, poses, valid, r)
            k = int(np.searchsorted(suspects, r + 1))

    def _continue_from_previous(self, lens, poses, valid, r: int) -> None:
        guess = (poses[r - 1] if valid[r - 1] else None) if r > 0 else self._previous
        try:
            poses[r] = self.scalar(lens[r], guess) if np.isfinite(lens[r]).all() else np.nan
            valid[r] = bool(np.isfinite(poses[r]).all())
        except KinematicsError:
            poses[r], valid[r] = np.nan, False

    def _error_of(self, lengths: np.ndarray) -> str:
        try:
            self.scalar(lengths)
        except KinematicsError as exc:
            return str(exc)
        return "no assembly on the home pose's branch"



def wrench_and_velocity(geometry: ArmGeometry, poses: np.ndarray, forces: np.ndarray, rates: np.ndarray | None
                        ) -> tuple[np.ndarray, np.ndarray | None]:
    """W = -B(X) F and dX/dt = B^-T dl/dt (None without rates) for a block of samples (N, 3).

    The same formulas as limb_directions, W = -B F and a cofactor solve of B^T, written limb by limb on
    contiguous (N,) columns: no (N, 3) temporaries, gathers or strided reductions (a third of the time).
    B^-T by cofactors: its columns are cross products of B^T's rows over the determinant (non-finite
    where B is singular)."""
    # Sugar & Kumar 2002, eq 6 (B), eq 41 (W = -B F at rest), eq 42–44 (J = B^-T)
    x = np.ascontiguousarray(np.asarray(poses, float).T)
    f = np.ascontiguousarray(np.asarray(forces, float).T)
    c, s = np.cos(x[2]), np.sin(x[2])
    ux, uy, mo = [], [], []  # row i of B^T: (u_x, u_y, (p_i - c) x u_i) of limb i
    for (bx, by), (gx, gy) in zip(geometry.moving_pivots, geometry.ground_pivots, strict=True):
        arm_x = c * bx - s * by  # moving pivot minus reference point
        arm_y = s * bx + c * by
        dx = x[0] + arm_x - gx
        dy = x[1] + arm_y - gy
        length = np.hypot(dx, dy)
        dx /= length
        dy /= length
        ux.append(dx)
        uy.append(dy)
        mo.append(arm_x * dy - arm_y * dx)
    w = np.empty((len(c), 3))
    for col, rows in enumerate((ux, uy, mo)):
        w[:, col] = -(rows[0] * f[0] + rows[1] * f[1] + rows[2] * f[2])
    if rates is None:
        return w, None
    r = np.ascontiguousarray(np.asarray(rates, float).T)
    v = np.zeros((len(c), 3))
    det = None
    for i in range(3):  # cofactor vector of row i: row i+1 x row i+2
        j, k = (i + 1) % 3, (i + 2) % 3
        cof = (uy[j] * mo[k] - mo[j] * uy[k], mo[j] * ux[k] - ux[j] * mo[k], ux[j] * uy[k] - uy[j] * ux[k])
        if det is None:
            det = ux[0] * cof[0] + uy[0] * cof[1] + mo[0] * cof[2]
        for col in range(3):
            v[:, col] += cof[col] * r[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        v /= det[:, None]
    return w, v
