"""A vehicle's sensors from the true state: IMU, motion capture, GNSS, magnetometer, barometer.

Pure numpy and numba, seeded. The figures and their sources are in
:mod:`heli_common.scenario` (:class:`~heli_common.scenario.SensorSuite`). Both engines run the
same kernel, :func:`sample_steps`, over the physics steps just integrated:

* the IMU sample of IMU step ``i`` is the mean over its period ``((i-1) E, i E]`` physics steps
  (a delta-angle / delta-velocity IMU): gyro = the mean body rate, accelerometer = the specific
  force ``R_mid^T (dV/dt + g e_z)`` in the body frame, ``R_mid`` the attitude half-way through
  the period by the same strapdown step the estimator takes (so that a noiseless IMU and a
  known start give the estimator the plant's velocity); plus white noise and a random-walk bias;
* an aiding sensor samples the true state at its own rate (physics steps that are whole IMU
  steps) and its reading arrives ``latency`` IMU steps later: each row of ``meas_out`` is
  ``[kind, stamp (IMU step), arrival (IMU step), z (up to 7)]``.

Kinds: :data:`MOCAP` ``z = [p (3) m, q (x, y, z, w)]``, :data:`GNSS` ``z = [p (3) m, v (3) m/s]``
(ENU world), :data:`MAGNETOMETER` ``z = m_body (3) T``, :data:`BAROMETER` ``z = [static pressure Pa]``
(:mod:`heli_common.atmosphere` of the altitude with its errors): the units of the messages they go
out in (:mod:`heli_common.ros.sensor_wire`), so that the wire carries a reading's very numbers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_common.atmosphere import pressure_from_altitude
from heli_common.rotations import quat_exp, quat_multiply, quat_rotation, quaternion_from_euler
from heli_common.scenario import SensorSuite

MOCAP, GNSS, MAGNETOMETER, BAROMETER = 0, 1, 2, 3
UT = 1e-6  # T per uT (the scenario's magnetometer figures are in uT)
KINDS = ("mocap", "gnss", "magnetometer", "barometer")
Z_SIZE = 7
MEAS_COLS = 3 + Z_SIZE
NORMALS_PER_STEP = 32
"""Normals drawn per physics step, used or not: the stream depends on the seed only. Columns:
0-2 gyro noise, 3-5 accel noise, 6-8 gyro walk, 9-11 accel walk, 12-14 mocap position, 15-17 mocap
attitude, 18-20 GNSS position, 21-23 GNSS velocity, 24-26 magnetometer, 27 baro noise, 28 baro drift."""
# cfg layout (see pack_suite)
C_G, C_IMU_EVERY, C_GYRO_SD, C_ACCEL_SD, C_GYRO_WALK, C_ACCEL_WALK = 0, 1, 2, 3, 4, 5
C_KIND = 6  # per kind k: C_KIND + 8 k + [present, every (physics steps), latency (IMU steps), p0, p1, p2, p3, p4]
C_PHYSICS_HZ = C_KIND + 8 * 4
CFG_SIZE = C_PHYSICS_HZ + 1
# sensor state: gyro bias (3), accel bias (3), GNSS Gauss-Markov error (3), baro drift (1)
S_GYRO_BIAS, S_ACCEL_BIAS, S_GNSS_ERR, S_BARO_DRIFT = 0, 3, 6, 9


def _gm_decay(period_s: float, correlation_s: float) -> float:
    """A first-order Gauss-Markov error's factor per sample (0: white)."""
    return 0.0 if correlation_s <= 0.0 else math.exp(-period_s / correlation_s)


def pack_suite(suite: SensorSuite, physics_hz: int, g: float) -> np.ndarray:
    """The suite's figures as the kernel's ``cfg`` (CFG_SIZE,): per-sample sigmas, rates in physics
    steps, latencies in IMU steps."""
    cfg = np.zeros(CFG_SIZE)
    imu = suite.imu
    dt = 1.0 / imu.rate_hz
    cfg[C_G] = g
    cfg[C_PHYSICS_HZ] = physics_hz
    cfg[C_IMU_EVERY] = physics_hz // imu.rate_hz
    cfg[C_GYRO_SD] = imu.gyro_noise_density * math.sqrt(imu.rate_hz)
    cfg[C_ACCEL_SD] = imu.accel_noise_density * math.sqrt(imu.rate_hz)
    cfg[C_GYRO_WALK] = imu.gyro_bias_walk * math.sqrt(dt)
    cfg[C_ACCEL_WALK] = imu.accel_bias_walk * math.sqrt(dt)
    for k, name in enumerate(KINDS):
        s = getattr(suite, name)
        if s is None:
            continue
        base = C_KIND + 8 * k
        cfg[base:base + 3] = 1.0, physics_hz // s.rate_hz, round(s.latency_s * imu.rate_hz)
        if k == MOCAP:
            cfg[base + 3:base + 5] = s.position_sigma_m, s.attitude_sigma_rad
        elif k == GNSS:
            cfg[base + 3:base + 7] = s.horizontal_sigma_m, s.vertical_sigma_m, _gm_decay(1.0 / s.rate_hz, s.correlation_s), \
                s.velocity_sigma_mps
        elif k == MAGNETOMETER:
            cfg[base + 3] = s.sigma_ut * UT
            cfg[base + 4:base + 7] = np.multiply(s.field_ut, UT)
        else:
            cfg[base + 3:base + 6] = s.sigma_m, s.drift_sigma_m, _gm_decay(1.0 / s.rate_hz, s.correlation_s)
    return cfg


class SuiteSensors:
    """The sensors of a suite over one flight: figures, error states and the seeded generator.

    Parameters
    ----------
    suite : SensorSuite
    physics_hz : int
        The plant's step rate (the sampling grid).
    g : float
        Gravity, m/s^2 (the plant's).
    rng : numpy.random.Generator or None
        Default ``np.random.default_rng(suite.seed)``.
    """

    def __init__(self, suite: SensorSuite, physics_hz: int, g: float, rng: np.random.Generator | None = None) -> None:
        self.suite = suite
        self.rng = np.random.default_rng(suite.seed) if rng is None else rng
        self.cfg = pack_suite(suite, physics_hz, g)
        self.state = np.zeros(10)
        start = self.rng.standard_normal(16)  # turn-on biases and the correlated errors' first values
        self.state[S_GYRO_BIAS:S_GYRO_BIAS + 3] = suite.imu.gyro_bias_sigma * start[0:3]
        self.state[S_ACCEL_BIAS:S_ACCEL_BIAS + 3] = suite.imu.accel_bias_sigma * start[3:6]
        if suite.gnss is not None:
            g_ = suite.gnss
            self.state[S_GNSS_ERR:S_GNSS_ERR + 3] = (0.0 if g_.correlation_s <= 0 else 1.0) * start[6:9] * \
                np.array([g_.horizontal_sigma_m, g_.horizontal_sigma_m, g_.vertical_sigma_m])
        if suite.barometer is not None:
            self.state[S_BARO_DRIFT] = suite.barometer.drift_sigma_m * start[9]
        self.max_rows = 0

    def normals(self, steps: int) -> np.ndarray:
        """The normals (steps, NORMALS_PER_STEP) of the next ``steps`` physics steps."""
        return self.rng.standard_normal((steps, NORMALS_PER_STEP))

    def outboxes(self, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``imu_out`` (steps, 7), ``meas_out`` (4 steps, MEAS_COLS), ``counts`` (2,) int64 for
        :func:`sample_steps` over up to ``steps`` physics steps."""
        return np.zeros((steps, 7)), np.zeros((4 * steps, MEAS_COLS)), np.zeros(2, dtype=np.int64)

    def sample(self, window: np.ndarray, j0: int) -> tuple[np.ndarray, np.ndarray]:
        """Sample over the physics steps ``j0 + 1 .. j0 + len(window) - 1``, ``window[i]`` the state
        at step ``j0 + i`` (``j0`` and the steps whole IMU periods): the IMU rows and the
        measurement rows, copies (the plant node's step; the offline loop calls :func:`sample_steps` itself)."""
        steps = len(window) - 1
        every = int(self.cfg[C_IMU_EVERY])
        if j0 % every or steps % every:
            raise ValueError(f"sensors: physics steps {j0 + 1}..{j0 + steps} are not whole IMU periods ({every} steps)")
        imu_out, meas_out, counts = self.outboxes(steps)
        sample_steps(window, j0, j0 + steps, self.cfg, self.state, self.normals(steps), j0 + 1, imu_out, meas_out, counts, j0)
        return imu_out[:counts[0]].copy(), meas_out[:counts[1]].copy()


class ArrivalLine:
    """Readings on their way: each is held from its sampling until its arrival (the sensor's
    latency, column 2 of a measurement row), when the plant publishes it, stamped when it was sampled."""

    def __init__(self) -> None:
        self._rows: list[np.ndarray] = []

    def put(self, rows: np.ndarray) -> None:
        self._rows.extend(rows)

    def arrived(self, imu_step: int) -> list[np.ndarray]:
        """The readings that have arrived by ``imu_step``, in the order they were sampled; they leave the line."""
        due = [r for r in self._rows if r[2] <= imu_step]
        self._rows = [r for r in self._rows if r[2] > imu_step]
        return due


@njit(cache=True)
def sample_steps(states, j0, j1, cfg, sstate, normals, n0, imu_out, meas_out, counts, s0):
    """Sample the sensors over physics steps ``j0 + 1 .. j1`` (``states[j - s0]`` the state at step j).

    ``normals`` row ``j - n0`` is step j's. Writes ``counts[0]`` IMU rows ``[imu step, gyro (3),
    accel (3)]`` into ``imu_out`` and ``counts[1]`` measurement rows into ``meas_out``; updates the
    biases and correlated errors in ``sstate``."""
    counts[0] = 0
    counts[1] = 0
    every = int(cfg[C_IMU_EVERY])  # physics steps per IMU step
    dt = every / cfg[C_PHYSICS_HZ]  # s per IMU step
    q_a = np.empty(4)
    dq = np.empty(4)
    q_mid = np.empty(4)
    r = np.empty((3, 3))
    for j in range(j0 + 1, j1 + 1):
        n = normals[j - n0]
        if j % every == 0:
            ja = j - every
            a = states[ja - s0]
            b = states[j - s0]
            w = np.zeros(3)
            for m in range(ja - s0, j - s0):  # trapezoid mean of the body rates over the period
                for i in range(3):
                    w[i] += 0.5 * (states[m, 9 + i] + states[m + 1, 9 + i]) / every
            x, y, z, ww = quaternion_from_euler(a[6], a[7], a[8])
            q_a[0], q_a[1], q_a[2], q_a[3] = x, y, z, ww
            quat_exp(0.5 * w[0] * dt, 0.5 * w[1] * dt, 0.5 * w[2] * dt, dq)
            quat_multiply(q_a, dq, q_mid)
            quat_rotation(q_mid, r)
            f_w = np.empty(3)
            for i in range(3):
                f_w[i] = (b[3 + i] - a[3 + i]) / dt
            f_w[2] += cfg[C_G]
            row = imu_out[counts[0]]
            row[0] = j // every
            for i in range(3):
                sstate[S_GYRO_BIAS + i] += cfg[C_GYRO_WALK] * n[6 + i]
                sstate[S_ACCEL_BIAS + i] += cfg[C_ACCEL_WALK] * n[9 + i]
                row[1 + i] = w[i] + sstate[S_GYRO_BIAS + i] + cfg[C_GYRO_SD] * n[i]
                row[4 + i] = r[0, i] * f_w[0] + r[1, i] * f_w[1] + r[2, i] * f_w[2] + sstate[S_ACCEL_BIAS + i] + cfg[C_ACCEL_SD] * n[3 + i]
            counts[0] += 1
        for k in range(4):
            base = C_KIND + 8 * k
            if cfg[base] == 0.0 or j % int(cfg[base + 1]) != 0:
                continue
            s = states[j - s0]
            row = meas_out[counts[1]]
            row[0] = k
            row[1] = j // every
            row[2] = j // every + cfg[base + 2]
            for i in range(Z_SIZE):
                row[3 + i] = 0.0
            z = row[3:]
            if k == MOCAP:
                x, y, zz, ww = quaternion_from_euler(s[6], s[7], s[8])
                q_a[0], q_a[1], q_a[2], q_a[3] = x, y, zz, ww
                sd = cfg[base + 4]
                quat_exp(sd * n[15], sd * n[16], sd * n[17], dq)
                quat_multiply(q_a, dq, q_mid)
                for i in range(3):
                    z[i] = s[i] + cfg[base + 3] * n[12 + i]
                for i in range(4):
                    z[3 + i] = q_mid[i]
            elif k == GNSS:
                phi = cfg[base + 5]
                drive = math.sqrt(1.0 - phi * phi)
                for i in range(3):
                    sd = cfg[base + 3] if i < 2 else cfg[base + 4]
                    sstate[S_GNSS_ERR + i] = phi * sstate[S_GNSS_ERR + i] + drive * sd * n[18 + i]
                    z[i] = s[i] + sstate[S_GNSS_ERR + i]
                    z[3 + i] = s[3 + i] + cfg[base + 6] * n[21 + i]
            elif k == MAGNETOMETER:
                x, y, zz, ww = quaternion_from_euler(s[6], s[7], s[8])
                q_a[0], q_a[1], q_a[2], q_a[3] = x, y, zz, ww
                quat_rotation(q_a, r)
                for i in range(3):  # R^T field + noise
                    z[i] = r[0, i] * cfg[base + 4] + r[1, i] * cfg[base + 5] + r[2, i] * cfg[base + 6] + cfg[base + 3] * n[24 + i]
            else:
                phi = cfg[base + 5]
                sstate[S_BARO_DRIFT] = phi * sstate[S_BARO_DRIFT] + math.sqrt(1.0 - phi * phi) * cfg[base + 4] * n[28]
                z[0] = pressure_from_altitude(s[2] + sstate[S_BARO_DRIFT] + cfg[base + 3] * n[27])
            counts[1] += 1
