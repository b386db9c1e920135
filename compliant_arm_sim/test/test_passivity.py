"""With no input the simulated arm is passive: its energy never grows, and it falls by what the damping takes.

"No input": no external wrench, actuator setpoints held with the servos at rest (then the servos do no
work), and an environment that is itself passive (free space, the unilateral wall). The energy is the
simulator's kinetic + limb-spring + environment-spring energy.
"""

from dataclasses import replace

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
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
