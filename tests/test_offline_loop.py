"""The compiled offline tick loop (heli_afsmc/engines/loop.py) against the same tick in Python.

The oracle below calls the objects' own Python paths (``measure``, ``step_vector``,
``Inverter.into``, ``Simulator.set_command`` / ``advance``) once per tick, as the nodes do per
message; the compiled loop calls the same kernels. No fast-math anywhere, so the records must be
equal bit for bit, including how a flight stops (clamps, divergence, inverter refusal)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from heli_afsmc.analysis.metrics import ExitStatus
from heli_afsmc.engines.offline import STOP_DISTANCE_M, fly_offline
from heli_common.params import NOMINAL
from heli_common.scenario import Scenario
from heli_common.signals import POSITION, STATE_SIZE, measure, pack_references
from heli_controller_node import BUILTIN_LAWS
from heli_controller_node.config import ControllerConfig
from heli_controller_node.law import ADAPT, APPROX, CONTROL, OUT_U
from heli_controller_node.registry import make_controller
from heli_inverter_node.inverter import ActuatorLimits, Inverter, InverterError
from heli_inverter_node.lead import LeadConfig
from heli_sim_node.simulator import Simulator
from trajectory_node.reference import make_trajectory


def python_ticks(scenario: Scenario, name: str, limits: ActuatorLimits | None, overrides: dict | None = None, lead: LeadConfig | None = None):
    """(states, actuators, virtual control, f_hat, status, clamps) of the tick loop in Python;
    the inverter through the node's path (:meth:`Inverter.command` on the tick's stamp)."""
    config = ControllerConfig.from_file(None, overrides)
    rates = scenario.rates
    sim, controller = Simulator(scenario, NOMINAL), make_controller(config, name, NOMINAL)
    inverter, trajectory = Inverter(NOMINAL, limits or ActuatorLimits(), lead), make_trajectory(scenario.trajectory)
    n_ctrl, substeps = int(round(scenario.duration_s * rates.control_hz)), rates.substeps
    states = np.empty((n_ctrl * substeps + 1, STATE_SIZE))
    states[0] = sim.state
    ua_log, u_log, fhat_log = np.empty((n_ctrl, 4)), np.empty((n_ctrl, 4)), np.empty((n_ctrl, 6))
    ref_rows = pack_references(trajectory((np.arange(n_ctrl) * rates.control_period_ns) / 1e9), n_ctrl)
    meas, status, clamps, done = np.empty(STATE_SIZE), ExitStatus.COMPLETE, 0, 0
    for k in range(n_ctrl):
        measure(states[k * substeps], meas)
        loops = CONTROL | (APPROX if k % rates.approximation_every == 0 else 0) | (ADAPT if k % rates.adaptation_every == 0 else 0)
        u = controller.step_vector(meas, ref_rows[k], loops)[OUT_U]
        try:
            ua_log[k], clamped = inverter.command(u, k * rates.control_period_ns)
        except InverterError:
            status = ExitStatus.INVERTER_REFUSED
            break
        clamps += bin(clamped).count("1")
        sim.set_command(ua_log[k])
        u_log[k], fhat_log[k] = u, controller.f_hat
        sim.advance(substeps, states[k * substeps + 1:(k + 1) * substeps + 1])
        done = k + 1
        now = states[(k + 1) * substeps]
        if not math.isfinite(now.sum()) or np.max(np.abs(now[POSITION] - ref_rows[k, POSITION])) > STOP_DISTANCE_M:
            status = ExitStatus.DIVERGED
            break
    return states[:done * substeps + 1], ua_log[:done], u_log[:done], fhat_log[:done], status, clamps


TIGHT = ActuatorLimits(theta_m=(0.0, 0.2), theta_t=(-0.2, 0.2), a_s=(-0.05, 0.05), b_s=(-0.05, 0.05))
CASES = [  # (scenario, limits, how the flight ends) - the end is asserted so that each case tests what it names
    (Scenario(duration_s=4.0), None, ExitStatus.COMPLETE),
    (Scenario(duration_s=4.0, plant_scale={"m": 1.2, "Cm1": 0.8}, wind="none", initial_yaw=0.5), None, ExitStatus.COMPLETE),
    (Scenario(duration_s=3.0), TIGHT, ExitStatus.COMPLETE),  # clamps on every tick
    (Scenario(duration_s=10.0, plant_scale={"Ixx": 0.05, "Lb": 0.1}), None, "lost"),  # SMC and AFSMC lose it, with clamps
]
LOSES_THE_WEAK_PLANT = ("smc", "afsmc")
"""The laws the last case's plant defeats (the stop paths it tests); ISMC's integral and the PID fly it through."""
LOST = (ExitStatus.DIVERGED, ExitStatus.INVERTER_REFUSED)
"""How a law loses the vehicle: it leaves the reference, or tumbles until U is not finite (sec(theta) at 90 deg)."""


@pytest.mark.parametrize("name", list(BUILTIN_LAWS))
@pytest.mark.parametrize("scenario, limits, ends", CASES)
def test_compiled_loop_is_the_python_tick_bit_for_bit(scenario, limits, ends, name):
    states, ua, u, f_hat, status, clamps = python_ticks(scenario, name, limits)
    config = ControllerConfig.from_file(None)
    seconds = []
    res = fly_offline(Simulator(scenario, NOMINAL), make_controller(config, name, NOMINAL), Inverter(NOMINAL, limits or ActuatorLimits()),
                      make_trajectory(scenario.trajectory), scenario.duration_s, progress=lambda t, wall: seconds.append(t))
    rec = res.record
    lost = ends == "lost" and name in LOSES_THE_WEAK_PLANT
    assert (status in LOST if lost else ends == "lost" or status is ends) and res.status is status
    np.testing.assert_array_equal(rec.states, states)
    np.testing.assert_array_equal(rec.actuators, ua)
    np.testing.assert_array_equal(rec.virtual_control, u)
    np.testing.assert_array_equal(rec.f_hat, f_hat)
    assert rec.actuator_clamps == clamps
    if limits is TIGHT or lost:
        assert clamps > 0  # the cases that exercise the clamp count do clamp
    assert seconds == [float(s) for s in range(1, len(ua) // scenario.rates.control_hz + 1)][:len(seconds)]
    if status is ExitStatus.COMPLETE:
        assert seconds[-1] == scenario.duration_s


def test_compiled_loop_is_the_python_tick_with_the_actuator_compensation():
    """The predictor, the rate-damping term and the lead (each off in the cases above) run in the
    compiled loop exactly as in the node's Python path, on the ArduPilot SITL profile with a servo
    lag and rate limit added so that every branch of the lead's model runs."""
    from dataclasses import replace

    from heli_common.scenario import ARDUPILOT_SITL

    act = replace(ARDUPILOT_SITL, tau_s=(0.02,) * 4, rate_limit=(5.0,) * 4)
    scenario = Scenario(duration_s=3.0, actuators=act)
    overrides = {"compensation.delay_s": act.delay_s, "compensation.flapping_tau_s": act.flapping_tau_s}
    lead = LeadConfig(True, act.tau_s, act.rate_limit, act.flapping_tau_s, 0.5)
    for name in BUILTIN_LAWS:
        states, ua, u, f_hat, status, _ = python_ticks(scenario, name, None, overrides, lead)
        config = ControllerConfig.from_file(None, overrides)
        res = fly_offline(Simulator(scenario, NOMINAL), make_controller(config, name, NOMINAL), Inverter(NOMINAL, ActuatorLimits(), lead),
                          make_trajectory(scenario.trajectory), scenario.duration_s)
        assert status is ExitStatus.COMPLETE and res.status is status, name
        np.testing.assert_array_equal(res.record.states, states)
        np.testing.assert_array_equal(res.record.actuators, ua)
        np.testing.assert_array_equal(res.record.virtual_control, u)
        np.testing.assert_array_equal(res.record.f_hat, f_hat)


def test_simulator_step_index_follows_the_compiled_loop():
    scenario = Scenario(duration_s=2.5)
    sim = Simulator(scenario, NOMINAL)
    fly_offline(sim, make_controller(ControllerConfig.from_file(None), "afsmc", NOMINAL), Inverter(NOMINAL), make_trajectory("figure8"), 2.5)
    assert sim.step_index == int(2.5 * scenario.rates.physics_hz)


def test_compiled_loop_stops_where_the_inverter_refuses():
    # A U with no finite Ua (a NaN switching gain makes U NaN at the first tick): the flight stops
    # there, before any command is held, as the Python tick stops, and the refusal names the law and the tick.
    from heli_controller_node import kernel

    controller = make_controller(ControllerConfig.from_file(None), "afsmc", NOMINAL)
    controller.law_params[kernel.ETA] = math.nan
    res = fly_offline(Simulator(Scenario(duration_s=1.0), NOMINAL), controller, Inverter(NOMINAL), make_trajectory("figure8"), 1.0)
    assert res.status is ExitStatus.INVERTER_REFUSED and len(res.record.t_command) == 0 and len(res.record.t) == 1
    assert re.fullmatch(r"controller afsmc: non-finite U \[nan, .*\] at tick 0 \(t = 0 s\)", res.refusal)


@pytest.mark.parametrize("extra", [{"wind": {"model": "dryden", "intensity": "light", "seed": 3}, "sensors": {"suite": "rtk_gps_ins", "seed": 5}},
                                   {"sensors": {"position_sigma_m": 0.05, "rate_sigma_radps": 0.02, "seed": 2}}])
def test_chunking_of_the_compiled_calls_changes_no_bit(extra):
    """A flight without a progress callback runs in CHUNK_S-second compiled calls, one with it in
    one-second calls; the turbulence and the sensors' noise are drawn by index, so both give the
    same record (over 12 s: a chunk boundary falls inside a long call and at its end)."""
    from heli_afsmc.engines.offline import CHUNK_S, fly_scenario
    from heli_common.scenario import scenario_from_dict

    scenario = scenario_from_dict({"duration_s": CHUNK_S + 2.0, **extra})
    config = ControllerConfig.from_file(None)
    watched = fly_scenario(scenario, config, "afsmc", progress=lambda t, wall: None).record
    unwatched = fly_scenario(scenario, config, "afsmc").record
    np.testing.assert_array_equal(watched.states, unwatched.states)
    np.testing.assert_array_equal(watched.actuators, unwatched.actuators)
    np.testing.assert_array_equal(watched.measured, unwatched.measured)
