"""How large the switching gains must be: what the sliding variable sees beyond the switching term.

With ``e = x_d - x`` and ``S = e_dot + c e`` per channel, both laws command
``x_dd_cmd = x_dd_d + c e_dot + k S + eta sw(S) - f_hat`` (f_hat = 0 for SMC), so along a flight

    S_dot = -k S - eta sw(S) - rho - d,

where d is the wind (bounded by D, 5.50) and rho is everything else the plant does differently
from the command: the model mismatch of the full plant against the nominal model, and the
cascade's own residuals (commanded vs achieved acceleration: attitude lag, the tilt limiter's
clip, Tm on the current body axis, the actuator clamps). For SMC rho is the whole of that; for
AFSMC it is what is left after the current estimate, ``rho = theta-tilde^T xi + eps`` (the
paper's eps is the residual at the optimal weights theta*; the one that acts in the loop is
taken at the weights the flight has). With ``L = S^2 / 2``, ``L_dot = S S_dot < 0`` wherever
``eta > -sign(S) rho + D`` (3.35-3.37, 3.47-3.48 before their last step).

The procedure (:func:`evaluate`, ``heli-afsmc bounds``):

1. The design class is the nominal plant and the corners of :func:`design_corners`: the mass
   and the rotor thrust coefficients (Cm1, Cm3, Ct1, Ct3 together) at +-delta, each alone and
   jointly (8 corners).
2. Each plant of the class is flown (offline engine, the scenario with that ``plant_scale``) by
   the controller whose gain is bounded, with the gains under test.
3. rho is reconstructed from the flight record's sliding variables (:func:`sliding_residual`):
   over each control period the command (hence ``eta sw(S_i)``) is held, so the sliding
   dynamics are linear with a constant input and ``rho_i = k (S_i e^(-k dt) - S_(i+1)) /
   (1 - e^(-k dt)) - eta sw(S_i) - d_i``, the period's (exponentially weighted) mean of rho, with
   d_i the known wind at the period's midpoint.
4. The bound of a channel and plant is ``max_(t >= 15 s) LP(-sign(S) rho)``: the Lyapunov
   quantity averaged by a 4th-order zero-phase Butterworth low-pass at 5 Hz (the complement of
   the chattering measure's high-pass), filtered over the whole record (mirror-padded by
   :data:`PAD_S` at both ends) before the window is taken. The average is the point: under
   sign(S) the loop switches at tens to hundreds of Hz and rho carries that switching (the
   flapping-tilted thrust follows the cyclic commands); what the switching term must dominate
   is the Lyapunov derivative's mean over its own period (the equivalent-control view of a
   sliding mode), and averaging the product keeps the part of rho that moves with sign(S),
   which a low-pass of rho alone throws away. The bound of a channel is the largest over every
   plant of the class.
5. The tilt limiter's share. On x and y, rho holds the clip the limiter puts on the commanded
   acceleration, ``(f_limited - f_demanded) / m`` (known exactly from the demanded force the
   controller records). While the force is on the limit that clip is eta's own excess over the
   acceleration the tilt allows, so ``LP(-sign(S) rho)`` grows one for one with eta and no eta
   meets the condition with it: the design iteration on it raised SMC's eta_y from 4.8 to
   42.8 m/s^2 in 8 rounds with the bound still at eta + 1.5, the desired force on the limit on
   every tick. The condition is therefore checked, and the design run, on the averaged bound of
   ``rho - clip`` (``bound``: the mismatch, cascade and other saturation residuals that eta can
   dominate), and the bound with the clip (``bound_with_clip``) is reported beside it with the
   tilt-limited fraction: where that fraction is large, the horizontal loop is on the limiter,
   and its sliding condition holds only on the ticks off it. The condition holds when
   ``eta >= bound + D``.

   Beside it, for comparison, the figure earlier versions used: ``max |LP r|`` of the model
   mismatch alone (``r = f - f_nominal``, AFSMC ``- f_hat``), evaluated at the flight's states
   and commands without the cascade (:func:`model_mismatch`).

The bound depends on eta: :func:`design` iterates ``eta <- design_eta(bound(eta), D)`` from
``eta = design_eta(0, D)``, never lowering a channel, until the rule holds at the eta flown:
``eta >= (1 + margin) (bound(eta) + D)``. Each flight's tilt-limited fraction (metrics.json
``saturation``) is reported with it: a law whose gains keep the desired force on the tilt
limit for more than :data:`TILT_LIMITED_WARN` of the ticks after 15 s is flagged.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from itertools import product

import numpy as np
from numba import njit
from scipy.signal import butter, sosfiltfilt

from heli_afsmc.analysis.metrics import HIGHPASS_HZ, tilt_clip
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
PAD_S = 1.0
"""Mirror padding at each end of a record before the zero-phase low-pass, s: about five time
constants of the 5 Hz 4th-order Butterworth, so that neither end's start-up reaches the window
(a mirror keeps the local mean of a switching signal; an odd extension doubles its last sample)."""
TILT_LIMITED_WARN = 0.05
"""A design whose flights keep the desired force on the tilt limit for more than this fraction of
the ticks after 15 s is flagged: the position loop then runs on the limiter, not on its gains."""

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
    """One plant of the class flown by one controller: per channel (6,), m/s^2 and rad/s^2, inf
    when the flight did not complete."""

    name: str
    plant_scale: dict[str, float]
    averaged: np.ndarray  # max LP(-sign(S) (rho - clip)) over t >= 15 s: the bound the condition uses
    with_clip: np.ndarray  # max LP(-sign(S) rho), the tilt limiter's clip included
    plain: np.ndarray  # max |LP r| of the model mismatch alone, for comparison
    status: str
    mae_after_15s_m: float | None
    tilt_limited_fraction: float | None = None


FIGURES = ("averaged", "with_clip", "plain")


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
        """The bound the condition uses: ``max LP(-sign(S) (rho - clip))`` over the class (6,)."""
        return self.over_class("averaged")

    @property
    def worst_corner(self) -> list[str]:
        """Per channel, the plant that sets the bound."""
        b = np.array([c.averaged for c in self.corners])
        return [self.corners[i].name for i in np.argmax(b, axis=0)]

    @property
    def margin(self) -> np.ndarray:
        """``eta - (bound + D)`` per channel (6,): >= 0 where the condition holds."""
        return self.eta - (self.bound + self.d)

    @property
    def passed(self) -> np.ndarray:
        return self.margin >= 0.0

    @property
    def tilt_limited(self) -> tuple[float | None, str | None]:
        """The largest tilt-limited fraction over the class, and the plant that has it."""
        known = [(c.tilt_limited_fraction, c.name) for c in self.corners if c.tilt_limited_fraction is not None]
        return max(known) if known else (None, None)

    def to_dict(self) -> dict:
        """Per channel: bound, D, eta, margin (absolute and relative to bound + D), pass, the plant
        that sets the bound, and the plain ``max |LP r|`` beside it; per plant; the tilt limiter."""
        need = self.bound + self.d
        plain, with_clip = self.over_class("plain"), self.over_class("with_clip")
        channels = {}
        for i, ch in enumerate(CHANNELS):
            channels[ch] = {
                "bound": _r(self.bound[i]), "D": _r(self.d[i]), "eta": _r(self.eta[i]),
                "margin": _r(self.margin[i]), "margin_rel": _r(self.margin[i] / need[i]) if need[i] > 0 else None,
                "pass": bool(self.passed[i]), "set_by": self.worst_corner[i], "plain_lp_r": _r(plain[i]),
                "bound_with_clip": _r(with_clip[i]), "pass_with_clip": bool(self.eta[i] >= with_clip[i] + self.d[i]),
            }
        tilt, tilt_at = self.tilt_limited
        return {
            "rho": RESIDUAL.get(self.controller, RESIDUAL["smc"]),
            "bound": f"max over t >= 15 s and the class of LP(-sign(S) (rho - clip)), LP a {HIGHPASS_HZ:g} Hz zero-phase low-pass over the "
                     "whole record, clip = the tilt limiter's (f_limited - f_demanded) / m on x, y",
            "bound_with_clip": "the same with the clip: max LP(-sign(S) rho)",
            "plain_lp_r": f"max over t >= 15 s and the class of |LP r|, r = {MISMATCH.get(self.controller, MISMATCH['smc'])} (the model mismatch alone)",
            "channels": channels,
            "corners": {c.name: {"plant_scale": c.plant_scale, "status": c.status, "mae_after_15s_m": c.mae_after_15s_m,
                                 "tilt_limited_fraction": c.tilt_limited_fraction}
                        | {f: dict(zip(CHANNELS, (_r(v) for v in getattr(c, f)))) for f in FIGURES} for c in self.corners},
            "tilt_limited_fraction": tilt, "tilt_limited_set_by": tilt_at,
            "on_tilt_limit": bool(tilt is not None and tilt > TILT_LIMITED_WARN),
            "pass": bool(self.passed.all()),
        }


RESIDUAL = {
    "smc": "rho = -S_dot - k S - eta sw(S) - d: the model mismatch f - f_nominal with the cascade and saturation residuals",
    "afsmc": "rho = -S_dot - k S - eta sw(S) - d = theta-tilde^T xi + eps: the mismatch left by the current f_hat "
             "(not the paper's eps at theta*), with the cascade and saturation residuals",
    "ismc": "rho = -S_dot - k S - eta sw(S) - d on S = e_dot + c e + c_i int(e): the model mismatch f - f_nominal "
            "with the cascade and saturation residuals",
}
"""What rho is for each controller (module doc); a law not listed has no approximation (as SMC)."""
MISMATCH = {"smc": "f - f_nominal", "afsmc": "f - f_nominal - f_hat", "ismc": "f - f_nominal"}


def _r(v: float) -> float | None:
    v = float(v)
    return round(v, 4) if math.isfinite(v) else None


def lowpass_whole(x: np.ndarray, dt: float) -> np.ndarray:
    """``x`` (m, ...) along axis 0 through the 4th-order zero-phase Butterworth low-pass at
    :data:`~heli_afsmc.analysis.metrics.HIGHPASS_HZ`, over the whole record, mirror-padded by
    :data:`PAD_S` at both ends."""
    sos = butter(4, HIGHPASS_HZ, fs=1.0 / dt, output="sos")
    return sosfiltfilt(sos, x, axis=0, padtype="even", padlen=min(len(x) - 1, int(round(PAD_S / dt))))


def sliding_residual(sliding: np.ndarray, dt: float, k: np.ndarray, eta: np.ndarray, boundary_layer: float,
                     d: np.ndarray | None = None) -> np.ndarray:
    """rho over each control period from the sliding variables at its ends (module doc, step 3).

    Parameters
    ----------
    sliding : (m, c) array
        S at the control ticks, ``dt`` s apart.
    k, eta : (c,) arrays
        The reaching and switching gains flown (k > 0).
    boundary_layer : float
        0 for ``sw = sign``, else the width of ``sw(S) = sat(S / boundary_layer)``.
    d : (m - 1, c) array or None
        The known disturbance over each period (the wind at its midpoint; 0 on attitude channels).

    Returns
    -------
    (m - 1, c) array
        ``rho_i = k (S_i e^(-k dt) - S_(i+1)) / (1 - e^(-k dt)) - eta sw(S_i) - d_i``: exact for a
        rho constant over the period, otherwise its mean weighted by ``e^(-k (t_(i+1) - t))``.
    """
    s0, s1 = sliding[:-1], sliding[1:]
    decay = np.exp(-np.asarray(k) * dt)
    rate = np.asarray(k) / -np.expm1(-np.asarray(k) * dt)
    sw = np.sign(s0) if boundary_layer <= 0 else np.clip(s0 / boundary_layer, -1.0, 1.0)
    rho = rate * (s0 * decay - s1) - np.asarray(eta) * sw
    return rho if d is None else rho - d


def averaged_bound(t: np.ndarray, sliding: np.ndarray, rho: np.ndarray, after_s: float = AFTER_S) -> np.ndarray:
    """``max_(t_i >= after_s) LP(-sign(S_i) rho_i)`` per channel, the low-pass over the whole record (c,).

    ``t`` (m,) the control ticks, ``sliding`` (m, c) S at them, ``rho`` (m - 1, c) per period
    (:func:`sliding_residual`)."""
    dt = float(t[1] - t[0])
    lyapunov = lowpass_whole(-np.sign(sliding[:-1]) * rho, dt)
    return lyapunov[t[:-1] >= after_s - 1e-9].max(axis=0)


def flight_bound(record, plant: HeliParams, substeps: int, controller: str, config: ControllerConfig, wind: str,
                 after_s: float = AFTER_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The averaged bound without and with the tilt limiter's clip, and the plain ``max |LP r|``,
    of one offline flight, each (6,).

    Parameters
    ----------
    record : FlightRecord
        An offline record of a flight of ``plant`` by ``controller`` under ``config``; its
        states at the control ticks are ``states[:-1:substeps]``, S is ``record.sliding``.
    wind : str
        The scenario's wind model (subtracted as d), plus the record's turbulence if any.
    """
    from heli_sim_node.wind import wind_acceleration

    t = record.t_command
    dt = float(t[1] - t[0])
    g = config.sections[controller]
    k = np.concatenate([config.k_position, config.k_attitude])
    eta = np.concatenate([g.eta_position, g.eta_attitude])
    d = np.zeros((len(t) - 1, 6))
    d[:, :3] = [wind_acceleration(ti + 0.5 * dt, wind) for ti in t[:-1]]
    if record.turbulence is not None:
        d[:, :3] += record.turbulence[:-1]
    rho = sliding_residual(record.sliding, dt, k, eta, g.boundary_layer, d)
    with_clip = averaged_bound(t, record.sliding, rho, after_s)
    _limited, clip = tilt_clip(record.demanded_force[:-1], config.tilt_max_deg)
    rho[:, :2] -= clip / NOMINAL.m  # the controller's force is computed with the nominal mass
    averaged = averaged_bound(t, record.sliding, rho, after_s)
    r = model_mismatch(record.states[:-1:substeps], record.actuators, plant)
    if controller == "afsmc":
        r = r - record.f_hat
    plain = np.abs(lowpass_whole(r, dt)[t >= after_s - 1e-9]).max(axis=0)
    return averaged, with_clip, plain


def evaluate(scenario: Scenario, config: ControllerConfig, controller: str, corners: Mapping[str, Mapping[str, float]] | None = None,
             eta: np.ndarray | None = None, limits=None, progress: Callable[[str], None] | None = None, lead=None) -> ControllerBounds:
    """Fly every plant of the class with ``controller`` (at ``eta``, default its configured gains)
    and bound what its sliding variables see along each flight (module doc, steps 2-4)."""
    from heli_afsmc.analysis.metrics import ExitStatus, compute_metrics
    from heli_afsmc.engines.offline import fly_scenario

    corners = design_corners(config.design_uncertainty) if corners is None else corners
    eta = gains(config, controller) if eta is None else np.asarray(eta, dtype=float)
    cfg = with_gains(config, controller, eta)
    out = ControllerBounds(controller, eta.copy(), disturbance_vector(config))
    for name, scale in corners.items():
        sc = replace(scenario, plant_scale=dict(scale))
        res = fly_scenario(sc, cfg, controller, limits=limits, lead=lead)
        plant = NOMINAL.scaled(scale)
        tilt = None
        if res.status is ExitStatus.COMPLETE:
            figures = flight_bound(res.record, plant, scenario.rates.substeps, controller, cfg, scenario.wind)
            m = compute_metrics(res.record)
            mae, tilt = m["mae_after_15s_m"], m["saturation"]["tilt_limited_fraction"]
        else:
            figures, mae = (np.full(6, np.inf),) * 3, None
        out.corners.append(CornerFlight(name, dict(scale), *figures, res.status.value, mae, tilt))
        if progress is not None:
            progress(f"{controller} {name}: " + " ".join(f"{v:.3g}" for v in figures[0]) + f"; tilt-limited {tilt}")
    return out


def design(scenario: Scenario, config: ControllerConfig, controller: str, corners=None, max_rounds: int = 12,
           margin: float = DESIGN_MARGIN, step: float = DESIGN_STEP, limits=None, figure: str = "averaged",
           progress: Callable[[str], None] | None = None, lead=None) -> list[ControllerBounds]:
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
        b = evaluate(scenario, config, controller, corners, eta, limits, progress, lead)
        rounds.append(b)
        want = design_eta(np.maximum(b.over_class(figure), 0.0), d, margin, step)
        if np.all(want <= eta + 1e-9) or not np.all(np.isfinite(want)):
            break
        eta = np.maximum(eta, want)
        if progress is not None:
            progress(f"{controller}: next eta " + " ".join(f"{v:.3g}" for v in eta))
    return rounds
