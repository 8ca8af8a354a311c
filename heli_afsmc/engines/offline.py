"""The offline engine: the core objects in a plain loop, no ROS.

:func:`fly_offline` flies injected objects, in the shape of RotorPy's
``simulate(vehicle, controller, trajectory, wind)``: a :class:`~heli_sim_node.simulator.Simulator`
(plant, wind, held command), a controller, an :class:`~heli_inverter_node.inverter.Inverter` and a
trajectory. :func:`fly_scenario` builds them from a scenario and a controller configuration.
Per control tick it does what the nodes do per message, with the same objects and kernels:
read the sensors (the simulator's), pass the reading through the quaternion, run the loops due
(adaptation, approximation, control), invert and clamp, hold the command, integrate (with the
simulator's actuators and turbulence). The tick loop itself is compiled
(:func:`heli_afsmc.engines.loop.fly_ticks`, one call per simulated second, or per :data:`CHUNK_S`) around those very
kernels, on the objects' own arrays; tests/test_offline_loop.py checks it bit for bit against
the same tick written in Python.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace

import numpy as np

from heli_afsmc.analysis.metrics import DIVERGENCE_M, ExitStatus, FlightRecord, servo_range
from heli_afsmc.engines.loop import RUNNING, STOP_BAD_COMMAND, STOP_LAW_FAULT, STOP_REFUSED, fly_ticks
from heli_afsmc.engines.sensing import no_sensing_arguments, sensing_arguments
from heli_common.params import NOMINAL
from heli_common.scenario import Scenario
from heli_common.signals import ATTITUDE, POSITION, STATE_SIZE, pack_references
from heli_controller_node.config import ControllerConfig
from heli_controller_node.law import ADAPT, APPROX, CONTROL, OUT_U, RESTART, ControlLaw, LawError
from heli_controller_node.registry import make_controller
from heli_estimator_node.ekf import Estimator
from heli_inverter_node.inverter import ActuatorLimits, Inverter
from heli_inverter_node.lead import LeadConfig
from heli_sim_node.simulator import Simulator
from trajectory_node.commanded import commanded_reference
from trajectory_node.reference import Trajectory

NONE_12 = np.zeros(12)  # the sensor arrays' place when the controller reads the true state
CHUNK_S = 10
"""Simulated seconds per compiled call of a flight without a progress callback (a sweep's)."""
STOP_DISTANCE_M = 10 * DIVERGENCE_M
"""The flight stops once the vehicle is this far from the reference on any axis (long diverged by then)."""


@dataclass
class OfflineResult:
    record: FlightRecord
    status: ExitStatus
    wall_time_s: float
    interrupt: KeyboardInterrupt | None = None  # Ctrl-C or SIGTERM stopped the flight here: the caller re-raises it
    refusal: str | None = None  # one line naming the law and the tick, when a non-finite U stopped the flight
    estimator: dict[str, int] | None = None  # with a sensor suite: the filter's counts of readings fused and refused


def fly_offline(sim: Simulator, controller: ControlLaw, inverter: Inverter, trajectory: Trajectory,
                duration_s: float, progress=None) -> OfflineResult:
    """Fly ``duration_s`` and return the physics-rate record and how the flight ended.

    Parameters
    ----------
    sim : Simulator
        The plant, at its initial state; its rates set the loops' rates.
    controller : ControlLaw
        Any registered law, configured with the same rates. One that raises stops the flight
        with a :class:`~heli_controller_node.law.LawError` naming it and the tick; a non-finite U
        is refused by the inverter (status INVERTER_REFUSED) and named in ``refusal``.
    inverter : Inverter
        U -> Ua with the actuator clamp.
    trajectory : Trajectory
        The reference.
    progress : callable(t_sim, wall_elapsed) or None
        Called once per simulated second.
    """
    rates = sim.rates
    n_ctrl = int(round(duration_s * rates.control_hz))
    substeps = rates.substeps
    states = np.empty((n_ctrl * substeps + 1, STATE_SIZE))
    states[0] = sim.state
    ua_log = np.empty((n_ctrl, 4))
    u_log = np.empty((n_ctrl, 4))
    fhat_log = np.empty((n_ctrl, 6))
    applied_log = np.empty((n_ctrl, 4))
    sliding_log = np.empty((n_ctrl, 6))
    force_log = np.empty((n_ctrl, 3))
    measured_log = np.empty((n_ctrl, STATE_SIZE))
    turbulence_log = np.zeros((n_ctrl, 3))  # the turbulence's disturbance held over each tick's first physics step
    period_ns = rates.control_period_ns
    # The reference of every tick at once, at the stamp's time as the trajectory node computes it
    # (vectorised numpy gives the same bits as one call per tick: the graph-equals-offline test checks it).
    ref_rows = pack_references(trajectory((np.arange(n_ctrl) * period_ns) / 1e9), n_ctrl)
    ticks = np.arange(n_ctrl)
    loops_due = CONTROL | np.where(ticks % rates.approximation_every == 0, APPROX, 0) \
        | np.where(ticks % rates.adaptation_every == 0, ADAPT, 0)
    status = ExitStatus.COMPLETE
    counters = np.zeros(2, dtype=np.int64)  # ticks done, clamped actuator commands
    law = (controller.compiled(), controller.law_params, controller.law_state, controller.outputs)
    fault, raised = np.zeros(1), []
    first_loops = RESTART if controller.take_restart() else 0
    inv_params, limits = inverter.kernel_arguments()
    plant_state, held_ua, plant_params, wind_code = sim.kernel_arguments()
    act, act_state, delay_buf = sim.actuator_arguments()
    sensors = sim.sensors
    sensing = sensors is not None
    bias, sigma, hold_every, delay_ticks, line, held = (sensors.bias, sensors.sigma, sensors.hold_every, sensors.delay_ticks, sensors.line,
                                                         sensors.held) if sensing else (NONE_12, NONE_12, 1, 0, np.zeros((1, 12)), NONE_12)
    no_rows = np.empty((0, 3))
    suite_sensors = sim.suite_sensors  # a sensor suite: the controller reads the estimator
    estimating = suite_sensors is not None
    estimator = Estimator(sim.scenario.suite, NOMINAL.g, sim.state) if estimating else None
    no_est = no_sensing_arguments()
    start = time.perf_counter()
    interrupt = refusal = None
    hook = sys.unraisablehook

    def law_raised(unraisable) -> None:  # the law's step raised inside the compiled loop
        fault[0] = 1.0
        raised.append(unraisable.exc_value)

    sys.unraisablehook = law_raised
    try:
        # One compiled call per simulated second when someone watches (the progress callback, and
        # Ctrl-C, run between them), per CHUNK_S otherwise: each call pays numba's dispatch on
        # its ~40 arguments (about 0.35 ms, 7 % of a 120 s flight at one call a second). The
        # noise and turbulence are drawn by index, so the chunking does not change a bit.
        chunk = rates.control_hz * (1 if progress is not None else CHUNK_S)
        for k0 in range(0, n_ctrl, chunk):
            k1 = min(n_ctrl, k0 + chunk)
            extra = no_rows if sim.turbulence is None else sim.turbulence.acceleration(sim.step_index, (k1 - k0) * substeps)
            if len(extra):
                turbulence_log[k0:k1] = extra[::substeps]
            normals = sensors.normals(k0, k1) if sensing else no_rows
            est = sensing_arguments(suite_sensors, estimator, suite_sensors.normals((k1 - k0) * substeps), k0 * substeps + 1,
                                    substeps) if estimating else no_est
            before = int(counters[0])
            stop = fly_ticks(k0, k1, first_loops if k0 == 0 else 0, states, substeps, ref_rows, loops_due, *law, fault,
                             inv_params, limits, ua_log, u_log, fhat_log, plant_state, held_ua, sim.step_index, rates.physics_hz,
                             plant_params, wind_code, STOP_DISTANCE_M, counters,
                             extra, act, act_state, delay_buf, applied_log, sliding_log, force_log, measured_log,
                             sensing, normals, bias, sigma, hold_every, delay_ticks, line, held, estimating, est,
                             controller.predictor_params, controller.predictor_state, *inverter.lead_arguments(), period_ns / 1e9)
            sim.step_index += (int(counters[0]) - before) * substeps
            if sensing:
                sensors.tick = int(counters[0]) - 1
            k = int(counters[0])
            if stop == STOP_LAW_FAULT:
                raise LawError(f"controller {controller.name}: raised {type(raised[0]).__name__}: {raised[0]} at tick {k} "
                               f"(t = {k / rates.control_hz:g} s)")
            u = controller.outputs[OUT_U]
            if stop == STOP_REFUSED and not np.all(np.isfinite(u)):
                refusal = f"controller {controller.name}: non-finite U {u.tolist()} at tick {k} (t = {k / rates.control_hz:g} s)"
            if stop == STOP_BAD_COMMAND:
                raise ValueError(f"actuator command must be 4 finite values, got {ua_log[int(counters[0])].tolist()!r}")
            if stop != RUNNING:
                status = ExitStatus.INVERTER_REFUSED if stop == STOP_REFUSED else ExitStatus.DIVERGED
                break
            if progress is not None and k1 % rates.control_hz == 0:
                progress(k1 / rates.control_hz, time.perf_counter() - start)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM between two simulated seconds: the record keeps the ticks flown
        interrupt, status = exc, ExitStatus.INTERRUPTED
    finally:
        sys.unraisablehook = hook
    ticks_done, clamps = int(counters[0]), int(counters[1])
    wall = time.perf_counter() - start
    n_phys = ticks_done * substeps + 1
    t_phys = np.arange(n_phys) / rates.physics_hz
    rec = FlightRecord(
        t=t_phys, position=states[:n_phys, POSITION].copy(), attitude=states[:n_phys, ATTITUDE].copy(), states=states[:n_phys],
        reference=trajectory(t_phys).position.T, t_command=np.arange(ticks_done) / rates.control_hz,
        actuators=ua_log[:ticks_done].copy(), virtual_control=u_log[:ticks_done].copy(), f_hat=fhat_log[:ticks_done].copy(),
        duration_s=duration_s, status=status, actuator_clamps=clamps, actuators_applied=applied_log[:ticks_done].copy(),
        sliding=sliding_log[:ticks_done].copy(), measured=measured_log[:ticks_done].copy(),
        demanded_force=force_log[:ticks_done].copy(), tilt_max_deg=controller.config.tilt_max_deg,
        actuator_limits=None if inverter.limits is None else inverter.limits.packed(), servo_range=servo_range(sim.scenario.actuators),
        turbulence=turbulence_log[:ticks_done].copy() if sim.turbulence is not None else None,
    )
    return OfflineResult(rec, status, wall, interrupt, refusal, None if estimator is None else estimator.counters())


def fly_scenario(scenario: Scenario, config: ControllerConfig, controller_name: str | None = None, progress=None,
                 controller: ControlLaw | None = None, limits: ActuatorLimits | None = None,
                 lead: LeadConfig | None = None) -> OfflineResult:
    """Build the plant, controller (or take ``controller``), inverter and trajectory of ``scenario`` and fly them.

    The controller and the inverter use the nominal Table 2 model; ``limits`` default to the
    parameter file's defaults, ``lead`` to none (the inverter's ``lead.*``:
    :func:`heli_inverter_node.config.load_lead`). The scenario's rates win over the configuration's."""
    if config.rates != scenario.rates:
        config = replace(config, rates=scenario.rates)
    ctrl = controller or make_controller(config, controller_name, NOMINAL)
    inverter = Inverter(NOMINAL, limits or ActuatorLimits(), lead)
    reference = commanded_reference(scenario.trajectory, scenario.waypoints, scenario.setpoints, scenario.rates.control_period_ns)
    return fly_offline(Simulator(scenario, NOMINAL), ctrl, inverter, reference, scenario.duration_s, progress)



