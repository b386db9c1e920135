"""One series-elastic limb (Fig 10): spring K_act between the servo (q = r + d) and the end mass m1.

Sign convention of eq 23: the spring force F is positive when the spring is compressed and pushes the
limb end (the moving pivot) away from the ground pivot. The force the limb exerts on the end effector
along its axis is the spring force minus the linear-bearing damping on the relative velocity (eq 28);
the end mass m1 itself is carried by the mechanism model as a point mass at the moving pivot.
"""

from __future__ import annotations

import numpy as np


def spring_force(length: float, actuator_position: float, spring_stiffness: float, free_length: float) -> float:
    """F = -K_act (l - r - d), positive when compressed."""
    # Sugar & Kumar 2002, eq 23
    return -spring_stiffness * (length - actuator_position - free_length)


def limb_end_force(length: float, length_rate: float, actuator_position: float, actuator_velocity: float,
                   spring_stiffness: float, free_length: float, bearing_damping: float) -> float:
    """Force on the moving pivot along the limb: -K_act (l - q) - b1 (l' - q'), the left side of eq 28."""
    # Sugar & Kumar 2002, eq 28 (q = r + d, eq 26)
    return (-spring_stiffness * (length - actuator_position - free_length)
            - bearing_damping * (length_rate - actuator_velocity))


def spring_energy(length: float, actuator_position: float, spring_stiffness: float, free_length: float) -> float:
    """Elastic energy K_act (l - r - d)^2 / 2 stored in the limb spring."""
    # Sugar & Kumar 2002, eq 23 integrated
    deflection = length - actuator_position - free_length
    return 0.5 * spring_stiffness * deflection * deflection


def spring_force_over_deflection(frequency_hz, k_des: float, spring_stiffness: float, servo_mass: float,
                                 servo_damping: float, servo_stiffness: float):
    """f_spring(s)/l(s) of one limb running q_des = l (1 - K_des/K_act), at s = j 2 pi f."""
    # Sugar & Kumar 2002, eq 30
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    m2, b2, k2 = servo_mass, servo_damping, servo_stiffness
    return (-spring_stiffness * m2 * s**2 - spring_stiffness * b2 * s - k2 * k_des) / (m2 * s**2 + b2 * s + k2)


def total_force_over_deflection(frequency_hz, k_des: float, spring_stiffness: float, end_mass: float,
                                bearing_damping: float, servo_mass: float, servo_damping: float,
                                servo_stiffness: float):
    """f_tot(s)/l(s) of the same limb: spring force less inertia and bearing damping of m1."""
    # Sugar & Kumar 2002, eq 31
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    m1, b1, k_act = end_mass, bearing_damping, spring_stiffness
    m2, b2, k2 = servo_mass, servo_damping, servo_stiffness
    numerator = (-m1 * m2 * s**4 - (m1 * b2 + m2 * b1) * s**3 - (k2 * m1 + b1 * b2 + k_act * m2) * s**2
                 - (k_act * b2 + b1 * k2 * k_des / k_act) * s - k_des * k2)
    return numerator / (m2 * s**2 + b2 * s + k2)
