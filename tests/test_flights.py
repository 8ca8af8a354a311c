"""The paper's claims on the offline engine: full 120 s flights, nominal and perturbed."""

from functools import cache

import numpy as np
import pytest

from heli_afsmc.analysis.bounds import with_gains
from heli_afsmc.analysis.metrics import ACTUATORS, compute_metrics
from heli_afsmc.engines.offline import fly_scenario
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.scenario import Scenario, load_scenario, scenario_from_dict
from heli_controller_node.afsmc import AFSMC
from heli_controller_node.config import ControllerConfig

HEAVY_WEAK = load_scenario(DEFAULT_PARAMS_FILE.parent / "scenarios" / "heavy_weak.yaml").plant_scale  # a design-class corner
PAPER_AFSMC_MAE_M = 0.0072
"""Table 3: AFSMC's MAE over the whole flight, transient included."""


@cache
def _fly(controller: str, perturbed: bool):
    sc = scenario_from_dict({"plant_scale": dict(HEAVY_WEAK)} if perturbed else {})
    res = fly_scenario(sc, ControllerConfig.from_file(), controller)
    return res, compute_metrics(res.record)


@pytest.mark.slow
def test_paper_flight_afsmc_tracks_as_table_3_without_overshoot():
    _, m = _fly("afsmc", False)
    assert not m["diverged"]
    # Table 3's MAE averages the transient in, so the paper's tracking, reproduced, gives an
    # after-transient MAE no larger than it.
    assert m["mae_after_15s_m"] <= PAPER_AFSMC_MAE_M
    # Table 3 prints AFSMC's overshoot as 0.0 %: below 0.05 % (5 mm over the 10 m climb).
    assert m["overshoot_pct"] < 0.05


@pytest.mark.slow
def test_paper_claim_tracking_as_good_with_less_switching_of_every_actuator():
    _, a = _fly("afsmc", False)
    _, s = _fly("smc", False)
    assert not s["diverged"]
    # Table 3: AFSMC's errors are below SMC's; Fig. 9: each of its four actuator commands
    # switches less. Both are orderings, asserted as such: how much lower is reported
    # (comparison.md, per actuator and per channel of U, where L is not lower), not fixed here.
    assert a["mae_after_15s_m"] <= s["mae_after_15s_m"]
    for act in ACTUATORS:
        assert a["chattering"]["hf_rms"][act] < s["chattering"]["hf_rms"][act], act


@pytest.mark.slow
def test_heavier_plant_with_weaker_rotor():
    # heavy_weak is a corner of the class both etas are designed for (test_bounds.py), so both
    # stay bounded; the paper's robustness claim is that AFSMC tracks at least as well.
    _, a = _fly("afsmc", True)
    _, s = _fly("smc", True)
    assert not a["diverged"] and not s["diverged"]
    assert a["mae_after_15s_m"] <= s["mae_after_15s_m"]


def test_adaptive_law_sign_derived_converges_reversed_does_not():
    # Hover with a heavier plant and no wind: the steady thrust deficit is what adaptation absorbs.
    # The switching term is off (eta = 0) so that only the adaptive law acts on the deficit (with
    # the configured eta, sign(S) alone rejects a bias of up to eta and hides the law's sign).
    sc = scenario_from_dict({"trajectory": "hover", "initial_position": [0, 0, 10], "wind": "none",
                             "plant_scale": {"m": 1.2}, "duration_s": 20.0})
    cfg = with_gains(ControllerConfig.from_file(), "afsmc", np.zeros(6))
    good = fly_scenario(sc, cfg, controller=AFSMC(cfg)).record
    bad = fly_scenario(sc, cfg, controller=AFSMC(cfg, adaptation_sign=-1.0)).record
    eg = np.linalg.norm(good.reference - good.position, axis=1)
    eb = np.linalg.norm(bad.reference - bad.position, axis=1)
    last = good.t >= 15.0
    # Derived sign: the z weight learns the deficit (~ g * 0.2 / 1.2 = 1.6 m/s^2 less lift)...
    assert good.f_hat[-1, 2] < -1.0
    assert eg[last].mean() < 0.01
    # ...reversed: the weights run the wrong way to the projection bound and the error grows.
    assert bad.f_hat[-1, 2] > 1.0
    assert eb[last].mean() > 10 * eg[last].mean()


def test_short_flight_is_deterministic():
    sc = Scenario(duration_s=3.0)
    cfg = ControllerConfig.from_file()
    a = fly_scenario(sc, cfg, "afsmc").record
    b = fly_scenario(sc, cfg, "afsmc").record
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.actuators, b.actuators)


def test_tight_actuator_limits_clamp_and_count():
    from heli_inverter_node.inverter import ActuatorLimits

    tight = ActuatorLimits(a_s=(-0.05, 0.05), b_s=(-0.05, 0.05))
    res = fly_scenario(Scenario(duration_s=3.0), ControllerConfig.from_file(), "smc", limits=tight)
    assert res.record.actuator_clamps > 0
    assert np.abs(res.record.actuators[:, 2:]).max() <= 0.05
