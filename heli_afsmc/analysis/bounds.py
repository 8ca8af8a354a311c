"""How large the switching gains must be: the model mismatch that each controller must dominate.

SMC (3.35-3.37) needs ``eta >= |f - f_nominal| + D`` per channel: it must dominate the whole
difference between the full plant (2.1-2.9) and the nominal affine model (2.10-2.14, 2.21-2.28)
it inverts. AFSMC (3.48) needs only ``eta >= eps_N + D`` where eps_N bounds what is left of
that difference after the fuzzy estimate: ``|f - f_nominal - f_hat|``.

The procedure (:func:`evaluate`, ``heli-afsmc bounds``):

1. The design class is the nominal plant and the corners of :func:`design_corners`: the mass
   and the rotor thrust coefficients (Cm1, Cm3, Ct1, Ct3 together) at +-delta, each alone and
   jointly (8 corners).
2. Each plant of the class is flown (offline engine, the scenario with that ``plant_scale``) by
   the controller whose gain is bounded, with the gains under test.
3. Along that flight's own states, commands, ``f_hat`` and sliding variables S at the control
   ticks, the mismatch ``r`` is evaluated (SMC: ``r = f - f_nominal``; AFSMC: ``r = f -
   f_nominal - f_hat``), without wind (D covers the wind).
4. Per channel and plant, three figures over t >= 15 s:

   * ``low = max_t |lowpass(r)|``, r after a 4th-order zero-phase Butterworth low-pass at 5 Hz
     (the complement of the chattering measure's high-pass): the bound the condition uses.
   * ``pushing = max_t(-sign(S) r)``, unfiltered: what the Lyapunov derivative needs tick by
     tick. With ``e = x_d - x`` the loop gives ``S_dot = -k S - eta sign(S) - r - d``, so
     ``L_dot = S S_dot < 0`` wherever ``eta > -sign(S) r + D`` (3.35-3.37, 3.47-3.48 before
     their last step).
   * ``peak = max_t |r|``, unfiltered: the paper's sufficient form (B; eps_N with ``|eps| < eps_N``).

   The bound of a channel is the largest over every plant of the class; the condition holds when
   ``eta >= bound + D``. The unfiltered figures are reported beside it with their own pass.

Why the low-pass: the part of r above 5 Hz is made by the switching itself. The commands switch
at tens to hundreds of Hz; the flapping-tilted thrust (``Tm sin a_s``, ``-Tm sin b_s``, left out of
the nominal model) follows the flapping commands that carry the switching, so that part of r grows
with eta, faster than eta: on both unfiltered figures the design iteration below has no fixed
point, on the nominal plant already (``heli-afsmc bounds --design`` with ``figure`` ``pushing`` or
``peak``; README "Switching gains"). What the switching term has to dominate on average over its
own period (the equivalent-control view of a sliding mode) is the mismatch below the switching
band.

The bound depends on eta: :func:`design` iterates ``eta <- design_eta(bound(eta), D)`` from
``eta = design_eta(0, D)``, never lowering a channel, until the rule holds at the eta flown:
``eta >= (1 + margin) (bound(eta) + D)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from itertools import product

import numpy as np
from numba import njit
from scipy.signal import butter, sosfiltfilt

from heli_afsmc.analysis.metrics import HIGHPASS_HZ
from heli_common.params import NOMINAL, HeliParams
from heli_common.rotations import euler_rate_matrix
from heli_common.scenario import Scenario
from heli_controller_node.config import ControllerConfig, SwitchingGains
from heli_inverter_node.inverter import forward
from heli_sim_node.dynamics import derivative_into, forces_into, pack

CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
AFTER_S = 15.0
"""The conditions are checked after the climb's transient, as the paper's tracking claims are."""
DESIGN_MARGIN = 0.10
"""Relative margin of the design rule ``eta = ceil((1 + margin) (bound + D), step)``."""
DESIGN_STEP = 0.1
"""Gains are rounded up to this step (m/s^2 or rad/s^2)."""

GROUPS: dict[str, tuple[str, ...]] = {
    "m": ("m",),
    "rotor": ("Cm1", "Cm3", "Ct1", "Ct3"),
}
"""The parameter groups of the design class; each group is scaled as one factor.

The inertias are not in the class: an inertia error multiplies the commanded angular
acceleration, which the position loop's sign(S) makes large through the command filter, and with
``"J": ("Ixx", "Iyy", "Izz", "Ixz")`` added at +-20 % the design iteration has no fixed point
(README "Switching gains")."""


@njit(cache=True)
def _mismatch_into(states, uas, u_nominal, plant, nominal, out):
    """``out[i]`` (6,) <- full-plant minus nominal-model ``[V_dot, omega_dot]`` at tick ``i``."""
    f = np.empty(10)
    fn = np.zeros(10)
    k = np.empty(12)
    kn = np.empty(12)
    calm = np.zeros(3)
    for i in range(states.shape[0]):
        forces_into(plant, uas[i], f)
        derivative_into(states[i], f, plant, calm, k)
        # The nominal model (2.10-2.14): the thrust Tm along body z and the torques Q of the
        # simplified rotor map, through the same rigid body with the nominal mass and inertia.
        fn[2:6] = u_nominal[i]
        derivative_into(states[i], fn, nominal, calm, kn)
        for j in range(3):
            out[i, j] = k[3 + j] - kn[3 + j]
            out[i, 3 + j] = k[9 + j] - kn[9 + j]


def model_mismatch(states: np.ndarray, actuators: np.ndarray, plant: HeliParams, nominal: HeliParams = NOMINAL) -> np.ndarray:
    """Full-plant minus nominal-model second derivatives of ``[P, gamma]``, shape (m, 6).

    Parameters
    ----------
    states : (m, 12) array
        Plant states at the control ticks (the layout of :mod:`heli_common.signals`).
    actuators : (m, 4) array
        The commands ``Ua`` held from those ticks, rad.
    plant, nominal : HeliParams
        Parameters of the plant evaluated and of the controller's model. No wind.

    Returns
    -------
    (m, 6) array
        World-frame acceleration difference, m/s^2, then the Euler-angle acceleration
        difference ``H(gamma) (omega_dot - omega_dot_nominal)``, rad/s^2 (the ``H_dot omega``
        term is the same in both and cancels).
    """
    states = np.ascontiguousarray(states, dtype=float)
    actuators = np.ascontiguousarray(actuators, dtype=float)
    u_nominal = np.array([forward(ua, nominal) for ua in actuators]).reshape(-1, 4)
    out = np.empty((len(states), 6))
    _mismatch_into(states, actuators, u_nominal, pack(plant), pack(nominal), out)
    h = np.array([euler_rate_matrix(s[6], s[7]) for s in states]).reshape(-1, 3, 3)
    out[:, 3:] = np.einsum("nij,nj->ni", h, out[:, 3:])
    return out


def design_corners(delta: float) -> dict[str, dict[str, float]]:
    """The corners of the +-``delta`` design class as ``plant_scale`` maps, by name.

    Each of the groups :data:`GROUPS` alone at ``1 +- delta`` (``"m+"``, ``"m-"``,
    ``"rotor+"``, ``"rotor-"``), and every joint combination (``"m+ rotor-"``: heavier with
    weaker rotors, the corner of ``config/scenarios/heavy_weak.yaml``, and the other three). The
    nominal plant (empty map) comes first.
    """
    corners: dict[str, dict[str, float]] = {"nominal": {}}
    for group, names in GROUPS.items():
        for sign, label in ((1.0, "+"), (-1.0, "-")):
            corners[f"{group}{label}"] = dict.fromkeys(names, 1.0 + sign * delta)
    for signs in product((1.0, -1.0), repeat=len(GROUPS)):
        label = " ".join(f"{g}{'+' if s > 0 else '-'}" for g, s in zip(GROUPS, signs))
        corners[label] = {n: 1.0 + s * delta for names, s in zip(GROUPS.values(), signs) for n in names}
    return corners


def disturbance_vector(config: ControllerConfig) -> np.ndarray:
    """D per channel (6,): the wind bound on x, y, z and 0 on the attitude channels (5.50)."""
    return np.concatenate([config.disturbance_bound, np.zeros(3)])


def gains(config: ControllerConfig, controller: str) -> np.ndarray:
    """The configured eta of ``controller`` per channel (6,)."""
    g: SwitchingGains = getattr(config, controller)
    return np.concatenate([g.eta_position, g.eta_attitude])


def with_gains(config: ControllerConfig, controller: str, eta: np.ndarray) -> ControllerConfig:
    """``config`` with ``controller``'s eta replaced by ``eta`` (6,)."""
    g: SwitchingGains = getattr(config, controller)
    eta = np.asarray(eta, dtype=float)
    return config.with_section(controller, replace(g, eta_position=eta[:3].copy(), eta_attitude=eta[3:].copy()))


def design_eta(bound: np.ndarray, d: np.ndarray, margin: float = DESIGN_MARGIN, step: float = DESIGN_STEP) -> np.ndarray:
    """The design rule: ``ceil((1 + margin) (bound + D) / step) step`` per channel."""
    need = (1.0 + margin) * (np.asarray(bound) + np.asarray(d))
    return np.round(np.ceil(np.round(need / step, 9)) * step, 9)  # decimal values, as written in the parameter file


@dataclass
class CornerFlight:
    """One plant of the class flown by one controller: three figures of the mismatch r per channel
    over t >= 15 s, each (6,) in m/s^2 and rad/s^2, inf when the flight did not complete."""

    name: str
    plant_scale: dict[str, float]
    low: np.ndarray  # max |lowpass(r)|: the figure the condition uses
    pushing: np.ndarray  # max (-sign(S) r), instantaneous
    peak: np.ndarray  # max |r|, instantaneous
    status: str
    mae_after_15s_m: float | None


FIGURES = ("low", "pushing", "peak")


@dataclass
class ControllerBounds:
    """The condition of one controller over the class, at the gains ``eta`` it was flown with."""

    controller: str
    eta: np.ndarray  # (6,) configured (flown) eta
    d: np.ndarray  # (6,) D
    corners: list[CornerFlight] = field(default_factory=list)

    def over_class(self, figure: str) -> np.ndarray:
        """Per channel, the largest ``figure`` (one of :data:`FIGURES`) over every plant (6,)."""
        return np.max([getattr(c, figure) for c in self.corners], axis=0)

    @property
    def bound(self) -> np.ndarray:
        """The bound the condition uses: ``max |lowpass(r)|`` over the class (6,)."""
        return self.over_class("low")

    @property
    def worst_corner(self) -> list[str]:
        """Per channel, the plant that sets the bound."""
        b = np.array([c.low for c in self.corners])
        return [self.corners[i].name for i in np.argmax(b, axis=0)]

    @property
    def margin(self) -> np.ndarray:
        """``eta - (bound + D)`` per channel (6,): >= 0 where the condition holds."""
        return self.eta - (self.bound + self.d)

    @property
    def passed(self) -> np.ndarray:
        return self.margin >= 0.0

    def to_dict(self) -> dict:
        """Per channel: bound, D, eta, margin (absolute and relative to bound + D), pass, the plant
        that sets the bound, and the two unfiltered figures with their own pass; per plant."""
        need = self.bound + self.d
        pushing, peak = self.over_class("pushing"), self.over_class("peak")
        channels = {}
        for i, ch in enumerate(CHANNELS):
            channels[ch] = {
                "bound": _r(self.bound[i]), "D": _r(self.d[i]), "eta": _r(self.eta[i]),
                "margin": _r(self.margin[i]), "margin_rel": _r(self.margin[i] / need[i]) if need[i] > 0 else None,
                "pass": bool(self.passed[i]), "set_by": self.worst_corner[i],
                "unfiltered_pushing": _r(pushing[i]), "pass_unfiltered_pushing": bool(self.eta[i] >= pushing[i] + self.d[i]),
                "unfiltered_peak": _r(peak[i]), "pass_unfiltered_peak": bool(self.eta[i] >= peak[i] + self.d[i]),
            }
        r = "f - f_nominal" if self.controller == "smc" else "f - f_nominal - f_hat"
        return {
            "r": r,
            "bound": f"max over t >= 15 s and the class of |r| after a {HIGHPASS_HZ:g} Hz zero-phase low-pass",
            "unfiltered_pushing": "max of -sign(S) r (instantaneous)", "unfiltered_peak": "max |r| (instantaneous)",
            "channels": channels,
            "corners": {c.name: {"plant_scale": c.plant_scale, "status": c.status, "mae_after_15s_m": c.mae_after_15s_m}
                        | {f: dict(zip(CHANNELS, (_r(v) for v in getattr(c, f)))) for f in FIGURES} for c in self.corners},
            "pass": bool(self.passed.all()),
        }


def _r(v: float) -> float | None:
    v = float(v)
    return round(v, 4) if math.isfinite(v) else None


def flight_bound(record, sliding: np.ndarray, plant: HeliParams, substeps: int, subtract_f_hat: bool,
                 after_s: float = AFTER_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``max_t |lowpass(r)|``, ``max_t(-sign(S) r)`` and ``max_t |r|`` per channel over ``t >= after_s``, each (6,).

    The low-pass is the complement of the chattering measure's high-pass (4th-order zero-phase
    Butterworth at :data:`~heli_afsmc.analysis.metrics.HIGHPASS_HZ`).

    Parameters
    ----------
    record : FlightRecord
        An offline record of a flight of ``plant``; its states at the control ticks are
        ``states[:-1:substeps]``.
    sliding : (m, 6) array
        S at the same ticks.
    subtract_f_hat : bool
        ``r = f - f_nominal - f_hat`` (AFSMC) instead of ``f - f_nominal``.
    """
    after = record.t_command >= after_s - 1e-9
    states = record.states[:-1:substeps][after]
    r = model_mismatch(states, record.actuators[after], plant)
    if subtract_f_hat:
        r = r - record.f_hat[after]
    pushing = -np.sign(sliding[: len(record.t_command)][after]) * r
    dt = float(record.t_command[1] - record.t_command[0])
    low = sosfiltfilt(butter(4, HIGHPASS_HZ, fs=1.0 / dt, output="sos"), r, axis=0)
    return np.abs(low).max(axis=0), pushing.max(axis=0), np.abs(r).max(axis=0)


def evaluate(scenario: Scenario, config: ControllerConfig, controller: str, corners: Mapping[str, Mapping[str, float]] | None = None,
             eta: np.ndarray | None = None, limits=None, progress: Callable[[str], None] | None = None) -> ControllerBounds:
    """Fly every plant of the class with ``controller`` (at ``eta``, default its configured gains)
    and bound the instantaneous mismatch along each flight (module doc, steps 2-4)."""
    from heli_afsmc.analysis.metrics import ExitStatus, compute_metrics
    from heli_afsmc.engines.offline import fly_scenario

    corners = design_corners(config.design_uncertainty) if corners is None else corners
    eta = gains(config, controller) if eta is None else np.asarray(eta, dtype=float)
    cfg = with_gains(config, controller, eta)
    out = ControllerBounds(controller, eta.copy(), disturbance_vector(config))
    for name, scale in corners.items():
        sc = replace(scenario, plant_scale=dict(scale))
        res = fly_scenario(sc, cfg, controller, limits=limits)
        plant = NOMINAL.scaled(scale)
        if res.status is ExitStatus.COMPLETE:
            figures = flight_bound(res.record, res.record.sliding, plant, scenario.rates.substeps, controller == "afsmc")
            mae = compute_metrics(res.record)["mae_after_15s_m"]
        else:
            figures, mae = (np.full(6, np.inf),) * 3, None
        out.corners.append(CornerFlight(name, dict(scale), *figures, res.status.value, mae))
        if progress is not None:
            progress(f"{controller} {name}: " + " ".join(f"{v:.3g}" for v in figures[0]))
    return out


def design(scenario: Scenario, config: ControllerConfig, controller: str, corners=None, max_rounds: int = 12,
           margin: float = DESIGN_MARGIN, step: float = DESIGN_STEP, limits=None, figure: str = "low",
           progress: Callable[[str], None] | None = None) -> list[ControllerBounds]:
    """The fixed-point iteration that sets ``controller``'s eta (module doc).

    Starts from ``eta = design_eta(0, D)`` and flies the class; while the rule fails at the
    eta flown, raises every channel to ``max(eta, design_eta(bound(eta), D))`` and flies again.
    Never lowering a channel makes the sequence monotone: it stops once the rule holds, or at
    ``max_rounds``. ``figure`` names the bound iterated on (:data:`FIGURES`). Returns every round; the
    last one's eta is the design when its rule held.
    """
    d = disturbance_vector(config)
    eta = design_eta(np.zeros(6), d, margin, step)
    rounds = []
    for _ in range(max_rounds):
        b = evaluate(scenario, config, controller, corners, eta, limits, progress)
        rounds.append(b)
        want = design_eta(np.maximum(b.over_class(figure), 0.0), d, margin, step)
        if np.all(want <= eta + 1e-9) or not np.all(np.isfinite(want)):
            break
        eta = np.maximum(eta, want)
        if progress is not None:
            progress(f"{controller}: next eta " + " ".join(f"{v:.3g}" for v in eta))
    return rounds
