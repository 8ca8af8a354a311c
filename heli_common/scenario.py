"""Flight scenarios: initial condition, duration, wind, plant perturbation, rates, trajectory.

A scenario file is YAML with any of the keys of :class:`Scenario`; no file means the paper's
scenario (section 5). Unknown keys and bad values raise :class:`ScenarioError` naming the key.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from heli_common.commands import Setpoint, Waypoints, load_waypoints, setpoints_from_list
from heli_common.files import read_yaml
from heli_common.imperfections import (
    MAX_DELAY_S,
    ScenarioError,
    Sensors,
    Turbulence,
    _seed,
    checked_keys,
    checked_number,
    imperfection_specs,
    imperfections_from_parameters,
    imperfections_to_parameters,
    sensors_from_dict,
    turbulence_from_dict,
)
from heli_common.params import NOMINAL, SCALABLE, HeliParams
from heli_common.rates import Rates
from heli_common.rotor import pitch_of_thrust, rotor_torque

WINDS = ("paper", "none")
ACTUATOR_PROFILES = ("ideal", "ardupilot_sitl", "digital_servo", "servo")
ACTUATOR_ORDER = ("theta_m", "theta_t", "a_s", "b_s")  # heli_common.signals.ACTUATOR_NAMES
NO_LIMIT_PARAM = 1e6
"""ROS parameters are finite: a range bound at or beyond +-1e6 rad, or a rate limit of 0, means none."""
TRAJECTORIES = ("figure8", "hover", "soak")
WAYPOINTS = "waypoints"
"""``scenario.trajectory`` of a flight that follows a waypoint file (scenario ``trajectory: {waypoints: FILE}``)."""
PLANT_SCALE_RANGE = (1e-3, 1e3)  # factors on a Table 2 parameter a scenario (and the plant node) takes


@dataclass(frozen=True)
class Actuators:
    """The plant's actuators: what turns the commanded ``Ua`` into the applied one.

    ``ideal`` (the paper): the command is applied at once and held over the control period.
    Any other profile (:data:`PROFILE_DEFAULTS`: ``ardupilot_sitl``, ``digital_servo``, the legacy
    ``servo``) is the same chain with its own figures: per actuator ``i`` of ``[theta_m, theta_t,
    a_s, b_s]``, the command passes a transport delay ``delay_s``, is clamped to ``range[i]`` and
    drives a first-order servo ``x_dot = clip((u - x) / tau_s[i], -rate_limit[i], rate_limit[i])``;
    the main rotor's tip-path plane then follows the cyclic servos with a first-order lag
    ``flapping_tau_s`` on ``a_s`` and ``b_s`` and lags the body's roll and pitch rates
    (:mod:`heli_sim_node.actuators`). A ``tau_s`` of 0 makes that servo follow its (delayed,
    clamped) command at once; a ``flapping_tau_s`` of 0 does the same for the flapping (and then
    the body rate does not enter). ``math.inf`` means no limit. Units: ``Ua``'s (rad in the model;
    :func:`physical_ranges` maps thrust and flap limits onto them).
    """

    profile: str = "ideal"
    delay_s: float = 0.0
    tau_s: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    rate_limit: tuple[float, float, float, float] = (math.inf,) * 4
    range: tuple[tuple[float, float], ...] = ((-math.inf, math.inf),) * 4
    flapping_tau_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """As in a scenario file (no limit: null, so that it is also valid JSON)."""
        if self.profile == "ideal":
            return {"profile": "ideal"}
        lim = lambda x: x if math.isfinite(x) else None  # noqa: E731
        return {"profile": self.profile, "delay_s": self.delay_s, "tau_s": list(self.tau_s),
                "rate_limit": [lim(x) for x in self.rate_limit], "range": [[lim(lo), lim(hi)] for lo, hi in self.range],
                "flapping_tau_s": self.flapping_tau_s}


# -- limits in thrust and moment terms around the hover trim, mapped onto the model's units -----
# The model's actuators are not physical angles (Table 2's hover collective is 0.93 rad and its
# tail "pitch" theta_t 2.95 rad), so a range copied from those trims gives one-sided authority.
# The limits are set on what the rotors deliver, around the hover trim of the simplified model
# (Tm = m g, anti-torque tail thrust Tt = Qm(m g) / lt), and mapped onto theta_m, theta_t with the
# rotor maps (eq 2.15, heli_common.rotor):
MAIN_THRUST_RANGE_G = (0.0, 2.0)
"""Main-rotor thrust, multiples of m g: none to twice the weight (a stated choice: a model
helicopter's collective spans a little negative to about 2 g of thrust; the paper's map is odd in
theta_m, so 0 is theta_m = 0)."""
TAIL_YAW_AUTHORITY = 21.6 * 2.96
"""rad/s^2 (63.9): the full-pedal yaw acceleration of ArduPilot's TradHeli SITL
(libraries/SITL/SIM_Helicopter.cpp, conventional frame: ``tail_rotor_torque = (21.6 * 2.96 yaw_cmd
- 2.96 r)``, a yaw acceleration for yaw_cmd in [-1, 1]). The tail thrust swings +- Izz times this
over lt about its trim (the SITL's own conversion, ``tail_rotor_thrust = -torque izz / tr_dist``):
+-22.0 N about 4.4 N on Table 2, symmetric, so the yaw authority is two-sided."""
FLAP_RANGE_RAD = math.radians(10.0)
"""+-10 deg of tip-path-plane tilt on a_s and b_s: ArduPilot's SITL gives a conventional
helicopter's full swashplate travel 1.283 / 7.2 rad = 10.2 deg of roll cyclic and 1.48 / 7.2 =
11.8 deg of pitch cyclic (``roll_cyclic``, ``pitch_cyclic``, ``cyclic_scalar`` 7.2); here the
command is the flap angle with unit static gain, so the same +-10 deg bounds the flap."""
SERVO_THROW_DEG = 120.0
"""Degrees of servo-horn travel that span each actuator's range (+-60 deg). A stated assumption:
no source here gives the throw a given airframe uses; a smaller throw makes every rate faster."""


def _trim_thrusts(params: HeliParams) -> tuple[float, float, float]:
    """``(m g, tail trim thrust Qm(m g) / lt, tail swing Izz TAIL_YAW_AUTHORITY / lt)``, N."""
    weight = params.m * params.g
    return weight, _torque(params.Cqm, params.Dqm, weight) / params.lt, TAIL_YAW_AUTHORITY * params.Izz / params.lt


def physical_ranges(params: HeliParams = NOMINAL) -> tuple[tuple[float, float], ...]:
    """``range`` (4 pairs, model units) of the limits above: theta_m for 0..2 m g, theta_t for the
    anti-torque trim thrust +- the SITL's yaw authority, a_s and b_s +-10 deg."""
    weight, tail_trim, tail_swing = _trim_thrusts(params)
    main = tuple(_pitch(params.Cm1, params.Cm3, g * weight) for g in MAIN_THRUST_RANGE_G)
    tail = tuple(_pitch(params.Ct1, params.Ct3, tail_trim + k * tail_swing) for k in (-1.0, 1.0))
    return main, tail, (-FLAP_RANGE_RAD, FLAP_RANGE_RAD), (-FLAP_RANGE_RAD, FLAP_RANGE_RAD)


def servo_rate_limits(transit_s_per_60deg: tuple[float, float, float, float], params: HeliParams = NOMINAL) -> tuple[float, ...]:
    """Rate limits (4,), model units per second, of servos that slew 60 deg in ``transit_s_per_60deg``
    (per actuator) over :data:`SERVO_THROW_DEG` spanning :func:`physical_ranges`.

    A servo moves blade pitch, so it slews thrust, not the paper's theta, at a constant rate: the
    thrust span over the throw's transit time, mapped onto theta_m and theta_t with the rotor map's
    slope at the hover trim (``dT/dtheta``, eq 2.15). The flaps are linear (span over transit)."""
    weight, tail_trim, tail_swing = _trim_thrusts(params)
    spans_n = ((MAIN_THRUST_RANGE_G[1] - MAIN_THRUST_RANGE_G[0]) * weight, 2.0 * tail_swing)
    slopes = []
    for c1, c3, trim in ((params.Cm1, params.Cm3, weight), (params.Ct1, params.Ct3, tail_trim)):
        th = _pitch(c1, c3, trim)
        slopes.append(c1 + 3.0 * c3 * th * th)
    full = [t * SERVO_THROW_DEG / 60.0 for t in transit_s_per_60deg]
    return (spans_n[0] / full[0] / slopes[0], spans_n[1] / full[1] / slopes[1],
            2.0 * FLAP_RANGE_RAD / full[2], 2.0 * FLAP_RANGE_RAD / full[3])


def _pitch(c1: float, c3: float, thrust: float) -> float:
    """:func:`heli_common.rotor.pitch_of_thrust` run as Python: the profiles are built at import,
    where compiling the rotor maps would slow every command that reads a scenario."""
    return float(pitch_of_thrust.py_func(c1, c3, thrust))


def _torque(cq: float, dq: float, thrust: float) -> float:
    return float(rotor_torque.py_func(cq, dq, thrust))


PHYSICAL_RANGES = physical_ranges()

# ArduPilot's TradHeli SITL (libraries/SITL/SIM_Helicopter.cpp), conventional frame: it delays the
# servo outputs by 50 ms (``_time_delay = 50``; 30 ms dual, 40 ms Blade 360) and applies them at
# once -- the delay is its whole actuator lag, so no servo lag or rate limit is added here -- and
# its tip-path plane is first order with ``tf_inv = 1 / 0.068232`` s, lagging the body rate.
ARDUPILOT_SITL = Actuators(
    profile="ardupilot_sitl", delay_s=0.05, tau_s=(0.0,) * 4, rate_limit=(math.inf,) * 4,
    range=PHYSICAL_RANGES, flapping_tau_s=0.068232,
)

# A class of digital helicopter servos, each figure with its source:
DIGITAL_SERVO_FRAME_S = 0.003
"""Transport delay, s: one 333 Hz frame. Rotorflight's servo documentation: "Most modern digital
servos support 333 Hz, while most analog servos should be set to 50 Hz" (rotorflight.org,
Configurator, Servos). The whole frame is taken (a command waits up to one frame): an assumption
on the safe side of the mean half frame."""
DIGITAL_SERVO_TRANSIT_S = (0.08, 0.04, 0.08, 0.08)
"""s per 60 deg of horn travel, [collective, tail, cyclic, cyclic]. The class: BEASTX (a flybarless
system's maker) asks for digital servos of at least 0.1 s/45 deg (0.133 s/60 deg) at 200 Hz frames
or more (wiki.beastx.com, FAQ: Servos); fast ones quote 0.05-0.06 s/60 deg (Spektrum 6080G: 0.06
at 4.8 V, 0.05 at 6 V, 333 Hz) down to 0.030-0.038 (MKS BL990 tail servo: 0.038 at 4.8 V, 0.030 at
6 V, 560 Hz; datasheet figures as quoted on rc-help.com, "Which is faster?"). The swashplate
servos take 0.08 s/60 deg, inside the class (a choice); the tail servo 0.04 s/60 deg, a brushless
tail servo of that class (tail servos want 0.12 s/60 deg or better: swashplate.co.uk, "Tail
(rudder) servo")."""
DIGITAL_SERVO_TAU_S = 0.02
"""s: the small-signal first-order lag (bandwidth 1 / (2 pi 0.02) = 8 Hz). A stated assumption:
servo datasheets give speed and torque only (no bandwidth); a small step settles within a few
frames and large ones are rate limited (:data:`DIGITAL_SERVO_TRANSIT_S`)."""
DIGITAL_SERVO = Actuators(
    profile="digital_servo", delay_s=DIGITAL_SERVO_FRAME_S, tau_s=(DIGITAL_SERVO_TAU_S,) * 4,
    rate_limit=servo_rate_limits(DIGITAL_SERVO_TRANSIT_S), range=PHYSICAL_RANGES,
    flapping_tau_s=ARDUPILOT_SITL.flapping_tau_s,  # the rotor's, not the servo's: the SITL's figure
)

# The legacy ``servo`` profile, kept so that earlier scenario files and bags replay as they flew.
# It counts ArduPilot's lag twice (the SITL's 50 ms, which is its whole actuator lag, plus a 20 ms
# servo lag and rate limits on top) and its ranges come from the paper's non-physical trims
# (theta_m 0.93 +- 0.5: 0.13 to 3.5 g; theta_t 2.95 +- 3.0: 0 to 32.7 N of tail thrust about a
# 4.4 N trim; flaps +-20 deg), with rate limits of span / 0.16 s (60 deg in 0.08 s over half of
# a 120 deg throw): theta_m 6.25, theta_t 37.5, a_s and b_s 4.375 per second. Use ardupilot_sitl
# or digital_servo.
SERVO_FULL_TRAVEL_S = 0.16
"""Seconds the legacy servo takes across its full travel at its slew rate (60 deg in 0.08 s, 120 deg of travel)."""
SERVO_DEFAULTS = Actuators(
    profile="servo", delay_s=0.05, tau_s=(0.02,) * 4,
    rate_limit=(6.25, 37.5, 4.375, 4.375),  # span / SERVO_FULL_TRAVEL_S: spans 1.0, 6.0, 0.7, 0.7
    range=((0.43, 1.43), (-0.05, 5.95), (-0.35, 0.35), (-0.35, 0.35)),
    flapping_tau_s=0.0682,
)

PROFILE_DEFAULTS = {"ardupilot_sitl": ARDUPILOT_SITL, "digital_servo": DIGITAL_SERVO, "servo": SERVO_DEFAULTS}
"""What ``actuators: {profile: NAME}`` starts from; the file's other keys override it."""


@dataclass(frozen=True)
class Scenario:
    """What to fly. Defaults are the paper's section 5.

    ``wind`` is eq 5.50's part (paper or none); ``turbulence`` the Dryden gusts added to it (None:
    none; the scenario file's ``wind: {model: dryden, ..., paper: true|false}``); ``sensors`` the
    errors on what the controller reads (None: it reads the true state), the legacy white-noise model;
    ``suite`` a vehicle's sensor suite, flown through the estimator (None: perfect sensing)."""

    initial_position: tuple[float, float, float] = (3.0, -2.0, 0.0)
    initial_yaw: float = 0.0
    duration_s: float = 120.0
    wind: str = "paper"
    plant_scale: Mapping[str, float] = field(default_factory=dict)
    rates: Rates = field(default_factory=Rates)
    trajectory: str = "figure8"
    turbulence: Turbulence | None = None
    waypoints: Waypoints | None = None  # with trajectory == WAYPOINTS
    setpoints: tuple[Setpoint, ...] = ()
    sensors: Sensors | None = None
    actuators: Actuators = field(default_factory=Actuators)
    suite: SensorSuite | None = None  # ``sensors: {suite: ...}``; None: perfect (the true state), or the legacy ``sensors``

    def with_duration(self, duration_s: float | None) -> Scenario:
        if duration_s is None:
            return self
        return replace(self, duration_s=checked_number("duration_s", duration_s, 0.0, strict_low=True))

    def to_dict(self) -> dict[str, Any]:
        """Plain data, as in a scenario file."""
        return {
            "initial_position": list(self.initial_position),
            "initial_yaw": self.initial_yaw,
            "duration_s": self.duration_s,
            "wind": self.wind if self.turbulence is None else self.turbulence.to_dict(paper=self.wind == "paper"),
            "plant_scale": dict(self.plant_scale),
            "rates": asdict(self.rates),
            "trajectory": self.trajectory if self.waypoints is None else {"waypoints": self.waypoints.path},
            "actuators": self.actuators.to_dict(),
        } | ({} if self.sensors is None else {"sensors": self.sensors.to_dict()}) \
          | ({} if self.suite is None else {"sensors": self.suite.to_dict()}) | (
            {"setpoints": [sp.to_dict() for sp in self.setpoints]} if self.setpoints else {})


def _per_actuator(key: str, v: Any) -> list:
    if isinstance(v, (list, tuple)):
        if len(v) != 4:
            raise ScenarioError(f"scenario key {key!r}: expected one value per actuator {list(ACTUATOR_ORDER)}, got {v!r}")
        return list(v)
    return [v] * 4


def actuators_from_dict(data: Any) -> Actuators:
    """The ``actuators:`` key of a scenario (see :class:`Actuators`); a profile other than ``ideal``
    starts from its :data:`PROFILE_DEFAULTS` entry and the other keys override it. A scalar ``tau_s`` or ``rate_limit``
    applies to every actuator; ``.inf`` (YAML) or null means no limit."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario key 'actuators': expected a map, got {data!r}")
    checked_keys("actuators", data, ("profile", "delay_s", "tau_s", "rate_limit", "range", "flapping_tau_s"))
    profile = data.get("profile", "ideal")
    if profile not in ACTUATOR_PROFILES:
        raise ScenarioError(f"scenario key 'actuators.profile': expected one of {', '.join(ACTUATOR_PROFILES)}, got {profile!r}")
    if profile == "ideal":
        extra = sorted(set(data) - {"profile"})
        if extra:
            raise ScenarioError(f"scenario key 'actuators.{extra[0]}': only with a profile other than ideal "
                                "(ideal actuators have no dynamics)")
        return Actuators()
    kw: dict[str, Any] = {k: checked_number(f"actuators.{k}", data[k], 0.0, high=MAX_DELAY_S if k == "delay_s" else None)
                          for k in ("delay_s", "flapping_tau_s") if k in data}
    if "tau_s" in data:
        kw["tau_s"] = tuple(checked_number("actuators.tau_s", v, 0.0) for v in _per_actuator("actuators.tau_s", data["tau_s"]))
    if "rate_limit" in data:
        rates = []
        for v in _per_actuator("actuators.rate_limit", data["rate_limit"]):
            r = math.inf if v is None or (isinstance(v, float) and v == math.inf) else checked_number("actuators.rate_limit", v)
            if not r > 0.0:
                raise ScenarioError(f"scenario key 'actuators.rate_limit': must be positive (null or .inf: none), got {v!r}")
            rates.append(r)
        kw["rate_limit"] = tuple(rates)
    if "range" in data:
        rg = data["range"]
        if not isinstance(rg, (list, tuple)) or len(rg) != 4:
            raise ScenarioError(f"scenario key 'actuators.range': expected [min, max] per actuator {list(ACTUATOR_ORDER)}, got {rg!r}")
        pairs = []
        for name, pair in zip(ACTUATOR_ORDER, rg):
            key = f"actuators.range.{name}"
            if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                raise ScenarioError(f"scenario key {key!r}: expected [min, max], got {pair!r}")
            lo = -math.inf if pair[0] is None or pair[0] == -math.inf else checked_number(key, pair[0])
            hi = math.inf if pair[1] is None or pair[1] == math.inf else checked_number(key, pair[1])
            if not lo < hi:
                raise ScenarioError(f"scenario key {key!r}: need min < max, got {list(pair)!r}")
            pairs.append((lo, hi))
        kw["range"] = tuple(pairs)
    act = replace(PROFILE_DEFAULTS[profile], **kw)
    for i, name in enumerate(ACTUATOR_ORDER):
        if act.tau_s[i] == 0.0 and math.isfinite(act.rate_limit[i]):
            raise ScenarioError(f"scenario key 'actuators.rate_limit': {name} has tau_s 0 (no servo dynamics), "
                                "so it cannot be rate limited; give it a tau_s > 0 or no rate limit")
    return act


def scenario_from_dict(data: Mapping[str, Any], base: Rates | None = None, where: Path | None = None) -> Scenario:
    """Build a :class:`Scenario` from plain data; ``base`` gives the rates not set in ``data``,
    ``where`` the directory a relative waypoint file is read from (the scenario file's; default: the current one)."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"a scenario must be a mapping of keys to values, got {type(data).__name__}")
    known = {"initial_position", "initial_yaw", "duration_s", "wind", "plant_scale", "rates", "trajectory",
             "sensors", "actuators", "setpoints"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ScenarioError(f"unknown scenario key(s) {', '.join(map(repr, unknown))}; known: {', '.join(sorted(known))}")
    kw: dict[str, Any] = {}
    if "initial_position" in data:
        p = data["initial_position"]
        if not isinstance(p, (list, tuple)) or len(p) != 3:
            raise ScenarioError(f"scenario key 'initial_position': expected [x, y, z] in m, got {p!r}")
        kw["initial_position"] = tuple(checked_number("initial_position", v) for v in p)
    if "initial_yaw" in data:
        kw["initial_yaw"] = checked_number("initial_yaw", data["initial_yaw"])
    if "duration_s" in data:
        kw["duration_s"] = checked_number("duration_s", data["duration_s"], 0.0, strict_low=True)
    if "wind" in data and isinstance(data["wind"], Mapping):
        kw["turbulence"], paper = turbulence_from_dict(data["wind"])
        kw["wind"] = "paper" if paper else "none"
    elif "wind" in data:
        if data["wind"] not in WINDS:
            raise ScenarioError(f"scenario key 'wind': expected one of {', '.join(WINDS)}, got {data['wind']!r} "
                                "(or a map {model: dryden, ...})")
        kw["wind"] = data["wind"]
    if "trajectory" in data and isinstance(data["trajectory"], Mapping):
        checked_keys("trajectory", data["trajectory"], ("waypoints",))
        file = data["trajectory"].get("waypoints")
        if not isinstance(file, str) or not file:
            raise ScenarioError(f"scenario key 'trajectory.waypoints': expected the path of a CSV file, got {file!r}")
        path = Path(file).expanduser()
        kw["waypoints"] = load_waypoints((path if path.is_absolute() else (where or Path.cwd()) / path).resolve())
        kw["trajectory"] = WAYPOINTS
    elif "trajectory" in data:
        if data["trajectory"] not in TRAJECTORIES:
            raise ScenarioError(f"scenario key 'trajectory': expected one of {', '.join(TRAJECTORIES)} "
                                f"(or {{waypoints: FILE.csv}}), got {data['trajectory']!r}")
        kw["trajectory"] = data["trajectory"]
    if "setpoints" in data:
        kw["setpoints"] = setpoints_from_list(data["setpoints"])
    if "plant_scale" in data:
        ps = data["plant_scale"]
        if not isinstance(ps, Mapping):
            raise ScenarioError(f"scenario key 'plant_scale': expected a map of parameter names to factors, got {ps!r}")
        scale = {}
        for name, factor in ps.items():
            if name not in SCALABLE:
                raise ScenarioError(f"scenario key 'plant_scale.{name}': unknown parameter; known: {', '.join(SCALABLE)}")
            scale[name] = checked_number(f"plant_scale.{name}", factor, PLANT_SCALE_RANGE[0], high=PLANT_SCALE_RANGE[1])
        if not NOMINAL.scaled(scale).inertia_is_positive_definite():
            raise ScenarioError("scenario key 'plant_scale': with these factors Ixx Izz <= Ixz^2, "
                                "so the inertia matrix is not positive definite")
        kw["plant_scale"] = scale
    if "actuators" in data:
        kw["actuators"] = actuators_from_dict(data["actuators"])
    rates = base or Rates()
    if "rates" in data:
        r = data["rates"]
        if not isinstance(r, Mapping):
            raise ScenarioError(f"scenario key 'rates': expected a map, got {r!r}")
        vals = asdict(rates)
        checked_keys("rates", r, tuple(vals))
        for f, v in r.items():
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise ScenarioError(f"scenario key 'rates.{f}': expected a positive integer, got {v!r}")
            vals[f] = v
        try:
            rates = Rates(**vals)
        except ValueError as exc:
            raise ScenarioError(f"scenario key 'rates': {exc}") from exc
    kw["rates"] = rates
    if "sensors" in data and isinstance(data["sensors"], Mapping) and "suite" in data["sensors"]:
        kw["suite"] = suite_from_dict(data["sensors"], rates)
    elif "sensors" in data:
        kw["sensors"] = sensors_from_dict(data["sensors"], rates.control_hz)
    return Scenario(**kw)


def load_scenario(path: Path | str | None, base: Rates | None = None) -> Scenario:
    """Read a scenario file (None: the paper's scenario)."""
    if path is None:
        return Scenario(rates=base or Rates())
    return scenario_from_dict(read_yaml(path, "scenario file", ScenarioError) or {}, base, Path(path).resolve().parent)


# -- the scenario as flat ROS parameters (for the sim and trajectory nodes) ------------------

def scenario_specs():
    """ParamSpecs of a scenario as node parameters (``scenario.*``, ``plant_scale.*``)."""
    from heli_common.paramspec import ParamSpec
    from heli_common.rates import RATE_SPECS

    specs = [
        ParamSpec("scenario.initial_position", "float[]", [3.0, -2.0, 0.0], "Initial position, m (world, z up)", -1e6, 1e6, length=3, read_only=True),
        ParamSpec("scenario.initial_yaw", "float", 0.0, "Initial yaw, rad", -10.0, 10.0, read_only=True),
        ParamSpec("scenario.duration_s", "float", 120.0, "Flight length, s of sim time", 1e-3, 1e7, read_only=True),
        ParamSpec("scenario.wind", "str", "paper", "Wind model: paper (eq 5.50) or none", choices=WINDS, read_only=True),
        ParamSpec("scenario.trajectory", "str", "figure8", "Reference: figure8 (eq 5.49), hover, soak or waypoints (scenario.waypoints)",
                  choices=TRAJECTORIES + (WAYPOINTS,), read_only=True),
        ParamSpec("scenario.waypoints", "str", "", "With trajectory waypoints: the waypoint file (CSV t_s,x_m,y_m,z_m[,yaw_rad])",
                  read_only=True),
        ParamSpec("scenario.setpoints", "str", "[]", "Scripted setpoints, JSON [[t_s, x, y, z, yaw], ...] (heli_common/commands.py)",
                  read_only=True),
        SENSOR_SUITE_SPEC,
    ]
    specs += [ParamSpec(f"plant_scale.{n}", "float", 1.0, f"Plant factor on Table 2 parameter {n}", *PLANT_SCALE_RANGE, read_only=True)
              for n in SCALABLE]
    big = NO_LIMIT_PARAM
    specs += [
        ParamSpec("actuators.profile", "str", "ideal", "Actuators: ideal (the paper), ardupilot_sitl, digital_servo or the legacy servo "
                  "(delay, lag, rate, range, flapping)",
                  choices=ACTUATOR_PROFILES, read_only=True),
        ParamSpec("actuators.delay_s", "float", 0.0, "Servo transport delay, s (rounded to physics steps)", 0.0, 10.0, read_only=True),
        ParamSpec("actuators.tau_s", "float[]", [0.0] * 4, "First-order servo lag per actuator [theta_m, theta_t, a_s, b_s], s",
                  0.0, 100.0, length=4, read_only=True),
        ParamSpec("actuators.rate_limit", "float[]", [0.0] * 4, "Servo rate limit per actuator, model units/s (0 = none)",
                  0.0, big, length=4, read_only=True),
        ParamSpec("actuators.range_min", "float[]", [-big] * 4, "Servo range minimum per actuator, model units (-1e6 = none)",
                  -big, big, length=4, read_only=True),
        ParamSpec("actuators.range_max", "float[]", [big] * 4, "Servo range maximum per actuator, model units (1e6 = none)",
                  -big, big, length=4, read_only=True),
        ParamSpec("actuators.flapping_tau_s", "float", 0.0, "Main-rotor flapping lag on a_s, b_s, s", 0.0, 100.0, read_only=True),
    ]
    return list(RATE_SPECS) + specs + imperfection_specs()


def _finite_param(x: float, none: float) -> float:
    return float(x) if math.isfinite(x) else none


def _from_param(x: float, zero_is_none: bool = False) -> float:
    x = float(x)
    if zero_is_none and x == 0.0:
        return math.inf
    if abs(x) >= NO_LIMIT_PARAM:
        return math.copysign(math.inf, x)
    return x


def _sensor_suite_spec():
    from heli_common.paramspec import ParamSpec

    return ParamSpec("scenario.sensor_suite", "str", "", "The sensor suite, JSON of the scenario's sensors: {suite: ...} (every field "
                     "given; empty: perfect sensing, the true state)", read_only=True)


SENSOR_SUITE_SPEC = _sensor_suite_spec()
"""The parameter that carries a scenario's sensor suite to the nodes (the plant, the estimator)."""


def suite_to_parameter(suite: SensorSuite | None) -> str:
    """:data:`SENSOR_SUITE_SPEC`'s value for ``suite``: its file form as JSON ("" for perfect sensing)."""
    return "" if suite is None else json.dumps(suite.to_dict())


def suite_from_parameter(value: str, rates: Rates) -> SensorSuite | None:
    """The suite of a :data:`SENSOR_SUITE_SPEC` value, checked as a scenario file's (raises ScenarioError naming the key)."""
    if not value:
        return None
    try:
        data = json.loads(value)
    except ValueError:
        data = None
    if not isinstance(data, Mapping) or "suite" not in data:
        raise ScenarioError(f"scenario.sensor_suite: expected JSON of a scenario's sensors: {{suite: ...}}, got {value[:80]!r}")
    return suite_from_dict(data, rates)


def scenario_to_parameters(s: Scenario) -> dict[str, Any]:
    out: dict[str, Any] = {
        "scenario.initial_position": [float(v) for v in s.initial_position],
        "scenario.initial_yaw": float(s.initial_yaw),
        "scenario.duration_s": float(s.duration_s),
        "scenario.wind": s.wind,
        "scenario.trajectory": s.trajectory,
        "scenario.waypoints": "" if s.waypoints is None else str(Path(s.waypoints.path).resolve()),
        "scenario.setpoints": json.dumps([[sp.t_s, *sp.position, sp.yaw] for sp in s.setpoints]),
        "scenario.sensor_suite": suite_to_parameter(s.suite),
    } | {f"rates.{k}": v for k, v in asdict(s.rates).items()}
    out.update({f"plant_scale.{n}": float(s.plant_scale.get(n, 1.0)) for n in SCALABLE})
    out.update(imperfections_to_parameters(s.turbulence, s.sensors))
    a = s.actuators
    out.update({
        "actuators.profile": a.profile, "actuators.delay_s": float(a.delay_s), "actuators.tau_s": [float(x) for x in a.tau_s],
        "actuators.rate_limit": [_finite_param(x, 0.0) for x in a.rate_limit],
        "actuators.range_min": [_finite_param(lo, -NO_LIMIT_PARAM) for lo, _ in a.range],
        "actuators.range_max": [_finite_param(hi, NO_LIMIT_PARAM) for _, hi in a.range],
        "actuators.flapping_tau_s": float(a.flapping_tau_s),
    })
    return out


def scenario_from_parameters(v: Mapping[str, Any], read_files: bool = True) -> Scenario:
    """The scenario of a node's parameters; ``read_files`` False keeps a waypoint file's path
    without reading it (a bag's scenario, read back after the file has changed or gone)."""
    scale = {n: float(v[f"plant_scale.{n}"]) for n in SCALABLE if float(v[f"plant_scale.{n}"]) != 1.0}
    turbulence, sensors = imperfections_from_parameters(v)
    rates = Rates.from_parameters(v)
    return Scenario(turbulence=turbulence, sensors=sensors, **commands_from_parameters(v, read_files),
        suite=suite_from_parameter(v.get("scenario.sensor_suite", ""), rates),
        initial_position=tuple(float(x) for x in v["scenario.initial_position"]),
        initial_yaw=float(v["scenario.initial_yaw"]),
        duration_s=float(v["scenario.duration_s"]),
        wind=v["scenario.wind"], plant_scale=scale,
        rates=rates,
        actuators=_actuators_from_parameters(v),
    )


def commands_from_parameters(v: Mapping[str, Any], read_files: bool = True) -> dict[str, Any]:
    """``trajectory``, ``waypoints`` and ``setpoints`` of a scenario from its parameters (raises
    ScenarioError). Parameters of a bag recorded before these existed have none."""
    file, script = v.get("scenario.waypoints", ""), v.get("scenario.setpoints", "[]")
    if v["scenario.trajectory"] == WAYPOINTS and not file:
        raise ScenarioError("scenario.trajectory waypoints: needs scenario.waypoints, the waypoint file")
    try:
        rows = json.loads(script or "[]")
        ok = isinstance(rows, list) and all(isinstance(r, list) and len(r) == 5 for r in rows)
    except ValueError:
        ok = False
    if not ok:
        raise ScenarioError(f"scenario.setpoints: expected JSON [[t_s, x, y, z, yaw], ...], got {script!r}")
    setpoints = setpoints_from_list([{"t_s": r[0], "position": r[1:4], "yaw": r[4]} for r in rows])
    waypoints = None
    if v["scenario.trajectory"] == WAYPOINTS:
        waypoints = load_waypoints(file) if read_files else Waypoints(file, (), (), ())
    return {"trajectory": v["scenario.trajectory"], "waypoints": waypoints, "setpoints": setpoints}


def _actuators_from_parameters(v: Mapping[str, Any]) -> Actuators:
    if v["actuators.profile"] == "ideal":
        return Actuators()
    return Actuators(
        profile=v["actuators.profile"], delay_s=float(v["actuators.delay_s"]), tau_s=tuple(float(x) for x in v["actuators.tau_s"]),  # type: ignore[arg-type]
        rate_limit=tuple(_from_param(x, zero_is_none=True) for x in v["actuators.rate_limit"]),  # type: ignore[arg-type]
        range=tuple((_from_param(lo), _from_param(hi)) for lo, hi in zip(v["actuators.range_min"], v["actuators.range_max"])),
        flapping_tau_s=float(v["actuators.flapping_tau_s"]),
    )


# -- sensor suites: what a vehicle carries, each sensor with its own rate, latency and errors ----
# ``sensors: {suite: NAME, <sensor>: {<field>: value}}`` picks a suite and overrides its sensors'
# fields. ``perfect`` (the default, the paper's) is no sensor model at all: the controller reads
# the true state. Any other suite flies through the estimator (heli_estimator_node.ekf), which
# fuses an IMU with the suite's aiding sensors. Each figure below names its source; a figure
# marked "assumption" is a stated choice, not read off a document. Datasheet figures were taken
# from the datasheets named, as quoted; they could not be re-checked on this machine.

SUITES = ("perfect", "mocap", "rtk_gps_ins", "gps_ins")


@dataclass(frozen=True)
class Imu:
    """Strapdown IMU in the body frame: gyro (rad/s) and accelerometer (specific force, m/s^2).

    Each sample is the mean over its period (a delta-angle / delta-velocity IMU) plus white noise
    of density ``*_noise_density`` (per sqrt(Hz); the sample's sigma is density * sqrt(rate)) and a
    bias that starts at N(0, ``*_bias_sigma``^2) per axis and walks with density ``*_bias_walk``."""

    rate_hz: int = 1000
    gyro_noise_density: float = math.radians(0.014)
    accel_noise_density: float = 175e-6 * 9.80665
    gyro_bias_walk: float = 1e-3
    accel_bias_walk: float = 3e-3
    gyro_bias_sigma: float = math.radians(0.1)
    accel_bias_sigma: float = 0.05


IMU_SOURCES = """rate 1000 Hz: the rate class of flight-controller IMUs (BMI088's gyro runs at up to 2 kHz,
its accelerometer 1.6 kHz) on the plant's 1 kHz physics grid. Noise densities: Bosch BMI088
datasheet (BST-BMI088-DS001), gyro 0.014 deg/s/sqrt(Hz), accelerometer 175 ug/sqrt(Hz) (typical).
Bias random walks 1e-3 rad/s^2/sqrt(Hz) and 3e-3 m/s^3/sqrt(Hz): PX4 EKF2's defaults
EKF2_GYR_B_NOISE and EKF2_ACC_B_NOISE (a filter's process noise, used here as the sensor's: an
assumption). Turn-on biases 0.1 deg/s and 0.05 m/s^2 (1 sigma): an assumption for what is left
after the pre-flight alignment on the pad. Rotor vibration is not modelled."""


@dataclass(frozen=True)
class Mocap:
    """Motion capture: world position (m) and attitude (rad, a small rotation error per axis), white."""

    rate_hz: int = 200
    latency_s: float = 0.010
    position_sigma_m: float = 0.0005
    attitude_sigma_rad: float = math.radians(0.1)


MOCAP_SOURCES = """200 Hz, 10 ms, 0.5 mm, 0.1 deg: an assumption inside the ranges of room-scale optical
systems (Vicon, OptiTrack: 100-240 Hz at full resolution, sub-millimetre marker noise, 5-15 ms
from exposure to the pose on the network, as this project's issue 25 quotes them)."""


@dataclass(frozen=True)
class Gnss:
    """GNSS fix in the local ENU world frame: position with a first-order Gauss-Markov error
    (stationary sigma per axis, correlation time ``correlation_s``; 0: white) and white velocity noise."""

    rate_hz: int = 10
    latency_s: float = 0.1
    horizontal_sigma_m: float = 0.01
    vertical_sigma_m: float = 0.02
    correlation_s: float = 0.0
    velocity_sigma_mps: float = 0.05


GNSS_SOURCES = """RTK (rtk_gps_ins): u-blox ZED-F9P class, 0.01 m + 1 ppm CEP horizontal in RTK fixed
(integration manual), taken as 1 cm per horizontal axis and 2 cm vertical (vertical about twice
horizontal: an assumption), velocity 0.05 m/s (datasheet), 10 Hz. Standard (gps_ins): u-blox
NEO-M8N class, 2.5 m CEP horizontal (datasheet), taken as 1.5 m per axis and 3 m vertical
(assumption), velocity 0.05 m/s, 5 Hz, a Gauss-Markov correlation of 60 s (assumption: the
time scale of the atmospheric and orbit errors; the RTK error is taken as white). Latency 100 ms
(RTK) and 150 ms (standard): assumptions within the 100-200 ms the issue quotes."""


@dataclass(frozen=True)
class Magnetometer:
    """Body-frame magnetic field (uT) of a constant world field, white noise per axis."""

    rate_hz: int = 100
    latency_s: float = 0.01
    sigma_ut: float = 0.5
    field_ut: tuple[float, float, float] = (0.0, 20.0, -45.0)


MAG_SOURCES = """world field (ENU) 20 uT north, 45 uT down: a mid-latitude field (an assumption; set it
per site). 0.5 uT noise at 100 Hz and 10 ms: an assumption for a calibrated magnetometer next to
rotor currents (about 0.6 deg of heading)."""


@dataclass(frozen=True)
class Barometer:
    """Altitude (m) with white noise plus a first-order Gauss-Markov drift; pressure on the wire."""

    rate_hz: int = 50
    latency_s: float = 0.02
    sigma_m: float = 0.1
    drift_sigma_m: float = 0.5
    correlation_s: float = 30.0


BARO_SOURCES = """TE MS5611 class: 0.012 mbar resolution at its highest oversampling (datasheet), about
10 cm of altitude, taken as the white noise; the 0.5 m drift over 30 s (weather, rotor downwash,
temperature) and the 50 Hz, 20 ms: assumptions."""


@dataclass(frozen=True)
class SensorSuite:
    """A vehicle's sensors: an IMU and the aiding sensors the suite has (None: not carried)."""

    name: str
    imu: Imu = field(default_factory=Imu)
    mocap: Mocap | None = None
    gnss: Gnss | None = None
    magnetometer: Magnetometer | None = None
    barometer: Barometer | None = None
    seed: int = 0

    AIDING = ("mocap", "gnss", "magnetometer", "barometer")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"suite": self.name, "seed": self.seed, "imu": asdict(self.imu)}
        for k in self.AIDING:  # null: not carried (the suite's default may carry it)
            v = getattr(self, k)
            d[k] = None if v is None else asdict(v)
            if k == "magnetometer" and v is not None:
                d[k]["field_ut"] = list(v.field_ut)
        return d

    def max_latency_s(self) -> float:
        return max([getattr(self, k).latency_s for k in self.AIDING if getattr(self, k) is not None] + [0.0])


SUITE_DEFAULTS = {
    "mocap": SensorSuite("mocap", mocap=Mocap()),
    "rtk_gps_ins": SensorSuite("rtk_gps_ins", gnss=Gnss(), magnetometer=Magnetometer()),
    "gps_ins": SensorSuite("gps_ins", gnss=Gnss(rate_hz=5, latency_s=0.15, horizontal_sigma_m=1.5, vertical_sigma_m=3.0,
                                                correlation_s=60.0), magnetometer=Magnetometer(), barometer=Barometer()),
}
"""What ``sensors: {suite: NAME}`` starts from (``perfect``: no sensors, the true state)."""
SENSOR_TYPES = {"imu": Imu, "mocap": Mocap, "gnss": Gnss, "magnetometer": Magnetometer, "barometer": Barometer}


def suite_from_dict(data: Mapping[str, Any], rates: Rates) -> SensorSuite | None:
    """``sensors: {suite: ...}`` -> the suite (None for ``perfect``). A sensor's rate must divide
    the IMU's, the IMU's divide the physics rate and be a multiple of the control rate (the
    estimate is read at control ticks); latencies are whole IMU periods (the estimator's step)."""
    checked_keys("sensors", data, ("suite", "seed") + tuple(SENSOR_TYPES))
    name = data["suite"]
    if name not in SUITES:
        raise ScenarioError(f"scenario key 'sensors.suite': expected one of {', '.join(SUITES)}, got {name!r}")
    if name == "perfect":
        extra = sorted(set(data) - {"suite"})
        if extra:
            raise ScenarioError(f"scenario key 'sensors.{extra[0]}': the perfect suite has no sensors to set")
        return None
    suite = SUITE_DEFAULTS[name]
    kw: dict[str, Any] = {}
    if "seed" in data:
        kw["seed"] = _seed("sensors.seed", data["seed"])
    for key, cls in SENSOR_TYPES.items():
        if key not in data:
            continue
        over = data[key]
        base = getattr(suite, key)
        if over is None and key != "imu":
            kw[key] = None
            continue
        if not isinstance(over, Mapping):
            raise ScenarioError(f"scenario key 'sensors.{key}': expected a map of its fields (or null: not carried), got {over!r}")
        base = cls() if base is None else base
        fields = tuple(asdict(base))
        checked_keys(f"sensors.{key}", over, fields)
        vals: dict[str, Any] = {}
        for f, v in over.items():
            k = f"sensors.{key}.{f}"
            if f == "rate_hz":
                if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                    raise ScenarioError(f"scenario key {k!r}: expected a positive integer, got {v!r}")
                vals[f] = v
            elif f == "field_ut":
                vals[f] = tuple(checked_number(k, x, -1e3, high=1e3) for x in (v if isinstance(v, (list, tuple)) and len(v) == 3 else [None]))
                if len(vals[f]) != 3:
                    raise ScenarioError(f"scenario key {k!r}: expected [east, north, up] in uT, got {v!r}")
            else:
                vals[f] = checked_number(k, v, 0.0, high=MAX_DELAY_S if f == "latency_s" else 1e6)
        kw[key] = replace(base, **vals)
    suite = replace(suite, **kw)
    _check_suite_rates(suite, rates)
    return suite


def _check_suite_rates(suite: SensorSuite, rates: Rates) -> None:
    imu = suite.imu.rate_hz
    if rates.physics_hz % imu or imu % rates.control_hz:
        raise ScenarioError(f"scenario key 'sensors.imu.rate_hz': must divide the physics rate ({rates.physics_hz} Hz) and be a "
                            f"multiple of the control rate ({rates.control_hz} Hz), got {imu}")
    for key in SensorSuite.AIDING:
        s = getattr(suite, key)
        if s is None:
            continue
        if imu % s.rate_hz:
            raise ScenarioError(f"scenario key 'sensors.{key}.rate_hz': must divide the IMU rate ({imu} Hz), got {s.rate_hz}")
        periods = s.latency_s * imu
        if abs(periods - round(periods)) > 1e-9 * max(1.0, periods):
            raise ScenarioError(f"scenario key 'sensors.{key}.latency_s': must be a whole number of IMU periods "
                                f"({1000.0 / imu:g} ms at {imu} Hz), got {s.latency_s!r}")
    if suite.mocap is None and suite.gnss is None:
        raise ScenarioError("scenario key 'sensors': a suite needs a position fix (mocap or gnss), or its estimate drifts away")
