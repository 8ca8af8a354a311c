"""The estimator's core: an error-state EKF driven by the IMU, fusing delayed fixes at their stamps.

Pure numpy and numba (no ROS); the offline engine's compiled loop and ``heli_estimator_node``
call the same kernels.

Nominal state (16,): world position (3) m, world velocity (3) m/s (ENU, z up), attitude
quaternion (x, y, z, w) body -> world, gyro bias (3) rad/s, accelerometer bias (3) m/s^2. Error
state (15,): ``[dp, dv, dtheta, dbg, dba]`` with ``q = q_hat * exp(dtheta)`` (a body-frame
rotation error), covariance ``P`` (15, 15). ``nom`` (32,) holds the state at the horizon (0:16)
and at the newest IMU sample (16:32, the output).

Propagation, per IMU sample (the mean rate ``w`` and specific force ``f`` over the period ``dt``,
bias-corrected): ``q_mid = q exp(w dt / 2)``, ``a = R(q_mid) f - g e_z``,
``p += v dt + a dt^2 / 2``, ``v += a dt``, ``q = q exp(w dt)``; ``P = F P F^T + Q`` with
``F = I + A dt``, ``A[dp, dv] = I``, ``A[dv, dtheta] = -R [f]x``, ``A[dv, dba] = -R``,
``A[dtheta, dtheta] = -[w]x``, ``A[dtheta, dbg] = -I``.

Delays, exact: the filter runs at a *horizon* ``H`` IMU steps behind the newest IMU sample, ``H``
the largest latency of the suite (the scheme of PX4's EKF2). A measurement stamped ``s`` is fused
when the horizon reaches ``s`` (all readings stamped ``s`` have arrived by then), so each fix is
fused on the state at its own stamp, in stamp order; the estimate at "now" is the horizon's state
carried forward through the buffered IMU samples (the replay). The replay runs after a fusion
only: without one the horizon moves by the same nominal steps the output took, so the output is
carried on by the newest samples alone (the same numbers). A reading older than the horizon
(a latency beyond ``H``) is refused and counted.

Gate: a reading with a non-finite component, or whose normalised innovation squared exceeds the
chi-square quantile :data:`GATE_PROBABILITY` of its dimension, is refused and counted. Correlated
sensor errors (GNSS Gauss-Markov, baro drift) are fused as white with their stationary variance
(no error states for them): the filter is consistent for white errors only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_common.atmosphere import altitude_from_pressure
from heli_common.rotations import euler_from_quaternion, quat_exp, quat_multiply, quat_rotation, quaternion_from_euler
from heli_common.scenario import SensorSuite

GATE_PROBABILITY = 0.9999
"""The chi-square gate passes this fraction of consistent readings (1 in 10 000 refused)."""
MOCAP, GNSS, MAGNETOMETER, BAROMETER = 0, 1, 2, 3  # heli_sim_node.sensor_suite's kinds
UT = 1e-6  # T per uT: the magnetometer's readings are in T, the scenario's figures in uT
KINDS = ("mocap", "gnss", "magnetometer", "barometer")
DIMS = (6, 6, 3, 1)
QUEUE_ROWS = 256
MEAS_COLS = 10  # [kind, stamp, arrival, z (7)]
# ecfg layout
E_DT, E_G, E_GYRO_VAR, E_ACCEL_VAR, E_GYRO_WALK_VAR, E_ACCEL_WALK_VAR, E_HORIZON = 0, 1, 2, 3, 4, 5, 6
E_KIND = 8  # per kind k: E_KIND + 12 k + [present, dim, gate, var (6), field (3)]
ECFG_SIZE = E_KIND + 12 * 4
# ist (int64) layout
I_HORIZON, I_NOW, I_IMU_BAD, I_LATE = 0, 1, 2, 3
I_ACCEPTED, I_GATED, I_NONFINITE = 4, 8, 12  # + kind
I_OUT_STEP = 16  # the IMU step of the output state
IST_SIZE = 17
# initial uncertainty: the vehicle starts at rest on a surveyed pad (an assumption)
INITIAL_POSITION_SIGMA_M = 0.01
INITIAL_VELOCITY_SIGMA_MPS = 0.01
INITIAL_ATTITUDE_SIGMA_RAD = math.radians(0.5)


def chi2_quantile(p: float, dof: int) -> float:
    """The ``p`` quantile of the chi-square distribution with ``dof`` degrees of freedom (bisection
    on the regularised lower incomplete gamma function, by its series: exact to about 1e-12)."""
    a = 0.5 * dof

    def cdf(x: float) -> float:
        if x <= 0.0:
            return 0.0
        t = 0.5 * x
        term = total = 1.0 / a
        n = 1
        while term > 1e-17 * total:
            term *= t / (a + n)
            total += term
            n += 1
        return math.exp(a * math.log(t) - t - math.lgamma(a)) * total

    lo, hi = 0.0, 10.0 * dof + 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cdf(mid) < p else (lo, mid)
    return 0.5 * (lo + hi)


def pack_estimator(suite: SensorSuite, g: float) -> np.ndarray:
    """The filter's figures (ECFG_SIZE,) from the suite's: the filter knows its sensors' noise."""
    imu = suite.imu
    dt = 1.0 / imu.rate_hz
    e = np.zeros(ECFG_SIZE)
    e[E_DT], e[E_G] = dt, g
    e[E_GYRO_VAR] = (imu.gyro_noise_density * math.sqrt(imu.rate_hz) * dt) ** 2
    e[E_ACCEL_VAR] = (imu.accel_noise_density * math.sqrt(imu.rate_hz) * dt) ** 2
    e[E_GYRO_WALK_VAR] = imu.gyro_bias_walk ** 2 * dt
    e[E_ACCEL_WALK_VAR] = imu.accel_bias_walk ** 2 * dt
    e[E_HORIZON] = round(suite.max_latency_s() * imu.rate_hz)
    for k, name in enumerate(KINDS):
        s = getattr(suite, name)
        if s is None:
            continue
        base = E_KIND + 12 * k
        e[base:base + 3] = 1.0, DIMS[k], chi2_quantile(GATE_PROBABILITY, DIMS[k])
        if k == MOCAP:
            var = [s.position_sigma_m ** 2] * 3 + [s.attitude_sigma_rad ** 2] * 3
        elif k == GNSS:
            var = [s.horizontal_sigma_m ** 2] * 2 + [s.vertical_sigma_m ** 2] + [s.velocity_sigma_mps ** 2] * 3
        elif k == MAGNETOMETER:  # in T, the reading's unit
            var = [(s.sigma_ut * UT) ** 2] * 3
            e[base + 9:base + 12] = np.multiply(s.field_ut, UT)
        else:
            var = [s.sigma_m ** 2 + s.drift_sigma_m ** 2]
        e[base + 3:base + 3 + len(var)] = var
    return e


class Estimator:
    """One filter's arrays, for a Python caller (the node, tests) or a compiled one (:meth:`kernel_arguments`).

    Parameters
    ----------
    suite : SensorSuite
    g : float
        Gravity, m/s^2.
    state0 : ndarray, shape (12,)
        The plant state the vehicle starts in (at rest on its pad): the filter starts there.
    """

    def __init__(self, suite: SensorSuite, g: float, state0: np.ndarray) -> None:
        self.ecfg = pack_estimator(suite, g)
        self.nom = np.zeros(32)
        self.nom[0:6] = state0[0:6]
        self.nom[6:10] = quaternion_from_euler(state0[6], state0[7], state0[8])
        self.nom[16:32] = self.nom[0:16]
        self.P = np.diag(np.concatenate([np.full(3, INITIAL_POSITION_SIGMA_M ** 2), np.full(3, INITIAL_VELOCITY_SIGMA_MPS ** 2),
                                         np.full(3, INITIAL_ATTITUDE_SIGMA_RAD ** 2), np.full(3, suite.imu.gyro_bias_sigma ** 2),
                                         np.full(3, suite.imu.accel_bias_sigma ** 2)]))
        horizon = int(self.ecfg[E_HORIZON])
        self.ring = np.zeros((horizon + 2, 7))
        self.ring[:, 0] = -1.0
        self.queue = np.full((QUEUE_ROWS, MEAS_COLS), -1.0)
        self.ist = np.zeros(IST_SIZE, dtype=np.int64)
        self.out = np.empty(12)
        self.out[:] = state0

    def kernel_arguments(self) -> tuple:
        """``(ecfg, nom, P, ring, queue, ist, out)``, updated in place by the kernels."""
        return self.ecfg, self.nom, self.P, self.ring, self.queue, self.ist, self.out

    def push_imu(self, row: np.ndarray) -> None:
        push_imu(self.ring, self.ist, row)

    def push_measurement(self, row: np.ndarray) -> None:
        push_measurement(self.queue, self.ist, row)

    def estimate(self) -> np.ndarray:
        """The plant-layout state (12,) at the newest IMU sample (a copy)."""
        estimate(self.ecfg, self.nom, self.P, self.ring, self.queue, self.ist, self.out)
        return self.out.copy()

    def counters(self) -> dict[str, int]:
        """Readings fused and refused: per kind accepted / gated / non-finite, late, bad IMU samples."""
        d = {"imu_nonfinite": int(self.ist[I_IMU_BAD]), "late": int(self.ist[I_LATE])}
        for k, name in enumerate(KINDS):
            d |= {f"{name}_accepted": int(self.ist[I_ACCEPTED + k]), f"{name}_gated": int(self.ist[I_GATED + k]),
                  f"{name}_nonfinite": int(self.ist[I_NONFINITE + k])}
        return d


# -- kernels ----------------------------------------------------------------------------------

@njit(cache=True)
def push_imu(ring, ist, row):
    """Buffer an IMU sample ``[imu step, gyro (3) rad/s, accel (3) m/s^2]``; steps come in order.
    A non-finite sample is replaced by the previous one (counted): the strapdown cannot skip a period."""
    step = int(row[0])
    slot = ring[step % ring.shape[0]]
    prev = ring[(step - 1) % ring.shape[0]]
    finite = True
    for i in range(1, 7):
        if not math.isfinite(row[i]):
            finite = False
    slot[0] = step
    for i in range(1, 7):
        slot[i] = row[i] if finite else (prev[i] if prev[0] == step - 1 else 0.0)
    if not finite:
        ist[I_IMU_BAD] += 1
    ist[I_NOW] = step


@njit(cache=True)
def push_measurement(queue, ist, row):
    """Queue a reading ``[kind, stamp, arrival, z (7)]`` until the horizon reaches its stamp."""
    for r in range(queue.shape[0]):
        if queue[r, 0] < 0.0:
            for i in range(queue.shape[1]):
                queue[r, i] = row[i]
            return
    ist[I_LATE] += 1  # no room: a reading lost, counted with the late ones


@njit(cache=True)
def estimate(ecfg, nom, P, ring, queue, ist, out):
    """Advance the horizon to ``now - H`` (fusing each reading at its stamp) and write the state
    at ``now`` (the newest IMU step) into ``out`` (12,) in the plant's layout."""
    now = ist[I_NOW]
    target = max(ist[I_HORIZON], now - int(ecfg[E_HORIZON]))
    h = ist[I_HORIZON]
    horizon = nom[0:16]
    fused = False
    while True:
        fused |= _fuse_stamp(ecfg, horizon, P, queue, ist, h, now)
        if h >= target:
            break
        _propagate(ecfg, horizon, P, ring[(h + 1) % ring.shape[0]], True)
        h += 1
    ist[I_HORIZON] = h
    x = nom[16:32]
    if fused:  # replay from the horizon
        x[:] = horizon
        ist[I_OUT_STEP] = h
    for step in range(ist[I_OUT_STEP] + 1, now + 1):
        _propagate(ecfg, x, P, ring[step % ring.shape[0]], False)
    ist[I_OUT_STEP] = max(ist[I_OUT_STEP], now)
    out[0:6] = x[0:6]
    out[6], out[7], out[8] = euler_from_quaternion(x[6], x[7], x[8], x[9])
    last = ring[now % ring.shape[0]]
    for i in range(3):
        out[9 + i] = (last[1 + i] - x[10 + i]) if last[0] == now and now > 0 else out[9 + i]


@njit(cache=True)
def _fuse_stamp(ecfg, nom, P, queue, ist, h, now):
    """Fuse every queued reading stamped ``h`` in the order of their kinds (MOCAP, GNSS,
    MAGNETOMETER, BAROMETER; one kind's in queue order), whenever each arrived: the same
    sequence in every engine; refuse older ones. Returns whether the state changed."""
    fused = False
    at = np.empty(queue.shape[0], dtype=np.int64)
    n = 0
    for r in range(queue.shape[0]):
        kind = int(queue[r, 0])
        if kind < 0:
            continue
        stamp = int(queue[r, 1])
        if stamp < h:
            ist[I_LATE] += 1
            queue[r, 0] = -1.0
        elif stamp == h and queue[r, 2] <= now:
            j = n  # insertion by kind, stable
            while j > 0 and queue[at[j - 1], 0] > queue[r, 0]:
                at[j] = at[j - 1]
                j -= 1
            at[j] = r
            n += 1
    for i in range(n):
        fused |= _fuse(ecfg, nom, P, queue[at[i]], ist)
        queue[at[i], 0] = -1.0
    return fused


@njit(cache=True)
def _propagate(ecfg, nom, P, sample, with_covariance):
    dt = ecfg[E_DT]
    w = np.empty(3)
    f = np.empty(3)
    for i in range(3):
        w[i] = sample[1 + i] - nom[10 + i]
        f[i] = sample[4 + i] - nom[13 + i]
    q = nom[6:10].copy()
    dq = np.empty(4)
    q_mid = np.empty(4)
    r = np.empty((3, 3))
    quat_exp(0.5 * w[0] * dt, 0.5 * w[1] * dt, 0.5 * w[2] * dt, dq)
    quat_multiply(q, dq, q_mid)
    quat_rotation(q_mid, r)
    a = np.empty(3)
    for i in range(3):
        a[i] = r[i, 0] * f[0] + r[i, 1] * f[1] + r[i, 2] * f[2]
    a[2] -= ecfg[E_G]
    for i in range(3):
        nom[i] += nom[3 + i] * dt + 0.5 * a[i] * dt * dt
        nom[3 + i] += a[i] * dt
    quat_exp(w[0] * dt, w[1] * dt, w[2] * dt, dq)
    quat_multiply(q, dq, q_mid)
    norm = math.sqrt(q_mid[0] ** 2 + q_mid[1] ** 2 + q_mid[2] ** 2 + q_mid[3] ** 2)
    for i in range(4):
        nom[6 + i] = q_mid[i] / norm
    if not with_covariance:
        return
    # F = I + A dt, stored by its non-zeros per row: cols[i, :n[i]], vals[i, :n[i]]
    cols = np.zeros((15, 7), dtype=np.int64)
    vals = np.zeros((15, 7))
    n = np.ones(15, dtype=np.int64)
    for i in range(15):
        cols[i, 0], vals[i, 0] = i, 1.0
    for i in range(3):
        cols[i, 1], vals[i, 1], n[i] = 3 + i, dt, 2  # dp' = dv
        # dv' = -R [f]x dtheta - R dba
        for j in range(3):
            c1 = (j + 1) % 3
            c2 = (j + 2) % 3
            # (R [f]x)[i, j] = sum_m R[i, m] [f]x[m, j]; [f]x[c1, j] = f[c2], [f]x[c2, j] = -f[c1]
            rfx = r[i, c1] * f[c2] - r[i, c2] * f[c1]
            cols[3 + i, 1 + j], vals[3 + i, 1 + j] = 6 + j, -rfx * dt
            cols[3 + i, 4 + j], vals[3 + i, 4 + j] = 12 + j, -r[i, j] * dt
        n[3 + i] = 7
        # dtheta' = -[w]x dtheta - dbg
        k = 1
        for j in range(3):
            if j != i:
                wx = -w[3 - i - j] if (j - i) % 3 == 1 else w[3 - i - j]  # [w]x[i, j]
                cols[6 + i, k], vals[6 + i, k] = 6 + j, -wx * dt
                k += 1
        cols[6 + i, k], vals[6 + i, k] = 9 + i, -dt
        n[6 + i] = k + 1
    FP = np.empty((15, 15))
    for i in range(15):
        for j in range(15):
            acc = 0.0
            for t in range(n[i]):
                acc += vals[i, t] * P[cols[i, t], j]
            FP[i, j] = acc
    for i in range(15):
        for j in range(i, 15):
            acc = 0.0
            for t in range(n[j]):
                acc += FP[i, cols[j, t]] * vals[j, t]
            P[i, j] = acc
            P[j, i] = acc
    for i in range(3):
        P[3 + i, 3 + i] += ecfg[E_ACCEL_VAR]
        P[6 + i, 6 + i] += ecfg[E_GYRO_VAR]
        P[9 + i, 9 + i] += ecfg[E_GYRO_WALK_VAR]
        P[12 + i, 12 + i] += ecfg[E_ACCEL_WALK_VAR]


@njit(cache=True)
def _fuse(ecfg, nom, P, row, ist):
    kind = int(row[0])
    base = E_KIND + 12 * kind
    if ecfg[base] == 0.0:
        return False
    m = int(ecfg[base + 1])
    z = row[3:]
    for i in range(m + (1 if kind == MOCAP else 0)):
        if not math.isfinite(z[i]):
            ist[I_NONFINITE + kind] += 1
            return False
    H = np.zeros((m, 15))
    y = np.empty(m)
    if kind == MOCAP:
        q = nom[6:10]
        qi = np.array([-q[0], -q[1], -q[2], q[3]])
        dq = np.empty(4)
        quat_multiply(qi, z[3:7], dq)
        sign = 1.0 if dq[3] >= 0.0 else -1.0
        for i in range(3):
            y[i] = z[i] - nom[i]
            y[3 + i] = 2.0 * sign * dq[i]
            H[i, i] = 1.0
            H[3 + i, 6 + i] = 1.0
    elif kind == GNSS:
        for i in range(6):
            y[i] = z[i] - nom[i]
            H[i, i] = 1.0
    elif kind == MAGNETOMETER:
        r = np.empty((3, 3))
        quat_rotation(nom[6:10], r)
        hb = np.empty(3)
        for i in range(3):
            hb[i] = r[0, i] * ecfg[base + 9] + r[1, i] * ecfg[base + 10] + r[2, i] * ecfg[base + 11]
            y[i] = z[i] - hb[i]
        # d(R^T m)/d dtheta = [R^T m]x
        H[0, 7], H[0, 8] = -hb[2], hb[1]
        H[1, 6], H[1, 8] = hb[2], -hb[0]
        H[2, 6], H[2, 7] = -hb[1], hb[0]
    else:  # the altitude of the static pressure read
        y[0] = altitude_from_pressure(z[0]) - nom[2]
        H[0, 2] = 1.0
    # S = H P H^T + R, PHt = P H^T
    PHt = np.zeros((15, m))
    for i in range(15):
        for j in range(m):
            acc = 0.0
            for k in range(15):
                acc += P[i, k] * H[j, k]
            PHt[i, j] = acc
    S = np.zeros((m, m))
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for k in range(15):
                acc += H[i, k] * PHt[k, j]
            S[i, j] = acc
        S[i, i] += ecfg[base + 3 + i]
    L = _cholesky(S)
    sy = _chol_solve(L, y)
    nis = 0.0
    for i in range(m):
        nis += y[i] * sy[i]
    if not nis <= ecfg[base + 2]:  # also refuses a NaN NIS
        ist[I_GATED + kind] += 1
        return False
    K = np.empty((15, m))  # K = PHt S^-1, row by row (S symmetric)
    for i in range(15):
        K[i] = _chol_solve(L, PHt[i].copy())
    dx = np.zeros(15)
    for i in range(15):
        for j in range(m):
            dx[i] += K[i, j] * y[j]
    for i in range(6):
        nom[i] += dx[i]
    dq = np.empty(4)
    qn = np.empty(4)
    quat_exp(dx[6], dx[7], dx[8], dq)
    quat_multiply(nom[6:10].copy(), dq, qn)
    norm = math.sqrt(qn[0] ** 2 + qn[1] ** 2 + qn[2] ** 2 + qn[3] ** 2)
    for i in range(4):
        nom[6 + i] = qn[i] / norm
    for i in range(9, 15):
        nom[i + 1] += dx[i]
    # P <- P - K (P H^T)^T (= (I - K H) P for the optimal gain), kept symmetric
    for i in range(15):
        for j in range(i, 15):
            acc = 0.0
            for k in range(m):
                acc += K[i, k] * PHt[j, k]
            v = 0.5 * ((P[i, j] - acc) + (P[j, i] - acc))
            P[i, j] = v
            P[j, i] = v
    ist[I_ACCEPTED + kind] += 1
    return True


@njit(cache=True)
def _cholesky(S):
    m = S.shape[0]
    L = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            acc = S[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(acc) if acc > 0.0 else math.nan
            else:
                L[i, j] = acc / L[j, j]
    return L


@njit(cache=True)
def _chol_solve(L, b):
    m = L.shape[0]
    x = b.copy()
    for i in range(m):
        for k in range(i):
            x[i] -= L[i, k] * x[k]
        x[i] /= L[i, i]
    for i in range(m - 1, -1, -1):
        for k in range(i + 1, m):
            x[i] -= L[k, i] * x[k]
        x[i] /= L[i, i]
    return x
