"""The offline engine's sensing step, compiled: the plant's sensor suite feeding the estimator.

Per control tick the compiled loop (:mod:`heli_afsmc.engines.loop`) reads the estimate
(:func:`read_estimate`) where it would read the true state, and after integrating the tick's
physics steps samples the sensors over them and hands every IMU sample and reading to the
filter (:func:`sense_and_fuse`): :func:`heli_sim_node.sensor_suite.sample_steps` and the kernels
of :mod:`heli_estimator_node.ekf`, the very ones the nodes call.

``est`` is one tuple ``(scfg, sstate, normals, n0, imu_out, meas_out, counts, ecfg, nom, P, ring,
queue, ist, eout)``: the sensors' figures and error states, this chunk's normals (row ``j - n0``
for physics step j), the outboxes, and the filter's arrays (:meth:`Estimator.kernel_arguments`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from heli_estimator_node.ekf import IST_SIZE, Estimator, estimate, push_imu, push_measurement
from heli_sim_node.sensor_suite import CFG_SIZE, MEAS_COLS, NORMALS_PER_STEP, SuiteSensors, sample_steps


def sensing_arguments(sensors: SuiteSensors, estimator: Estimator, normals: np.ndarray, n0: int, substeps: int) -> tuple:
    """``est`` for a chunk whose physics steps start after ``n0 - 1``."""
    imu_out, meas_out, counts = sensors.outboxes(substeps)
    return (sensors.cfg, sensors.state, normals, n0, imu_out, meas_out, counts) + estimator.kernel_arguments()


def no_sensing_arguments() -> tuple:
    """An ``est`` of the same types for a flight without a suite (never read)."""
    return (np.zeros(CFG_SIZE), np.zeros(10), np.zeros((0, NORMALS_PER_STEP)), 0, np.zeros((1, 7)), np.zeros((1, MEAS_COLS)),
            np.zeros(2, dtype=np.int64), np.zeros(1), np.zeros(32), np.zeros((15, 15)), np.zeros((1, 7)),
            np.zeros((1, MEAS_COLS)), np.zeros(IST_SIZE, dtype=np.int64), np.zeros(12))


@njit(cache=True)
def read_estimate(est, out):
    """``out`` (12,) <- the estimate at the newest IMU sample, in the plant's state layout."""
    estimate(est[7], est[8], est[9], est[10], est[11], est[12], est[13])
    for i in range(12):
        out[i] = est[13][i]


@njit(cache=True)
def sense_and_fuse(states, j0, j1, est):
    """Sample the sensors over physics steps ``j0 + 1 .. j1`` and queue everything for the filter."""
    imu_out, meas_out, counts = est[4], est[5], est[6]
    sample_steps(states, j0, j1, est[0], est[1], est[2], est[3], imu_out, meas_out, counts, 0)
    for r in range(counts[0]):
        push_imu(est[10], est[12], imu_out[r])
    for r in range(counts[1]):
        push_measurement(est[11], est[12], meas_out[r])
