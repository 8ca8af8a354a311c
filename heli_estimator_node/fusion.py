"""The estimator node's ticks, pure: which control tick can be estimated, from sensor messages and
``/clock`` that arrive in any order, and the estimate of each tick with its covariances.

Per control tick ``k`` the plant publishes ``/clock`` at ``t_k`` together with the IMU samples
of the tick just integrated (IMU steps ``(k - 1) m + 1 .. k m``, ``m`` IMU steps per control
tick) and the readings that arrived during it (a reading sampled at IMU step ``s`` by a sensor of
latency ``L`` steps arrives at ``s + L``: in tick ``ceil((s + L) / m)``). Tick ``k`` is estimated
once its clock has come and every one of those is in (the suite's rates and latencies say which
readings are due), or once a later tick's clock has come (a reading that is missing then is
fused when it comes, if the filter's horizon has not passed its stamp). Estimating tick ``k`` is
what the offline engine does between the tick's physics and its control law
(:mod:`heli_afsmc.engines.sensing`): every IMU sample in step order, every reading (arrived by
the end of the tick), then the estimate at the newest IMU sample. The filter fuses a stamp's
readings in the order of their kinds whenever they were queued, so the same readings give the
same numbers in both engines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from heli_common.rates import Rates
from heli_common.rotations import quat_rotation, quaternion_from_euler
from heli_common.scenario import SensorSuite
from heli_estimator_node.ekf import MEAS_COLS, Estimator

Z_SIZE = MEAS_COLS - 3
IMU_KIND = -1  # the key of an IMU sample beside the aiding sensors' kinds (0 ..)


@dataclass(frozen=True)
class TickEstimate:
    """The estimate of tick ``k``: the state (12,) in the plant's layout at the newest IMU sample,
    the pose covariance (6, 6) over position and rotation about the world axes, and the twist
    covariance (6, 6) over world velocity and body rates (both at the filter's fusion horizon)."""

    k: int
    state: np.ndarray
    quaternion: np.ndarray
    pose_covariance: np.ndarray
    twist_covariance: np.ndarray

    def body_twist(self) -> tuple[np.ndarray, np.ndarray]:
        """The velocity in the body frame (3,) and the covariance (6, 6) of (body velocity, body rates)."""
        r = rotation(self.quaternion)
        t = np.zeros((6, 6))
        t[:3, :3], t[3:, 3:] = r.T, np.eye(3)
        return r.T @ self.state[3:6], t @ self.twist_covariance @ t.T


class Repeat(Enum):
    """The plant repeated the step of the last estimated tick: publish its estimate again."""

    LAST = "last"


def rotation(q: np.ndarray) -> np.ndarray:
    r = np.empty((3, 3))
    quat_rotation(np.ascontiguousarray(q, dtype=float), r)
    return r


class FusionTicks:
    """Collects a suite's sensor messages per control tick and runs the filter tick by tick.

    Parameters
    ----------
    suite : SensorSuite
    rates : Rates
        The control rate (a divisor of the IMU's).
    g : float
        Gravity, m/s^2 (the filter's model).
    state0 : ndarray, shape (12,)
        The state the vehicle starts in (the filter starts there).
    """

    def __init__(self, suite: SensorSuite, rates: Rates, g: float, state0: np.ndarray) -> None:
        self.estimator = Estimator(suite, g, state0)
        imu_hz = suite.imu.rate_hz
        self.per_tick = imu_hz // rates.control_hz
        self.gyro_var = suite.imu.gyro_noise_density ** 2 * imu_hz
        self.schedule = [(kind, imu_hz // s.rate_hz, round(s.latency_s * imu_hz))
                         for kind, s in ((k, getattr(suite, n)) for k, n in enumerate(SensorSuite.AIDING)) if s is not None]
        self.latency = {kind: lat for kind, _every, lat in self.schedule}
        self.done = -1  # the last tick estimated
        self.clock_tick = -1  # the newest tick whose clock has come
        self.last: TickEstimate | None = None
        self._imu: dict[int, tuple[float, ...]] = {}
        self._readings: dict[tuple[int, int], tuple[float, ...]] = {}
        self._last_inputs: set[tuple[int, int]] = set()  # (kind, step) of what the last tick took: a repeat of it is not late
        self.counts = {"imu_missing": 0, "imu_late": 0, "readings_late": 0}

    # -- what the plant publishes ---------------------------------------------------------------

    def arrival_tick(self, kind: int, stamp: int) -> int:
        """The control tick at whose start a reading of ``kind`` sampled at IMU step ``stamp`` is published."""
        return -(-(stamp + self.latency.get(kind, 0)) // self.per_tick)

    def due_readings(self, k: int) -> list[tuple[int, int]]:
        """``(kind, stamp)`` of every reading published with tick ``k``, in stamp then kind order."""
        lo, hi = (k - 1) * self.per_tick, k * self.per_tick  # arrivals in (lo, hi]
        due = []
        for kind, every, lat in self.schedule:
            first = max(every, (lo - lat) // every * every + every)  # the first sample after lo - lat (none at step 0)
            due += [(stamp, kind) for stamp in range(first, hi - lat + 1, every)]
        return [(kind, stamp) for stamp, kind in sorted(due)]

    # -- events -----------------------------------------------------------------------------------

    def clock(self, k: int) -> list[TickEstimate] | Repeat:
        """``/clock`` reached tick ``k``: the ticks now estimated, or :data:`Repeat.LAST` for the last one's again."""
        if k == self.done and self.last is not None:
            return Repeat.LAST
        self.clock_tick = max(self.clock_tick, k)
        return self._run()

    def imu(self, step: int, values: tuple[float, ...]) -> list[TickEstimate]:
        """The IMU sample of IMU step ``step``: (gyro (3) rad/s, specific force (3) m/s^2)."""
        if step <= self.done * self.per_tick:
            if (IMU_KIND, step) not in self._last_inputs:
                self.counts["imu_late"] += 1  # its tick went without it: the filter has held the previous sample over it
            return []
        self._imu[step] = values
        return self._run()

    def reading(self, kind: int, stamp: int, z: tuple[float, ...]) -> list[TickEstimate]:
        """A reading of sensor ``kind`` sampled at IMU step ``stamp``, its values ``z`` (the row's layout)."""
        if (kind, stamp) in self._readings or (kind, stamp) in self._last_inputs:
            return []  # a repeat
        if self.arrival_tick(kind, stamp) <= self.done:
            self.counts["readings_late"] += 1  # its tick went without it: queued now, fused if the horizon has not passed it
        self._readings[(kind, stamp)] = z
        return self._run()

    # -- the filter -------------------------------------------------------------------------------

    def _complete(self, k: int) -> bool:
        steps = range(max(1, (k - 1) * self.per_tick + 1), k * self.per_tick + 1)
        return all(s in self._imu for s in steps) and all(r in self._readings for r in self.due_readings(k))

    def _run(self) -> list[TickEstimate]:
        out = []
        while self.done < self.clock_tick:
            k = self.done + 1
            if not (self._complete(k) or k < self.clock_tick):
                break
            out.append(self._estimate(k))
        return out

    def _estimate(self, k: int) -> TickEstimate:
        est = self.estimator
        nan = (math.nan,) * 6
        self._last_inputs = set()
        for step in range(max(1, (k - 1) * self.per_tick + 1), k * self.per_tick + 1):
            values = self._imu.pop(step, None)
            if values is None:
                self.counts["imu_missing"] += 1  # the filter holds the previous sample over the period (counted there too)
            else:
                self._last_inputs.add((IMU_KIND, step))
            est.push_imu(np.array((step, *(nan if values is None else values))))
        now = k * self.per_tick
        for key in sorted((key for key in self._readings if self.arrival_tick(*key) <= k), key=lambda r: (r[1], r[0])):
            z = self._readings.pop(key)
            self._last_inputs.add(key)
            row = np.zeros(MEAS_COLS)
            row[0], row[1], row[2] = key[0], key[1], now
            row[3:3 + len(z)] = z[:Z_SIZE]
            est.push_measurement(row)
        state = est.estimate()
        self.done = k
        self.last = self._covariances(k, state)
        return self.last

    def _covariances(self, k: int, state: np.ndarray) -> TickEstimate:
        P = self.estimator.P
        q = np.array(quaternion_from_euler(state[6], state[7], state[8]))
        r = rotation(q)
        t = np.zeros((6, 15))  # (position, world rotation) from the error state (dp, dv, dtheta body, ...)
        t[:3, 0:3], t[3:, 6:9] = np.eye(3), r
        pose = t @ P @ t.T
        t = np.zeros((6, 15))  # (world velocity, body rate = gyro - bias)
        t[:3, 3:6], t[3:, 9:12] = np.eye(3), -np.eye(3)
        twist = t @ P @ t.T + np.diag([0.0] * 3 + [self.gyro_var] * 3)
        return TickEstimate(k, state, q, pose, twist)

    def counters(self) -> dict[str, int]:
        """The filter's counts (readings fused and refused) and this assembly's (samples missing or late)."""
        return self.estimator.counters() | self.counts
