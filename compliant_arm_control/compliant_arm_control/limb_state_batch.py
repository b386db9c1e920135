"""Pose and external wrench of a batch of raw limb_states at once: stiffness_estimator's per-sample work.

stiffness_estimator takes about 100 limb_states per fit. One at a time (JointStateDecoder, then
PoseWrenchEstimator.from_limb_state, then SampleWindow.add) that costs about 15 µs a sample; here the
batch is decoded with numpy over the bytes of one message layout, checked, and solved with the closed
form on the home assembly branch in columns: the same operations in the same order as
ForwardKinematics.solve and transmission_rows, with math.hypot, atan2, remainder, cos and sin applied
to each element (numpy's hypot rounds differently), so every number is the scalar path's
(test_limb_state_batch.py). A sample this path does not take (another layout, big-endian CDR,
non-finite or implausible values, no assembly, an arm without a shared moving pivot) is handed to the
caller's general path, in its place in the arrival order. Pure core: no rclpy.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from itertools import repeat

import numpy as np

from . import safety
from .arm_config import ArmConfig
from .cdr import message_layout
from .joint_state_cdr import DEFINITIONS, JOINT_STATE, JointStateDecodeError, decode_joint_state
from .kinematics import TRIANGLE_TOLERANCE, ForwardKinematics, shared_moving_pivot

_ENCAPSULATION = 4
Sample = tuple[float, Sequence[float], Sequence[float]]  # t [s], pose, wrench


def _each(function: Callable[..., float], *columns: np.ndarray) -> np.ndarray:
    """function applied to each element (math's own rounding), as a float array."""
    return np.fromiter(map(function, *(c.tolist() for c in columns)), float, len(columns[0]))


class _Layout:
    """The bytes of one limb_states layout (little-endian CDR, names limb_1..3, three of each array) that
    fix it, and where the stamp, positions and efforts sit."""

    def __init__(self, data: bytes) -> None:
        layout = message_layout(DEFINITIONS, JOINT_STATE, data)
        self.size = layout.size
        fixed = np.union1d(np.arange(_ENCAPSULATION), layout.structure_index)
        self.fixed = fixed
        self.fixed_bytes = np.frombuffer(data, np.uint8)[fixed].copy()
        leaves = {leaf.path: leaf for leaf in layout.numeric}
        self.position, self.effort = leaves["position"].offset, leaves["effort"].offset

    @staticmethod
    def usable(data: bytes) -> bool:
        """A message whose layout the fast path can read: what the full decoder reads as limb_states."""
        try:
            sample = decode_joint_state(data)
        except JointStateDecodeError:
            return False
        return data[1] == 1 and sample.name == safety.LIMB_NAMES and \
            len(sample.position) == len(sample.velocity) == len(sample.effort) == 3

    def read(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(matches, stamp_ns, positions, efforts) of (m, size) message bytes."""
        matches = (rows[:, self.fixed] == self.fixed_bytes).all(axis=1)
        sec = rows[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
        nanosec = rows[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
        positions = rows[:, self.position:self.position + 24].copy().view("<f8")
        efforts = rows[:, self.effort:self.effort + 24].copy().view("<f8")
        return matches, sec * 1_000_000_000 + nanosec, positions, efforts


class LimbStateBatch:
    """`samples(datas, general)` -> (t [s] (n,), X (n, 3), W (n, 3)) of the usable samples, in order."""

    def __init__(self, config: ArmConfig) -> None:
        limbs, geometry = config.limbs, config.geometry
        self._k_act = np.array([float(v) for v in limbs.spring_stiffness])
        self._free = np.array([float(v) for v in limbs.free_length])
        self._r_range = safety.plausible_actuator_range(limbs.stroke_min, limbs.stroke_max)
        self._plan = shared_moving_pivot(geometry)
        self._layout: _Layout | None = None
        self._ground = [(float(x), float(y)) for x, y in geometry.ground_pivots]
        self._body = [(float(x), float(y)) for x, y in geometry.moving_pivots]
        if self._plan is not None:
            fk = ForwardKinematics(geometry)
            home = tuple(float(v) for v in geometry.home_pose)
            self._sides = fk.branch(home)
            self._theta_ref = home[2]

    def samples(self, datas: Sequence[bytes], general: Callable[[bytes], Sample | None]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The samples of `datas` in arrival order: the fast path's where it applies, `general(data)`
        (None: refused, and counted by the caller) for the others."""
        n = len(datas)
        t, X, W = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
        fast = self._fast_rows(datas, t, X, W) if n and self._plan is not None else np.zeros(n, bool)
        keep = fast.copy()
        for r in np.flatnonzero(~fast).tolist():
            sample = general(datas[r])
            if sample is not None:
                t[r], X[r], W[r] = sample
                keep[r] = True
        if keep.all():
            return t, X, W
        return t[keep], X[keep], W[keep]

    def _fast_rows(self, datas: Sequence[bytes], t: np.ndarray, X: np.ndarray, W: np.ndarray) -> np.ndarray:
        """Fill the rows the fast path takes; which they are."""
        sizes = np.fromiter(map(len, datas), np.intp, len(datas))
        if self._layout is None or not (sizes == self._layout.size).any():
            candidate = next((d for d in (datas[-1], datas[0]) if _Layout.usable(d)), None)
            if candidate is None:
                return np.zeros(len(datas), bool)
            self._layout = _Layout(candidate)
        layout = self._layout
        sized = sizes == layout.size
        rows = np.flatnonzero(sized)
        data = b"".join(datas) if sized.all() else b"".join(datas[r] for r in rows.tolist())
        matches, stamps, lengths, forces = layout.read(np.frombuffer(data, np.uint8).reshape(-1, layout.size))
        with np.errstate(all="ignore"):
            ok = matches & self._plausible(lengths, forces)
            pose, solved, c, s = self._closed_form(lengths, ok)
            ok &= solved
            wrench = self._wrench(pose, c, s, forces, ok)
        taken = rows[ok]
        t[taken] = stamps[ok] * 1e-9
        X[taken] = pose[ok]
        W[taken] = wrench[ok]
        fast = np.zeros(len(datas), bool)
        fast[taken] = True
        return fast

    def _plausible(self, lengths: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """safety.ordered_limb_state's and check_implied_actuators' tests, per row."""
        low, high = self._r_range
        r = lengths - self._free + forces / self._k_act  # Sugar & Kumar 2002, eq 23 solved for r
        return (np.isfinite(lengths).all(axis=1) & np.isfinite(forces).all(axis=1) & (lengths > 0.0).all(axis=1)
                & ((r >= low) & (r <= high)).all(axis=1))

    def _closed_form(self, lengths: np.ndarray, ok: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """ForwardKinematics.solve in columns: poses (m, 3), solved (m,), and cos, sin of theta (which
        transmission_rows computes again from the same theta); rows not ok are left alone."""
        # Sugar & Kumar 2002, eq 1–5 generalised to any pivots and quadrant
        i, j, k = self._plan
        (gix, giy), (gjx, gjy), (gkx, gky) = self._ground[i], self._ground[j], self._ground[k]
        dx, dy = gjx - gix, gjy - giy
        d = math.hypot(dx, dy)
        ex, ey = dx / d, dy / d
        dd, d2 = d * d, 2.0 * d
        (sx, sy), (kx, ky) = self._body[i], self._body[k]
        link, link_angle = math.hypot(kx - sx, ky - sy), math.atan2(ky - sy, kx - sx)
        side_p, side_q = self._sides
        tol = TRIANGLE_TOLERANCE
        safe = np.where(ok[:, None], lengths, 1.0)
        ra, rb, rk = safe[:, i], safe[:, j], safe[:, k]
        solved = ok & ~((ra + rb < d - tol) | (np.abs(ra - rb) > d + tol))
        t = (ra * ra - rb * rb + dd) / d2
        h = side_p * np.sqrt(np.maximum(ra * ra - t * t, 0.0))
        px, py = gix + t * ex - h * ey, giy + t * ey + h * ex
        # limb k from G_k to the other moving pivot, the link from P (eq 1–4 again)
        qdx, qdy = gkx - px, gky - py
        qd = _each(math.hypot, qdx, qdy)
        solved &= ~((link + rk < qd - tol) | (np.abs(link - rk) > qd + tol))
        qd = np.where(solved, qd, 1.0)
        qex, qey = qdx / qd, qdy / qd
        t = (link * link - rk * rk + qd * qd) / (2.0 * qd)
        h = side_q * np.sqrt(np.maximum(link * link - t * t, 0.0))
        qx, qy = px + t * qex - h * qey, py + t * qey + h * qex
        # Sugar & Kumar 2002, eq 5 (theta = direction of the moving link; reference point from P)
        turn = _each(math.atan2, qy - py, qx - px) - link_angle - self._theta_ref
        theta = self._theta_ref + np.fromiter(map(math.remainder, turn.tolist(), repeat(2.0 * math.pi)), float,
                                              len(turn))
        c, s = _each(math.cos, theta), _each(math.sin, theta)
        return np.column_stack((px - (c * sx - s * sy), py - (s * sx + c * sy), theta)), solved, c, s

    def _wrench(self, pose: np.ndarray, c: np.ndarray, s: np.ndarray, forces: np.ndarray, ok: np.ndarray
                ) -> np.ndarray:
        """W = -B(X) F with B as ForwardKinematics.transmission_rows builds it, per row (c, s: cos and
        sin of the pose's theta)."""
        # Sugar & Kumar 2002, eq 6 (B) and eq 41 (W_ext = -B F at rest)
        x, y = pose[:, 0], pose[:, 1]
        fx = fy = fm = 0.0
        for n in range(3):
            (bx, by), (gx, gy) = self._body[n], self._ground[n]
            ax, ay = c * bx - s * by, s * bx + c * by  # P_i - c
            dx, dy = x + ax - gx, y + ay - gy
            norm = np.where(ok, _each(math.hypot, np.where(ok, dx, 1.0), np.where(ok, dy, 0.0)), 1.0)
            ux, uy = dx / norm, dy / norm
            f = forces[:, n]
            fx, fy, fm = fx + ux * f, fy + uy * f, fm + (ax * uy - ay * ux) * f
        return np.column_stack((-fx, -fy, -fm))
