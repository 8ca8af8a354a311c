"""The offline engine: the core objects in a plain loop, no ROS."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from heli_common.metrics import FlightRecord
from heli_common.params import NOMINAL
from heli_common.scenario import Scenario
from heli_controller_node.config import ControllerConfig
from heli_controller_node.kernel import ADAPT, APPROX, CONTROL, measure
from heli_controller_node.sliding import SlidingController, make_controller
from heli_inverter_node.inverter import ActuatorLimits
from heli_inverter_node.kernel import REFUSED, invert_clamp, pack_limits
from heli_inverter_node.kernel import pack as pack_inverter
from heli_sim_node.simulator import Simulator
from trajectory_node.reference import make_trajectory

DIVERGENCE_LIMIT_M = 50.0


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
    ref_rows = np.empty((n_ctrl, 10))
    ref_rows[:, 0:3], ref_rows[:, 3:6], ref_rows[:, 6:9] = refs.position.T, refs.velocity.T, refs.acceleration.T
    ref_rows[:, 9] = refs.yaw
    ticks = np.arange(n_ctrl)
    bits = CONTROL | np.where(ticks % rates.approximation_every == 0, APPROX, 0) \
        | np.where(ticks % rates.adaptation_every == 0, ADAPT, 0)
    # The compiled fast path of what the nodes do per message (same kernels, same bits): measure
    # through the quaternion, step the controller, invert and clamp, hold, integrate.
    inv_params, inv_limits = pack_inverter(NOMINAL), pack_limits(limits)
    meas = np.empty(12)
    far = 10 * DIVERGENCE_LIMIT_M
    for k in range(n_ctrl):
        measure(states[k * sub], meas)
        out = ctrl.step_vector(meas, ref_rows[k], int(bits[k]))
        hit = invert_clamp(out, inv_params, inv_limits, ua_log[k])
        if hit == REFUSED:
            diverged = True
            break
        if hit:
            clamps += bin(hit).count("1")
        sim.set_command(ua_log[k])
        u_log[k] = out[0:4]
        fhat_log[k] = ctrl.f_hat
        sim.advance(sub, states[k * sub + 1:(k + 1) * sub + 1])
        k_done = k + 1
        last = states[(k + 1) * sub]
        if not math.isfinite(last.sum()) or max(abs(last[0] - ref_rows[k, 0]), abs(last[1] - ref_rows[k, 1]),
                                                abs(last[2] - ref_rows[k, 2])) > far:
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
