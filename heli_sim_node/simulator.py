"""The plant's simulation loop: state, simulated time, held actuator command, wind, sensors.

Used as is by the offline engine and by ``heli_sim_node``: both advance the same object one
control period at a time, so both integrate identically, and both read the measured state
from it (:meth:`Simulator.sensed_state`), so both controllers see the same noise. The
turbulence and the sensor noise come from two generators the simulator owns, seeded from the
scenario (``wind.seed``, ``sensors.seed``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from heli_common.params import NOMINAL, HeliParams
from heli_common.rates import Rates
from heli_common.scenario import Scenario
from heli_common.signals import STATE_SIZE, initial_state
from heli_sim_node.actuators import applied_now, initial_actuator_state, pack_actuators
from heli_sim_node.dynamics import pack, rk4_steps
from heli_sim_node.sensor_suite import ArrivalLine, SuiteSensors
from heli_sim_node.sensors import SensorModel
from heli_sim_node.trim import full_hover_trim
from heli_sim_node.turbulence import DrydenGenerator
from heli_sim_node.wind import WIND_CODES, wind_acceleration


class Simulator:
    """Integrate the full model at the physics rate with a zero-order-held command.

    The command goes to the plant's actuators (:mod:`.actuators`: ideal, or servos with delay,
    lag, rate limit, range and flapping, as ``scenario.actuators`` says); :meth:`applied` is what
    the rotor sees. Time is kept as an integer count of physics steps, so stamps are exact:
    ``t = step / physics_hz``. The command held before the first one arrives is the plant's
    own hover trim (:mod:`.trim`).

    Parameters
    ----------
    scenario : Scenario
        Initial condition, wind, rates and the plant's scale factors.
    nominal : HeliParams
        The Table 2 parameters the scale factors apply to.
    """

    def __init__(self, scenario: Scenario, nominal: HeliParams = NOMINAL) -> None:
        self.scenario = scenario
        self.rates: Rates = scenario.rates
        self.params = nominal.scaled(scenario.plant_scale)
        self._packed = pack(self.params)
        self.state = initial_state(scenario.initial_position, scenario.initial_yaw)
        self.step_index = 0
        self._wind_model = scenario.wind
        self._wind_code = WIND_CODES[scenario.wind]
        self.trim = np.array(full_hover_trim(self.params)[0])
        self._ua = self.trim.copy()
        self._act = pack_actuators(scenario.actuators, self.rates.physics_hz)
        self.actuator_state, self._delay_buf = initial_actuator_state(self._act, self.trim)
        self._applied = np.empty(4)
        self._no_out = np.empty((0, STATE_SIZE))
        self._no_extra = np.empty((0, 3))
        self.turbulence = None if scenario.turbulence is None else DrydenGenerator(scenario.turbulence, self.rates.physics_hz)
        self.sensors = None if scenario.sensors is None else SensorModel(scenario.sensors, self.rates.control_hz)
        self.suite_sensors = None if scenario.suite is None else SuiteSensors(scenario.suite, self.rates.physics_hz, self.params.g)
        self.arrivals = ArrivalLine()
        self.imu_samples = np.empty((0, 7))  # a suite's IMU samples over the last advance, and the readings that arrived by its end
        self.arrived: list[np.ndarray] = []
        # Load the compiled code now (numba's disk cache), not at the first step: zero steps change nothing.
        self.advance(0)
        self.diverged()

    @property
    def t(self) -> float:
        return self.step_index / self.rates.physics_hz

    def wind(self, t: float | None = None) -> tuple[float, float, float]:
        """The disturbance acceleration (3,) m/s^2: eq 5.50 at ``t`` (default: now), plus the
        turbulence of the next physics step (the one held from now)."""
        d = wind_acceleration(self.t if t is None else t, self._wind_model)
        if self.turbulence is None:
            return d
        g = self.turbulence.acceleration(self.step_index, 1)[0]
        return (d[0] + float(g[0]), d[1] + float(g[1]), d[2] + float(g[2]))

    def sensed_state(self) -> np.ndarray:
        """What the sensors report now (12,), at a control tick: the true state without sensors."""
        if self.sensors is None:
            return self.state
        tick, rest = divmod(self.step_index, self.rates.substeps)
        if rest:
            raise ValueError(f"sensors: read between control ticks (physics step {self.step_index})")
        return self.sensors.reading(tick, self.state)

    def set_command(self, ua: Sequence[float]) -> None:
        """Hold ``ua`` (4,) from now on. Non-finite commands are refused."""
        a = np.asarray(ua, dtype=float)
        if a.shape != (4,) or not _all_finite(a):
            raise ValueError(f"actuator command must be 4 finite values, got {ua!r}")
        self._ua[:] = a

    def applied(self, out: np.ndarray | None = None) -> np.ndarray:
        """The applied ``Ua`` (4,) rad at the start of the next step, with the command held now
        (ideal actuators: the command). Written into ``out`` if given, else into an internal
        buffer that the next call overwrites."""
        buf = self._applied if out is None else out
        applied_now(self._act, self.actuator_state, self._delay_buf, self._ua, self.step_index, buf)
        return buf

    def advance(self, steps: int, out: np.ndarray | None = None) -> None:
        """Integrate ``steps`` physics steps; if ``out`` (steps, 12) is given, store each new state.

        With a sensor suite the sensors sample those steps (whole IMU periods): their IMU samples
        are then :attr:`imu_samples`, the readings that have arrived by the end :attr:`arrived`."""
        sensing = self.suite_sensors is not None and steps > 0
        if sensing:
            window = np.empty((steps + 1, STATE_SIZE))
            window[0] = self.state
            out = window[1:] if out is None else out
        extra = self._no_extra if self.turbulence is None or steps == 0 else self.turbulence.acceleration(self.step_index, steps)
        rk4_steps(self.state, self._ua, steps, self.step_index, self.rates.physics_hz, self._packed, self._wind_code,
                  self._no_out if out is None else out, extra, self._act, self.actuator_state, self._delay_buf)
        if sensing:
            window[1:] = out
            self.imu_samples, readings = self.suite_sensors.sample(window, self.step_index)
            self.arrivals.put(readings)
            self.arrived = self.arrivals.arrived((self.step_index + steps) * self.suite_sensors.suite.imu.rate_hz // self.rates.physics_hz)
        self.step_index += steps

    def actuator_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`rk4_steps`'s ``act``, ``act_state`` and ``delay_buf`` (updated in place), for a compiled caller."""
        return self._act, self.actuator_state, self._delay_buf

    def kernel_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """:func:`rk4_steps`'s ``s`` (the state), ``ua`` (the held command), ``p`` and ``wind_code``, for a
        compiled caller that integrates from :attr:`step_index` (and advances it by the steps it took)."""
        return self.state, self._ua, self._packed, self._wind_code

    def diverged(self) -> bool:
        """Non-finite state (the flight cannot go on)."""
        return not (_all_finite(self.state) and _all_finite(self.actuator_state))


@njit(cache=True)
def _all_finite(a: np.ndarray) -> bool:
    """Whether every value of ``a`` is finite: every tick, compiled (numpy's
    ``isfinite(...).all()`` costs about 1.5 us a call from Python)."""
    for x in a.ravel():
        if not np.isfinite(x):
            return False
    return True

