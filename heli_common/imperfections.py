"""Scenario options for an imperfect world: Dryden turbulence (``wind:`` as a mapping) and sensor errors (``sensors:``).

Pure data and validation; the generators are :mod:`heli_sim_node.turbulence` and
:mod:`heli_sim_node.sensors`. Every bad value raises :class:`ScenarioError` naming its key.

Dryden turbulence, the low-altitude model of MIL-F-8785C (section 3.7.3.4; the same formulas
as MIL-HDBK-1797), altitude ``h`` in ft, valid for 10 ft <= h <= 1000 ft:

* length scales ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``;
* intensities ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``,
  with the wind speed at 20 ft ``W20`` = 15 kt (light), 30 kt (moderate), 45 kt (severe).

Axes: world x takes the longitudinal spectrum (u), world y the lateral (v), world z the vertical
(w); the turbulence frame is not turned into the mean wind's direction (a hovering or
slowly manoeuvring vehicle has no single flight path to align it with).

Design choices (defaults; each can be set):

* ``altitude_m`` 10 m: the paper's flight altitude (eq 5.49 climbs to 10 m).
* ``airspeed_mps`` 5 m/s: Taylor's frozen-turbulence speed that turns the spatial spectra into
  time; about the figure-8's ground speed (its peak is 20 * 2 pi / 23 = 5.46 m/s).
* ``drag_per_s`` (0.05, 0.15, 0.6) 1/s: the drag model. The plant's disturbance is an acceleration
  (eq 5.50 is one); the air's velocity ``w`` (mean plus gust, world frame) becomes
  ``d = drag_per_s * w`` per axis, a linear drag in the air's velocity relative to the ground.
  The numbers are the order of magnitude of the hover speed derivatives ``-X_u``, ``-Y_v``,
  ``-Z_w`` identified for the Yamaha R-50 model helicopter (Mettler, Tischler and Kanade,
  "System identification modeling of a model-scale helicopter", CMU-RI-TR-00-03, 2000):
  an order-of-magnitude choice for a vehicle of this class, not read off that report's tables
  (they could not be checked here) and not identified for the paper's vehicle: set it per scenario.
  The vehicle's own velocity is left out of the drag (the paper's model has no aerodynamic
  damping, and a state-independent disturbance can be drawn ahead of the integration).

Sensors: measured = true + bias + N(0, sigma^2) per channel, Euler angles perturbed directly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

FT_M = 0.3048
KNOT_MPS = 1852.0 / 3600.0
W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
"""Wind speed at 20 ft for each turbulence intensity, kt (MIL-F-8785C, MIL-HDBK-1797)."""
INTENSITIES = tuple(W20_KNOTS)
ALTITUDE_RANGE_M = (10.0 * FT_M, 1000.0 * FT_M)
DEFAULT_ALTITUDE_M = 10.0
DEFAULT_AIRSPEED_MPS = 5.0
DEFAULT_DRAG_PER_S = (0.05, 0.15, 0.6)
SEED_MAX = 2**31 - 1
# The Dryden filters' time constant is length / airspeed: these ranges keep it and the filters
# finite (the discretisation divides by both).
TURBULENCE_LENGTH_M = (0.1, 1e5)  # low, high
TURBULENCE_AIRSPEED_MPS = (0.1, 1e3)
MAX_DELAY_S = 10.0
"""The longest servo delay and sensor latency a scenario takes: each is a buffer of its steps
(10 s at 1 kHz: 10 000 rows), and a longer one describes no actuator or sensor worth flying."""


class ScenarioError(ValueError):
    """A scenario file or value is invalid; the message names the key."""


def low_altitude_dryden(intensity: str, altitude_m: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """MIL-F-8785C low-altitude ``(sigma_mps (u, v, w), length_m (u, v, w))`` for an intensity and altitude."""
    h = altitude_m / FT_M
    k = 0.177 + 0.000823 * h
    sigma_w = 0.1 * W20_KNOTS[intensity] * KNOT_MPS
    sigma_uv = sigma_w / k**0.4
    l_uv = h / k**1.2 * FT_M
    return (sigma_uv, sigma_uv, sigma_w), (l_uv, l_uv, h * FT_M)


@dataclass(frozen=True)
class Turbulence:
    """Resolved Dryden turbulence: per world axis (x, y, z) its intensity and length scale.

    ``sigma_mps`` (3,) m/s, ``length_m`` (3,) m, ``mean_mps`` (3,) m/s (world), ``airspeed_mps``
    m/s, ``drag_per_s`` (3,) 1/s, ``seed`` of the generator, ``intensity`` the named level these
    came from (None if set explicitly), ``altitude_m`` the altitude of the named level."""

    sigma_mps: tuple[float, float, float]
    length_m: tuple[float, float, float]
    mean_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    airspeed_mps: float = DEFAULT_AIRSPEED_MPS
    drag_per_s: tuple[float, float, float] = DEFAULT_DRAG_PER_S
    seed: int = 0
    intensity: str | None = None
    altitude_m: float = DEFAULT_ALTITUDE_M

    def to_dict(self, paper: bool) -> dict[str, Any]:
        d: dict[str, Any] = {"model": "dryden"}
        if self.intensity is not None:
            d["intensity"] = self.intensity
        d.update(sigma_mps=list(self.sigma_mps), length_m=list(self.length_m), mean_mps=list(self.mean_mps),
                 airspeed_mps=self.airspeed_mps, altitude_m=self.altitude_m, drag_per_s=list(self.drag_per_s),
                 seed=self.seed, paper=paper)
        return d


@dataclass(frozen=True)
class Sensors:
    """Sensor errors on what the controller reads: white noise (1 sigma), constant bias, rate, latency.

    Sigmas: ``position_sigma_m`` m, ``velocity_sigma_mps`` m/s (world), ``attitude_sigma_rad`` rad
    (each Euler angle), ``rate_sigma_radps`` rad/s (body rates). Biases (3,) in the same units.
    ``rate_hz``: sampling rate, None = every control tick; it must divide the control rate
    (sample-and-hold between samples). ``latency_s``: a whole number of control periods."""

    position_sigma_m: float = 0.0
    velocity_sigma_mps: float = 0.0
    attitude_sigma_rad: float = 0.0
    rate_sigma_radps: float = 0.0
    position_bias_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_bias_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_bias_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_bias_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_hz: int | None = None
    latency_s: float = 0.0
    seed: int = 0

    SIGMAS = ("position_sigma_m", "velocity_sigma_mps", "attitude_sigma_rad", "rate_sigma_radps")
    BIASES = {"position_m": "position_bias_m", "velocity_mps": "velocity_bias_mps", "attitude_rad": "attitude_bias_rad",
              "rate_radps": "rate_bias_radps"}

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {k: getattr(self, k) for k in self.SIGMAS}
        d["bias"] = {k: list(getattr(self, f)) for k, f in self.BIASES.items()}
        if self.rate_hz is not None:
            d["rate_hz"] = self.rate_hz
        d.update(latency_s=self.latency_s, seed=self.seed)
        return d


# -- parsing ----------------------------------------------------------------------------------

def finite_float(v: Any) -> float | None:
    """``v`` as a finite float; None for a bool, a non-number, an infinity, NaN or an integer beyond any float."""
    try:
        x = float(v) if not isinstance(v, bool) and isinstance(v, (int, float)) else math.nan
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def checked_number(key: str, v: Any, low: float | None = None, strict_low: bool = False, high: float | None = None) -> float:
    """Scenario key ``key``'s value ``v`` as a finite float, at least (``strict_low``: above) ``low``
    and at most ``high``."""
    x = finite_float(v)
    if x is None:
        raise ScenarioError(f"scenario key {key!r}: expected a finite number, got {v!r}")
    if low is not None and (x < low or (strict_low and x == low)):
        raise ScenarioError(f"scenario key {key!r}: must be {'>' if strict_low else '>='} {low:g}, got {v!r}")
    if high is not None and x > high:
        raise ScenarioError(f"scenario key {key!r}: must be <= {high:g}, got {v!r}")
    return x


def _vector(key: str, v: Any, low: float | None = None, strict_low: bool = False, high: float | None = None) -> tuple[float, float, float]:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = [v, v, v]
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ScenarioError(f"scenario key {key!r}: expected [x, y, z] (or one number for all three), got {v!r}")
    return tuple(checked_number(key, x, low, strict_low, high) for x in v)  # type: ignore[return-value]


def _seed(key: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= SEED_MAX:
        raise ScenarioError(f"scenario key {key!r}: expected an integer in [0, {SEED_MAX}], got {v!r}")
    return v


def checked_keys(key: str, data: Mapping, known) -> None:
    """Refuse a key of ``data`` not in ``known`` (listed in its order, or sorted if a set)."""
    bad = sorted(set(data) - set(known))
    if bad:
        raise ScenarioError(f"scenario key '{key}.{bad[0]}': unknown; known: {', '.join(sorted(known) if isinstance(known, set) else known)}")


def turbulence_from_dict(data: Mapping[str, Any]) -> tuple[Turbulence, bool]:
    """``wind:`` as a mapping -> (turbulence, whether eq 5.50's wind is added, ``paper`` default true)."""
    checked_keys("wind", data, {"model", "intensity", "sigma_mps", "length_m", "mean_mps", "airspeed_mps", "altitude_m",
                         "drag_per_s", "seed", "paper"})
    if data.get("model") != "dryden":
        raise ScenarioError(f"scenario key 'wind.model': expected dryden, got {data.get('model')!r}")
    paper = data.get("paper", True)
    if not isinstance(paper, bool):
        raise ScenarioError(f"scenario key 'wind.paper': expected true or false, got {paper!r}")
    altitude = checked_number("wind.altitude_m", data.get("altitude_m", DEFAULT_ALTITUDE_M))
    lo, hi = ALTITUDE_RANGE_M
    if not lo <= altitude <= hi:
        raise ScenarioError(f"scenario key 'wind.altitude_m': the low-altitude Dryden model holds for "
                            f"{lo:.3f} m to {hi:.1f} m (10 to 1000 ft), got {altitude!r}")
    intensity = data.get("intensity")
    if intensity is not None and intensity not in INTENSITIES:
        raise ScenarioError(f"scenario key 'wind.intensity': expected one of {', '.join(INTENSITIES)}, got {intensity!r}")
    if intensity is None and "sigma_mps" not in data:
        raise ScenarioError("scenario key 'wind.intensity': give an intensity (light, moderate, severe) or sigma_mps")
    sigma, length = low_altitude_dryden(intensity, altitude) if intensity else (None, low_altitude_dryden("light", altitude)[1])
    if "sigma_mps" in data:
        sigma = _vector("wind.sigma_mps", data["sigma_mps"], 0.0)
    if "length_m" in data:
        length = _vector("wind.length_m", data["length_m"], TURBULENCE_LENGTH_M[0], high=TURBULENCE_LENGTH_M[1])
    t = Turbulence(
        sigma_mps=tuple(sigma), length_m=tuple(length),
        mean_mps=_vector("wind.mean_mps", data.get("mean_mps", 0.0)),
        airspeed_mps=checked_number("wind.airspeed_mps", data.get("airspeed_mps", DEFAULT_AIRSPEED_MPS), TURBULENCE_AIRSPEED_MPS[0],
                                    high=TURBULENCE_AIRSPEED_MPS[1]),
        drag_per_s=_vector("wind.drag_per_s", data.get("drag_per_s", DEFAULT_DRAG_PER_S), 0.0),
        seed=_seed("wind.seed", data.get("seed", 0)), intensity=intensity, altitude_m=altitude)
    return t, paper


def sensors_from_dict(data: Any, control_hz: int) -> Sensors:
    """``sensors:`` -> :class:`Sensors`; ``rate_hz`` and ``latency_s`` are checked against ``control_hz``."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario key 'sensors': expected a map, got {data!r}")
    checked_keys("sensors", data, set(Sensors.SIGMAS) | {"bias", "rate_hz", "latency_s", "seed"})
    kw: dict[str, Any] = {k: checked_number(f"sensors.{k}", data[k], 0.0) for k in Sensors.SIGMAS if k in data}
    bias = data.get("bias", {})
    if not isinstance(bias, Mapping):
        raise ScenarioError(f"scenario key 'sensors.bias': expected a map, got {bias!r}")
    checked_keys("sensors.bias", bias, set(Sensors.BIASES))
    for k, f in Sensors.BIASES.items():
        if k in bias:
            kw[f] = _vector(f"sensors.bias.{k}", bias[k])
    if "rate_hz" in data:
        r = data["rate_hz"]
        if isinstance(r, bool) or not isinstance(r, int) or r <= 0 or control_hz % r:
            raise ScenarioError(f"scenario key 'sensors.rate_hz': expected a positive integer that divides the control rate "
                                f"({control_hz} Hz), got {r!r}")
        kw["rate_hz"] = r
    if "latency_s" in data:
        lat = checked_number("sensors.latency_s", data["latency_s"], 0.0, high=MAX_DELAY_S)
        periods = lat * control_hz
        if abs(periods - round(periods)) > 1e-9 * max(1.0, periods):
            raise ScenarioError(f"scenario key 'sensors.latency_s': must be a whole number of control periods "
                                f"({1000.0 / control_hz:g} ms at {control_hz} Hz), got {lat!r}")
        kw["latency_s"] = lat
    if "seed" in data:
        kw["seed"] = _seed("sensors.seed", data["seed"])
    return Sensors(**kw)


# -- as flat ROS parameters -------------------------------------------------------------------

def imperfection_specs():
    """ParamSpecs of the turbulence (``turbulence.*``) and sensors (``sensors.*``) for the sim node."""
    from heli_common.paramspec import ParamSpec

    v3 = {"kind": "float[]", "length": 3, "read_only": True}
    return [
        ParamSpec("turbulence.enabled", "bool", False, "Dryden turbulence on (scenario wind: {model: dryden})", read_only=True),
        ParamSpec("turbulence.sigma_mps", default=[0.0] * 3, description="Gust intensity per world axis, m/s", low=0.0, high=1e3, **v3),
        ParamSpec("turbulence.length_m", default=[1.0] * 3, description="Dryden length scale per world axis, m", low=1e-6, high=1e6, **v3),
        ParamSpec("turbulence.mean_mps", default=[0.0] * 3, description="Mean wind, m/s (world)", low=-1e3, high=1e3, **v3),
        ParamSpec("turbulence.airspeed_mps", "float", DEFAULT_AIRSPEED_MPS, "Frozen-turbulence speed, m/s", 1e-6, 1e4, read_only=True),
        ParamSpec("turbulence.drag_per_s", default=list(DEFAULT_DRAG_PER_S), description="Air velocity -> acceleration, 1/s per axis",
                  low=0.0, high=1e3, **v3),
        ParamSpec("turbulence.seed", "int", 0, "Seed of the turbulence generator", 0, SEED_MAX, read_only=True),
        ParamSpec("turbulence.intensity", "str", "", "Named level the intensities came from (information)",
                  choices=("",) + INTENSITIES, read_only=True),
        ParamSpec("turbulence.altitude_m", "float", DEFAULT_ALTITUDE_M, "Altitude of the named level, m", *ALTITUDE_RANGE_M, read_only=True),
        ParamSpec("sensors.enabled", "bool", False, "Sensor errors on the published state (scenario key sensors)", read_only=True),
        *[ParamSpec(f"sensors.{k}", "float", 0.0, f"Sensor noise, 1 sigma ({k})", 0.0, 1e3, read_only=True) for k in Sensors.SIGMAS],
        *[ParamSpec(f"sensors.bias.{k}", default=[0.0] * 3, description=f"Sensor bias ({k})", low=-1e3, high=1e3, **v3)
          for k in Sensors.BIASES],
        ParamSpec("sensors.rate_hz", "int", 0, "Sensor rate, Hz (0 = every control tick)", 0, 100000, read_only=True),
        ParamSpec("sensors.latency_s", "float", 0.0, "Sensor latency, s (whole control periods)", 0.0, 3600.0, read_only=True),
        ParamSpec("sensors.seed", "int", 0, "Seed of the sensor noise generator", 0, SEED_MAX, read_only=True),
    ]


def imperfections_to_parameters(turbulence: Turbulence | None, sensors: Sensors | None) -> dict[str, Any]:
    out: dict[str, Any] = {"turbulence.enabled": turbulence is not None, "sensors.enabled": sensors is not None}
    if turbulence is not None:
        t = turbulence
        out.update({"turbulence.sigma_mps": list(t.sigma_mps), "turbulence.length_m": list(t.length_m),
                    "turbulence.mean_mps": list(t.mean_mps), "turbulence.airspeed_mps": t.airspeed_mps,
                    "turbulence.drag_per_s": list(t.drag_per_s), "turbulence.seed": t.seed,
                    "turbulence.intensity": t.intensity or "", "turbulence.altitude_m": t.altitude_m})
    if sensors is not None:
        s = sensors
        out.update({f"sensors.{k}": float(getattr(s, k)) for k in Sensors.SIGMAS})
        out.update({f"sensors.bias.{k}": [float(x) for x in getattr(s, f)] for k, f in Sensors.BIASES.items()})
        out.update({"sensors.rate_hz": s.rate_hz or 0, "sensors.latency_s": float(s.latency_s), "sensors.seed": s.seed})
    return out


def imperfections_from_parameters(v: Mapping[str, Any]) -> tuple[Turbulence | None, Sensors | None]:
    turbulence = sensors = None
    if v.get("turbulence.enabled"):
        turbulence = Turbulence(
            sigma_mps=tuple(float(x) for x in v["turbulence.sigma_mps"]), length_m=tuple(float(x) for x in v["turbulence.length_m"]),
            mean_mps=tuple(float(x) for x in v["turbulence.mean_mps"]), airspeed_mps=float(v["turbulence.airspeed_mps"]),
            drag_per_s=tuple(float(x) for x in v["turbulence.drag_per_s"]), seed=int(v["turbulence.seed"]),
            intensity=v["turbulence.intensity"] or None, altitude_m=float(v["turbulence.altitude_m"]))
    if v.get("sensors.enabled"):
        kw: dict[str, Any] = {k: float(v[f"sensors.{k}"]) for k in Sensors.SIGMAS}
        kw.update({f: tuple(float(x) for x in v[f"sensors.bias.{k}"]) for k, f in Sensors.BIASES.items()})
        sensors = Sensors(rate_hz=int(v["sensors.rate_hz"]) or None, latency_s=float(v["sensors.latency_s"]),
                          seed=int(v["sensors.seed"]), **kw)
    return turbulence, sensors
