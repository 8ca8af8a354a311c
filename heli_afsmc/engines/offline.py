"""The offline engine: the core objects in a plain loop, no ROS."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from heli_common.metrics import FlightRecord
from heli_common.params import NOMINAL
from heli_common.rates import Rates
from heli_common.scenario import Scenario
from heli_controller_node.config import ControllerConfig
from heli_controller_node.sliding import Loops, SlidingController, VehicleState, make_controller
from heli_inverter_node.inverter import ActuatorLimits, invert
from heli_sim_node.simulator import Simulator
from trajectory_node.reference import Reference, make_trajectory

DIVERGENCE_LIMIT_M = 50.0


def loops_at(tick: int, rates: Rates) -> Loops:
    """The loops due at control tick ``tick`` (tick 0 runs all of them)."""
    return Loops(
        control=True,
        approximation=tick % rates.approximation_every == 0,
        adaptation=tick % rates.adaptation_every == 0,
    )


@dataclass
class OfflineResult:
    record: FlightRecord
    wall_time_s: float
    controller: SlidingController


def fly_offline(scenario: Scenario, config: ControllerConfig, controller_name: str | None = None,
                progress=None, controller: SlidingController | None = None, limits: ActuatorLimits | None = None) -> OfflineResult:
    """Fly ``scenario`` and return the physics-rate record.

    Parameters
    ----------
    progress : callable(t_sim, wall_elapsed) or None
        Called about once per simulated second.
    controller : SlidingController, optional
        A ready controller (tests use this to inject variants); else one is made from ``config``.
    limits : ActuatorLimits, optional
        The inverter's clamp (default: the defaults, as in the parameter file).
    """
    limits = limits or ActuatorLimits()
    clamps = 0
    rates = scenario.rates
    if config.rates != rates:
        config = replace(config, rates=rates)
    ctrl = controller or make_controller(config, controller_name, NOMINAL)
    sim = Simulator(scenario, NOMINAL)
    traj = make_trajectory(scenario.trajectory)
    n_ctrl = int(round(scenario.duration_s * rates.control_hz))
    sub = rates.substeps
    states = np.empty((n_ctrl * sub + 1, 12))
    states[0] = sim.state
    ua_log = np.empty((n_ctrl, 4))
    u_log = np.empty((n_ctrl, 4))
    fhat_log = np.empty((n_ctrl, 6))
    start = time.perf_counter()
    dt_c = 1.0 / rates.control_hz
    period_ns = rates.control_period_ns
    diverged = False
    k_done = 0
    # The reference of every tick at once (the stamp's time, as the trajectory node computes it;
    # vectorised numpy gives the same bits as one call per tick: the graph-equals-offline test checks it).
    refs = traj((np.arange(n_ctrl) * period_ns) / 1e9)
    rp, rv, ra = refs.position.T.copy(), refs.velocity.T.copy(), refs.acceleration.T.copy()
    for k in range(n_ctrl):
        x = VehicleState.from_vector(states[k * sub])
        ref = Reference(rp[k], rv[k], ra[k], refs.yaw)
        out = ctrl.step(x, ref, loops_at(k, rates))
        try:
            ua, hit = limits.clamp(invert(out.u))
        except ValueError:
            diverged = True
            break
        clamps += len(hit)
        sim.set_command(ua)
        u_log[k] = out.u
        ua_log[k] = ua
        fhat_log[k] = out.f_hat
        sim.advance(sub, states[k * sub + 1:(k + 1) * sub + 1])
        k_done = k + 1
        if sim.diverged() or abs(states[(k + 1) * sub, 0:3] - ref.position).max() > 10 * DIVERGENCE_LIMIT_M:
            diverged = True
            break
        if progress is not None and (k + 1) % rates.control_hz == 0:
            progress((k + 1) * dt_c, time.perf_counter() - start)
    wall = time.perf_counter() - start
    n_phys = k_done * sub + 1
    t_phys = np.arange(n_phys) / rates.physics_hz
    ref_pos = traj(t_phys).position.T
    rec = FlightRecord(
        t=t_phys, position=states[:n_phys, 0:3].copy(), attitude=states[:n_phys, 6:9].copy(),
        states=states[:n_phys],
        reference=ref_pos, t_command=np.arange(k_done) * dt_c, actuators=ua_log[:k_done].copy(),
        virtual_control=u_log[:k_done].copy(), f_hat=fhat_log[:k_done].copy(),
        duration_s=scenario.duration_s, aborted=diverged, actuator_clamps=clamps,
    )
    return OfflineResult(rec, wall, ctrl)
