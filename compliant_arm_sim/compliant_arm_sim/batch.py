"""Batch mode: the limb_driver model without ROS, as fast as the CPU allows, with a controller in the loop.

Each step k: the sensor sample at t_k goes to the controller callback
`controller(lengths, velocities, forces, t) -> r_des` (3 actuator setpoints [m], or None to keep the
previous ones); r_des is held over [t_k, t_k + step) (the embedded controllers' zero-order hold) and the
simulator advances to t_{k+1}. This is the same timing as limb_driver with a controller answering every
limb_states message within the period.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .simulator import Simulator

Controller = Callable[[tuple, tuple, tuple, float], Sequence[float] | None]
# Called before step k with the simulator; use it to change the external wrench or environment mid-run.
Disturbance = Callable[[Simulator, int], None]


@dataclass(frozen=True)
class BatchResult:
    """Samples k = 0..N-1: sensors and truth at t_k, and the setpoints held over [t_k, t_k + step)."""

    t: np.ndarray  # (N,) [s]
    lengths: np.ndarray  # (N, 3) measured l [m]
    velocities: np.ndarray  # (N, 3) measured l' [m/s]
    forces: np.ndarray  # (N, 3) measured F [N]
    setpoints: np.ndarray  # (N, 3) r_des after stroke clamping [m]
    actuator_positions: np.ndarray  # (N, 3) true r [m]
    pose: np.ndarray  # (N, 3) true X [m, m, rad]
    twist: np.ndarray  # (N, 3) true X' [m/s, m/s, rad/s]
    step: float  # sample period [s]

    def __len__(self) -> int:
        return len(self.t)


def run(simulator: Simulator, duration: float, controller: Controller | None = None,
        disturbance: Disturbance | None = None) -> BatchResult:
    """Run `simulator` for `duration` seconds (rounded to whole steps) with an optional controller."""
    if not duration > 0.0:
        raise ValueError(f"duration must be > 0 s, got {duration}")
    count = int(round(duration / simulator.step_size))
    t, lengths, velocities, forces = [], [], [], []
    setpoints, positions, poses, twists = [], [], [], []
    sim = simulator
    step = sim.step
    servos = sim.servos
    reading = sim.reading
    for k in range(count):
        if disturbance is not None:
            disturbance(sim, k)
        if controller is not None:
            command = controller(reading.lengths, reading.velocities, reading.forces, reading.t)
            if command is not None:
                sim.set_actuator_setpoints(command)
        t.append(reading.t)
        lengths.append(reading.lengths)
        velocities.append(reading.velocities)
        forces.append(reading.forces)
        setpoints.append(tuple(servos.setpoints))
        positions.append(tuple(servos.positions))
        poses.append(sim.pose)
        twists.append(sim.twist)
        reading = step()
    return BatchResult(np.array(t), np.array(lengths), np.array(velocities), np.array(forces),
                       np.array(setpoints), np.array(positions), np.array(poses), np.array(twists),
                       sim.step_size)


def impedance_controller(law: Any, stiffness: Any, home_lengths: Sequence[float],
                         preload: Sequence[float] = (0.0, 0.0, 0.0)) -> Controller:
    """A controller callback running an impedance law (compliant_arm_control.impedance.ImpedanceLaw)
    at a fixed K: its setpoints from each sample, with the time since the previous sample (NaN first)."""
    last = [math.nan]

    def controller(lengths: tuple, velocities: tuple, forces: tuple, t: float) -> Sequence[float]:
        dt, last[0] = t - last[0], t
        return law.setpoints(lengths, stiffness, preload, home_lengths, dt)[0]

    return controller
