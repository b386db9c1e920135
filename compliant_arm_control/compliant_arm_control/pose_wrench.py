"""Pose (forward kinematics) and external wrench from one limb state: what the estimators and the markers
share with the controller's input checks. Pure core: no rclpy."""
from __future__ import annotations

from collections.abc import Sequence

from . import safety
from .arm_config import ArmConfig
from .kinematics import KinematicsError, shared_solutions


class PoseWrenchEstimator:
    """Pose X (forward kinematics) and external wrench W = -B F from one limb state, plain floats."""

    def __init__(self, config: ArmConfig) -> None:
        self._solved = shared_solutions(config.geometry)  # FK and B, shared with the controller in one process
        limbs = config.limbs
        self._check_state = safety.LimbStateCheck(
            limbs.spring_stiffness, limbs.free_length, safety.plausible_actuator_range(limbs.stroke_min, limbs.stroke_max))

    def from_limb_state(
        self, names: Sequence[str], positions: Sequence[float], efforts: Sequence[float]
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(pose, wrench) of one limb_states sample, checked as the controller checks its input.

        Raises safety.InvalidLimbState, its `kind` one of safety.DROP_REASONS ("no_assembly" when no
        assembly has these lengths).
        """
        lengths, forces = self._check_state(names, positions, efforts)  # ordered_limb_state, check_implied_actuators
        try:
            return self.estimate(lengths, forces)
        except KinematicsError as exc:
            raise safety.InvalidLimbState("no_assembly", str(exc)) from exc

    def estimate(
        self, lengths: Sequence[float], forces: Sequence[float]
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(pose, wrench); raises KinematicsError when no assembly has these lengths."""
        # Sugar & Kumar 2002, eq 1–5 (pose) and eq 41 (W_ext = -B F at rest)
        pose, ((b00, b01, b02), (b10, b11, b12), (b20, b21, b22)) = self._solved(lengths[0], lengths[1], lengths[2])
        f0, f1, f2 = forces
        return pose, (-(b00 * f0 + b01 * f1 + b02 * f2), -(b10 * f0 + b11 * f1 + b12 * f2),
                      -(b20 * f0 + b21 * f1 + b22 * f2))
