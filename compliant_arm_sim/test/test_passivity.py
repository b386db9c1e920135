"""With no input the simulated arm is passive: its energy never grows, and it falls by what the damping takes.

With the impedance law in the loop and damping D added, the arm dissipates at least what D asks for.

"No input": no external wrench, actuator setpoints held with the servos at rest (then the servos do no
work), and an environment that is itself passive (free space, the unilateral wall). The energy is the
simulator's kinetic + limb-spring + environment-spring energy.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.damping import check_damping_request
from compliant_arm_control.impedance import ImpedanceLaw
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness import passive_stiffness
from compliant_arm_control.transmission import force_transmission_matrix
from compliant_arm_sim.environment import EnvironmentSettings, WallContact
from compliant_arm_sim.simulator import Simulator

CONFIG = ArmConfig.default()
HOME = CONFIG.geometry.home_pose
# released from rest here: about 0.14 J in the springs, every mode of the mechanism excited
DISPLACED = HOME + np.array([0.005, -0.003, 0.02])


def released(config, pose, steps, environment=None):
    """Energy after each step and the energy the linear bearings dissipated, b1 sum (l' - r')^2 dt."""
    sim = Simulator(config, pose=pose, environment=environment)
    b1 = config.limbs.bearing_damping

    def bearing_power():
        rates = np.array(sim.mechanism.limb_rates(*sim.pose, *sim.twist)) - sim.actuator_velocities
        return b1 * float(rates @ rates)

    energy, power, environment_energy = [sim.energy().total], [bearing_power()], [sim.energy().environment]
    for _ in range(steps):
        sim.step()
        e = sim.energy()
        energy.append(e.total)
        environment_energy.append(e.environment)
        power.append(bearing_power())
    power = np.array(power)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * sim.step_size)])
    return np.array(energy), dissipated, np.array(environment_energy), sim


def test_free_arm_energy_never_grows_and_falls_by_the_bearing_dissipation():
    energy, dissipated, _, sim = released(CONFIG, DISPLACED, 5000)
    assert energy[0] > 0.1
    assert np.max(np.diff(energy)) <= 1e-12 * energy[0]  # every single step
    assert energy[-1] < 0.01 * energy[0]  # the damping really acts: 99 % gone in 5 s
    # energy balance: what left the arm is what b1 took (the integrator neither adds nor removes much)
    np.testing.assert_allclose(energy[0] - energy, dissipated, atol=1e-3 * energy[0])
    assert sim.actuator_positions == (0.0, 0.0, 0.0)  # the servos held still: no work done by them


def test_without_bearing_damping_energy_is_conserved_by_the_integration():
    """b1 = 0: the only loss left is RK4's, well under the b1 loss; so the decay above is physical."""
    undamped = replace(CONFIG, limbs=replace(CONFIG.limbs, bearing_damping=0.0))
    energy, dissipated, _, _ = released(undamped, DISPLACED, 5000)
    assert np.all(dissipated == 0.0)
    assert np.max(np.diff(energy)) <= 1e-12 * energy[0]
    assert energy[-1] == pytest.approx(energy[0], rel=1e-5)


def test_bouncing_on_the_damped_wall_never_adds_energy():
    env = EnvironmentSettings(mode="contact")  # the parameter file's wall, 1 cm in front of home
    start = HOME + np.array([0.003, -0.015, 0.02])  # released below home, it overshoots into the wall
    energy, dissipated, wall_energy, sim = released(CONFIG, start, 3000, env)
    assert isinstance(sim.environment, WallContact)
    assert np.max(wall_energy) > 0.01 * energy[0]  # it did hit the wall, hard
    assert np.max(np.diff(energy)) <= 1e-12 * energy[0]
    # the wall's damper takes its share on top of the bearings'
    assert energy[0] - energy[-1] > dissipated[-1] + 0.01 * energy[0]


# ---- with the impedance law in the loop: added damping D ---------------------------------------------
def damped_release(D, steps):
    """Release from DISPLACED under the impedance law at the motors-still K (the actuators then move for
    the damping alone, so the simulator's energy is the whole mechanical energy); energy after each
    step and the work X'^T D X' dt that D asks for."""
    B = force_transmission_matrix(CONFIG.geometry, HOME)
    K = passive_stiffness(B, CONFIG.limbs.spring_stiffness)
    law = ImpedanceLaw(CONFIG, D)
    l_home = tuple(inverse_kinematics(CONFIG.geometry, HOME))
    sim = Simulator(CONFIG, pose=DISPLACED)
    energy, power, last = [sim.energy().total], [0.0], math.nan
    for _ in range(steps):
        reading = sim.reading
        sim.set_actuator_setpoints(law.setpoints(reading.lengths, K, (0.0, 0.0, 0.0), l_home, reading.t - last)[0])
        last = reading.t
        sim.step()
        twist = np.array(sim.twist)
        energy.append(sim.energy().total)
        power.append(float(twist @ D @ twist))
    power = np.array(power)
    asked = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * sim.step_size)])
    return np.array(energy), asked, K


def test_added_damping_dissipates_at_least_what_D_asks_and_never_gains_energy():
    shape = np.diag([15.0, 15.0, 1.0])
    B = force_transmission_matrix(CONFIG.geometry, HOME)
    K = passive_stiffness(B, CONFIG.limbs.spring_stiffness)
    limit = check_damping_request(shape, CONFIG, K).max_scale  # at the motors-still K the limit is lowest
    D = 0.9 * limit * shape
    assert check_damping_request(D, CONFIG, K).ok
    energy, asked, _ = damped_release(D, 3000)
    undamped, nothing, _ = damped_release(np.zeros((3, 3)), 3000)
    assert np.all(nothing == 0.0)
    # what left the arm is at least what D asked for, at every instant (the bearings take the rest)
    assert np.all(energy[0] - energy >= asked - 1e-9)
    assert asked[-1] > 0.2 * energy[0]  # D did a real share of the work
    # never gains energy: no rise above an earlier value beyond a few encoder counts in the springs
    # (velocity from quantised lengths moves the actuators by the noise; the count energy 3 K_act res^2 / 2)
    count_energy = 1.5 * CONFIG.limbs.spring_stiffness[0] * CONFIG.limbs.encoder_resolution**2
    future_peak = np.maximum.accumulate(energy[::-1])[::-1]
    assert np.max(future_peak - energy) <= 10 * count_energy
    # and it damps faster than the bearings alone
    assert energy[500] < 0.5 * undamped[500]
