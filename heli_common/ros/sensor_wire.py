"""A sensor suite's readings on the wire: the plant's rows as standard messages, and back.

The plant (:mod:`heli_sim_node.sensor_suite`) makes an IMU row ``[imu step, gyro (3), accel (3)]``
per IMU sample and a measurement row ``[kind, stamp, arrival, z (7)]`` per reading (steps of the
IMU, kinds in :data:`heli_common.scenario.SensorSuite.AIDING`'s order); the estimator
(:mod:`heli_estimator_node.ekf`) takes the same rows. :class:`SensorWire` turns rows into the
messages of :data:`heli_common.ros.topics.SUITE_TYPES` (stamped when sampled) and messages into
the values of a row, float64 unchanged both ways: an estimator fed from the wire gets the very
numbers the offline engine hands its filter. The covariances in the messages are the suite's
figures (white noise, or a correlated error's stationary variance) in the message's units.
"""

from __future__ import annotations

import numpy as np

from heli_common.atmosphere import pressure_slope_pa_per_m
from heli_common.ros import messages, topics
from heli_common.scenario import SensorSuite

IMU_KIND = -1
"""The kind :meth:`SensorWire.decode` gives an IMU sample (the aiding sensors' are 0 ..)."""
UT = 1e-6  # T per uT


class SensorWire:
    """The messages of ``suite``'s sensors: topics, stamps (IMU steps <-> ns), encoders and decoders."""

    def __init__(self, suite: SensorSuite) -> None:
        imu = suite.imu
        self.imu_hz = imu.rate_hz
        self.step_ns = 1_000_000_000 // imu.rate_hz  # exact: the IMU's rate divides the physics rate, which divides 1e9
        self.gyro_var = imu.gyro_noise_density ** 2 * imu.rate_hz
        self.accel_var = imu.accel_noise_density ** 2 * imu.rate_hz
        self.kinds = {kind: name for kind, name in enumerate(SensorSuite.AIDING) if getattr(suite, name) is not None}
        self.topics = {kind: topics.AIDING_TOPICS[name] for kind, name in self.kinds.items()}
        self.suite = suite
        encoders = {"mocap": self._mocap, "gnss": self._gnss, "magnetometer": self._magnetometer, "barometer": self._barometer}
        self._encoders = {kind: encoders[name] for kind, name in self.kinds.items()}
        decoders = {"mocap": messages.mocap_values, "gnss": messages.gnss_values, "magnetometer": messages.magnetic_values,
                    "barometer": messages.pressure_values}
        self.decoders = {topics.IMU: (IMU_KIND, messages.imu_values)} | {self.topics[k]: (k, decoders[n]) for k, n in self.kinds.items()}
        """Each topic the estimator reads -> (kind, decoder returning ``(ns, values)``)."""

    def stamp_ns(self, step: int) -> int:
        return int(step) * self.step_ns

    def step_of(self, ns: int) -> int:
        """The IMU step nearest ``ns``."""
        return (int(ns) * self.imu_hz + 500_000_000) // 1_000_000_000

    def imu_message(self, row: np.ndarray) -> bytes:
        return messages.imu(self.stamp_ns(row[0]), row[1:4], row[4:7], self.gyro_var, self.accel_var)

    def reading_message(self, row: np.ndarray) -> tuple[str, bytes]:
        """(topic, message) of measurement row ``row``, stamped at its sampling."""
        kind = int(row[0])
        return self.topics[kind], self._encoders[kind](self.stamp_ns(row[1]), row[3:])

    def _mocap(self, ns: int, z: np.ndarray) -> bytes:
        m = self.suite.mocap
        cov = messages.covariance([m.position_sigma_m ** 2] * 3 + [m.attitude_sigma_rad ** 2] * 3)
        return messages.pose_with_covariance(ns, z[0:3], z[3:7], cov)

    def _gnss(self, ns: int, z: np.ndarray) -> bytes:
        g = self.suite.gnss
        return messages.gnss_odometry(ns, z[0:3], z[3:6], [g.horizontal_sigma_m ** 2] * 2 + [g.vertical_sigma_m ** 2],
                                      g.velocity_sigma_mps ** 2)

    def _magnetometer(self, ns: int, z: np.ndarray) -> bytes:
        return messages.magnetic_field(ns, z[0:3], (self.suite.magnetometer.sigma_ut * UT) ** 2)

    def _barometer(self, ns: int, z: np.ndarray) -> bytes:
        b = self.suite.barometer
        return messages.fluid_pressure(ns, z[0], (b.sigma_m ** 2 + b.drift_sigma_m ** 2) * pressure_slope_pa_per_m() ** 2)
