"""AFSMC's windup guard (afsmc.freeze_outside_domain): the weights are held while |S| leaves the fuzzy domain.

The failure it guards against: a rate-limited tail servo cannot follow the yaw loop's command, the
yaw sliding variable leaves the fuzzy sets' domain, and the adaptive law keeps integrating an error
the actuator cannot remove, until the flight diverges. The flights use a smooth law with the
paper's adaptation gains (boundary layer 0.5, attitude c = k = [8, 8, 5]; issue 12's experiment) on a
50 ms servo lag with a 10 rad/s rate limit on every actuator. Measured beyond what is tested: with
5 rad/s limits the guard does not save this law (the attitude adaptation destabilises the loop
inside the fuzzy domain too); config/servo.yaml's earlier hand rules (attitude c = k = 1 / (4 tau_sum))
flew it (AFSMC 57 mm after 15 s in a 60 s flight), and the file `heli-afsmc design` writes for the
servo profile does not (65 m after 15 s: its x, y loops, kept to a third of that profile's attitude
crossover, leave the 0.59 m/s^2 lateral force of the hover trim that the nominal model omits to a
static error of about 110 m, 0.59 of the 188 m the design reports for D = 1 m/s^2).
"""

import math

import numpy as np
import pytest

from heli_afsmc.analysis.metrics import compute_metrics
from heli_afsmc.engines.offline import fly_scenario
from heli_common.params import NOMINAL
from heli_common.scenario import Actuators, Scenario
from heli_common.signals import Reference, VehicleState
from heli_controller_node.afsmc import AFSMC
from heli_controller_node.config import ControllerConfig
from heli_controller_node.law import Loops

RATE_LIMITED = Actuators(profile="servo", delay_s=0.0, tau_s=(0.05,) * 4, rate_limit=(10.0,) * 4,
                         range=((-math.inf, math.inf),) * 4, flapping_tau_s=0.0)
# Issue 12's experiment in full, its switching gains included (the parameter file's before the bounds
# procedure raised them): the phenomenon is the law's, so the test fixes the whole law.
SMOOTH = {"smc.boundary_layer": 0.5, "afsmc.boundary_layer": 0.5, "shared.c_attitude": [8.0, 8.0, 5.0], "shared.k_attitude": [8.0, 8.0, 5.0],
          "afsmc.eta_position": [2.1, 1.9, 1.5], "afsmc.eta_attitude": [0.15, 0.15, 0.15]}


def test_fuzzy_domain_edge_is_the_rule():
    cfg = ControllerConfig.from_file(overrides={"afsmc.freeze_outside_domain": True})
    c = AFSMC(cfg, NOMINAL)
    # Position: |e_dot| <= 2 m/s, |e| <= 1 m, c = 1.5; attitude: 1 rad/s, 0.2 rad, c = 15, 15, 10.
    np.testing.assert_allclose(c.fuzzy_domain_s(), [3.5, 3.5, 3.5, 4.0, 4.0, 3.0])


@pytest.mark.parametrize("guard, offset, frozen", [(True, 5.0, True), (True, 0.5, False), (False, 5.0, False)])
def test_weights_hold_only_beyond_the_domain_with_the_guard_on(guard, offset, frozen):
    cfg = ControllerConfig.from_file(overrides={"afsmc.freeze_outside_domain": guard})
    c = AFSMC(cfg, NOMINAL)
    ref = Reference(np.zeros(3), np.zeros(3), np.zeros(3), 0.0)
    # An x error whose S = e_dot + c e is 1.5 * offset: beyond the 3.5 edge for 5 m, inside for 0.5 m.
    x = VehicleState(np.array([-offset, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.zeros(3))
    c.step(x, ref, Loops(control=True, approximation=True, adaptation=False))
    before = c.theta.copy()
    c.step(x, ref, Loops(control=True, approximation=True, adaptation=True))
    assert np.array_equal(c.theta[0], before[0]) == frozen


def _fly(guard: bool) -> dict:
    cfg = ControllerConfig.from_file(overrides=SMOOTH | {"afsmc.freeze_outside_domain": guard})
    return compute_metrics(fly_scenario(Scenario(duration_s=40.0, actuators=RATE_LIMITED), cfg, "afsmc").record)


def test_rate_limited_servo_diverges_afsmc_without_the_guard():
    assert _fly(False)["diverged"]


def test_the_guard_keeps_afsmc_on_the_path_under_the_rate_limit():
    m = _fly(True)
    assert not m["diverged"]
    assert m["mae_after_15s_m"] < 0.01  # centimetre tracking, the servo targets' scale
