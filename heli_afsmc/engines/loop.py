"""The offline engine's tick loop, compiled: the very kernels the nodes call, with no Python between them.

Per control tick, as :func:`heli_afsmc.engines.offline.fly_offline` documents: ``measure`` (the
state through the quaternion), the controller's predictor (:mod:`heli_controller_node.predictor`),
the law's compiled step (the loops due; any registered law, passed as a first-class function of
:data:`heli_controller_node.law.STEP_SIGNATURE`, so this loop is compiled and cached once for
every law), the rate-damping term, ``heli_inverter_node.inverter.invert_clamp`` and the lead
(:mod:`heli_inverter_node.lead`), hold the command, ``heli_sim_node.dynamics.rk4_steps`` (its ``_into`` form)
over the control period, then the stop checks. The kernels are the ones every engine and node
uses; only the loop around them is compiled here (it costs most of a tick in Python).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_afsmc.engines.sensing import read_estimate, sense_and_fuse
from heli_common.signals import measure
from heli_controller_node.law import CONTROL, OUT_F_HAT, OUT_FORCE, OUT_S, OUT_U
from heli_controller_node.predictor import cancel_rate_damping, predict, remember
from heli_inverter_node.inverter import REFUSED, invert_clamp
from heli_inverter_node.lead import lead_into
from heli_sim_node.actuators import applied_now
from heli_sim_node.dynamics import RK4_WORK_SIZE, rk4_steps_into
from heli_sim_node.sensors import reading_into

RUNNING, STOP_REFUSED, STOP_BAD_COMMAND, STOP_DIVERGED, STOP_LAW_FAULT = 0, 1, 2, 3, 4
"""How :func:`fly_ticks` ended: all ticks flown, the inverter refused, a non-finite command, the
vehicle diverged, the law raised (``fault[0]`` set) or gave a non-finite U."""
U, S, F_HAT, FORCE = OUT_U.start, OUT_S.start, OUT_F_HAT.start, OUT_FORCE.start


@njit(cache=True)
def fly_ticks(k0, k1, first_loops, states, substeps, ref_rows, loops_due,
              law_step, law_params, law_state, outputs, fault,
              inv_params, limits, ua_log, u_log, fhat_log,
              plant_state, held_ua, step0, physics_hz, plant_params, wind_code, stop_distance, counters,
              extra, act, act_state, delay_buf, applied_log, sliding_log, force_log, measured_log,
              sensing, normals, bias, sigma, hold_every, delay_ticks, line, held, estimating, est,
              pred_params, pred_state, lead_params, lead_state, control_dt):
    """Fly control ticks ``k0 .. k1 - 1``.

    Parameters
    ----------
    first_loops : int
        Extra loop bits for tick ``k0`` (the controller's RESTART on its first tick), else 0.
    states : ndarray, shape (n_ctrl * substeps + 1, 12)
        Row ``k * substeps`` holds the state at tick k; rows after it are filled here.
    ref_rows : ndarray, shape (n_ctrl, 10)
        The reference of every tick. ``loops_due`` (n_ctrl,) int: the loop bits of every tick.
    law_step, law_params, law_state, outputs
        The law's compiled step and its arrays (updated in place), :mod:`heli_controller_node.law`.
    fault : ndarray, shape (1,)
        Set non-zero by the caller's hook when the law's step raised (a first-class function
        cannot propagate it): the flight stops at that tick.
    inv_params, limits
        :func:`heli_inverter_node.inverter.invert_clamp`'s model and limits (4, 2).
    ua_log, u_log : ndarray, shape (n_ctrl, 4); fhat_log : ndarray, shape (n_ctrl, 6)
        Filled per tick: the command held, the virtual control, the approximation after the tick.
    plant_state : ndarray, shape (12,)
        The simulator's state (updated in place); ``held_ua`` (4,) its held command.
    step0 : int
        The simulator's physics step index at tick ``k0``.
    counters : ndarray, shape (2,) int64
        ``[ticks done, clamped actuator commands]``, accumulated.
    extra : ndarray, shape ((k1 - k0) * substeps, 3) or (0, 3)
        The turbulence's disturbance of every physics step of these ticks (:func:`rk4_steps`'s ``extra``).
    act, act_state, delay_buf
        The actuators (:func:`rk4_steps`); ``applied_log`` (n_ctrl, 4) gets the applied Ua at each
        tick, ``sliding_log`` (n_ctrl, 6) the sliding variables S, ``force_log`` (n_ctrl, 3) the force
        the position loop demanded before the tilt limiter, ``measured_log`` (n_ctrl, 12) what
        the controller read (the true state without sensors).
    sensing : bool
        Whether the controller reads sensors: then tick k's reading is
        :func:`heli_sim_node.sensors.reading_into` with the next row of ``normals`` on a reading
        tick and the sensor model's ``bias, sigma, hold_every, delay_ticks, line, held``.
    estimating : bool
        Whether the controller reads the estimator (a sensor suite): then tick k's reading is
        :func:`heli_afsmc.engines.sensing.read_estimate` of ``est``, and the sensors sample each
        tick's physics steps into the filter (:func:`~heli_afsmc.engines.sensing.sense_and_fuse`).
    pred_params, pred_state
        The controller's predictor (:mod:`heli_controller_node.predictor`; updated in place).
    lead_params, lead_state, control_dt
        The inverter's lead (:mod:`heli_inverter_node.lead`; updated in place) and the time between
        two commands, s (the stamps' difference, as the inverter node computes it).

    Returns
    -------
    int
        RUNNING, STOP_REFUSED, STOP_BAD_COMMAND, STOP_DIVERGED or STOP_LAW_FAULT (after ``counters[0]`` ticks).
    """
    meas = np.empty(12)
    sensed = np.empty(12)
    meas_ahead = np.empty(12)
    ref_ahead = np.empty(10)
    work = np.empty(RK4_WORK_SIZE)  # the plant's scratch, once per call rather than once per tick
    reading = 0
    no_extra = extra.shape[0] == 0
    for k in range(k0, k1):
        if estimating:
            read_estimate(est, sensed)
        elif sensing:
            row = normals[reading] if reading < normals.shape[0] else held  # the normals are read on reading ticks only
            reading_into(k, states[k * substeps], row, bias, sigma, hold_every, delay_ticks, line, held, sensed)
            if k % hold_every == 0:
                reading += 1
        else:
            for i in range(12):
                sensed[i] = states[k * substeps, i]
        for i in range(12):
            measured_log[k, i] = sensed[i]
        measure(sensed, meas)
        loops = loops_due[k] | (first_loops if k == k0 else 0)
        predict(pred_params, pred_state, meas, ref_rows[k], meas_ahead, ref_ahead)
        law_step(meas_ahead, ref_ahead, loops, law_params, law_state, outputs)
        u = outputs[U:U + 4]
        if fault[0] != 0.0:
            return STOP_LAW_FAULT
        if loops & CONTROL:
            remember(pred_params, pred_state, u)
            cancel_rate_damping(pred_params, meas_ahead, u)
        clamped = invert_clamp(u, inv_params, limits, ua_log[k])
        if clamped == REFUSED:
            return STOP_REFUSED
        clamped |= lead_into(lead_params, lead_state, ua_log[k], control_dt)
        while clamped:
            counters[1] += clamped & 1
            clamped >>= 1
        for i in range(4):
            if not math.isfinite(ua_log[k, i]):
                return STOP_BAD_COMMAND
            held_ua[i] = ua_log[k, i]
        step_k = step0 + (k - k0) * substeps
        applied_now(act, act_state, delay_buf, held_ua, step_k, applied_log[k])
        for i in range(4):
            u_log[k, i] = u[i]
        for i in range(6):
            fhat_log[k, i] = outputs[F_HAT + i]
            sliding_log[k, i] = outputs[S + i]
        for i in range(3):
            force_log[k, i] = outputs[FORCE + i]
        rows = extra if no_extra else extra[(k - k0) * substeps:(k - k0 + 1) * substeps]
        rk4_steps_into(plant_state, held_ua, substeps, step_k, physics_hz, plant_params, wind_code,
                       states[k * substeps + 1:(k + 1) * substeps + 1], rows, act, act_state, delay_buf, work)
        if estimating:
            sense_and_fuse(states, k * substeps, (k + 1) * substeps, est)
        counters[0] += 1
        now = states[(k + 1) * substeps]
        total = 0.0
        for i in range(12):
            total += now[i]
        distance = 0.0  # from the reference, the largest axis
        for i in range(3):
            distance = max(distance, abs(now[i] - ref_rows[k, i]))
        if not math.isfinite(total) or distance > stop_distance:
            return STOP_DIVERGED
    return RUNNING

