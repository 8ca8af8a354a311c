"""Performance indices (Table 3/4) and chattering measures, computed from a flight record.

Definitions (also in the README):

* ``e(k) = || P_d(t_k) - P(t_k) ||``, the Euclidean error norm, over the whole record.
* ``mse_m2`` = mean e^2; ``mae_m`` = mean e; ``iae_m_s`` = trapezoidal integral of e dt.
* ``iae_paper`` = sum of e(k) over 1 ms samples (the convention that matches Table 3's AFSMC
  IAE); when the record is not sampled at 1 ms, e is linearly interpolated onto a 1 ms grid.
* ``mae_after_15s_m``, ``max_error_after_15s_m``: mean and max of e over t >= 15 s.
* ``rise_time_s``: first time e <= 0.1 e(0).
* ``overshoot_pct`` = 100 max(0, max_t (z - z_d)) / 10 m (the climb's height).
* Per actuator (theta_m, theta_t, a_s, b_s), over t >= 15 s of the command sequence (one
  sample per control tick): ``tv_per_s`` = sum |u(k+1) - u(k)| / duration, and ``hf_rms`` =
  RMS of the command after a 4th-order zero-phase Butterworth high-pass at 5 Hz, rad.
* ``hf_rms_norm``: each actuator's ``hf_rms`` divided by its scale, the deflection that moves
  its own channel of U by one unit at the nominal hover trim (:data:`TRIM_SCALES`: theta_m ->
  Tm in N, theta_t -> N in N m, a_s -> M in N m, b_s -> L in N m); the actuators' activity in
  the units of what they move (a radian of theta_t is not a radian of theta_m: about 3.6 N m
  of yaw torque against 265 N of thrust).
* On the virtual control U = [Tm N, L, M, N N m] (the controller's output, before the
  inverter), the same high-pass: ``hf_rms_u`` (N and N m) and ``hf_median_hz_u``, the
  frequency below which half of the high-passed power lies (Welch estimate), Hz.
* ``range_after_15s``: per actuator the [min, max] of the command over t >= 15 s, rad.
* ``diverged``: any non-finite state, an error above 50 m, or a flight that stopped early.
* ``saturation`` (:func:`saturation`), over the control ticks at t >= 15 s:
  ``tilt_limited_fraction``, the fraction of ticks whose demanded force ``m (a + g e3)`` lies
  beyond the tilt limit (the controller clipped it onto the ``tilt_max_deg`` cone; the kernel's
  own test ``hypot(fx, fy) > fz tan(tilt_max)``); ``demanded_tilt_mean_deg``, the mean tilt of the
  demanded force from vertical (before the clip); ``limiter_bias_m_s2`` (x, y), the mean of
  ``(f_limited - f_demanded) / m`` with the controller's (nominal) mass: the acceleration the
  limiter adds to the command on average, which the loop sees as model mismatch (AFSMC's f_hat
  absorbs it); and per actuator ``at_limit_fraction``:
  ``inverter``, the fraction of commands the inverter clamped (the command equals one of its
  limits: a clamp writes the limit itself), and ``servo``, where the actuator profile has a
  finite range, the fraction of commands at or beyond it (the servo clamps them; None for the
  ideal profile). A figure whose inputs the record lacks is None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from scipy.signal import butter, sosfiltfilt, welch

from heli_common.params import NOMINAL
from heli_common.signals import ACTUATOR_NAMES as ACTUATORS

U_CHANNELS = ("Tm_N", "L_Nm", "M_Nm", "N_Nm")
ACTUATOR_CHANNEL = {"theta_m": 0, "theta_t": 3, "a_s": 2, "b_s": 1}
"""The channel of U each actuator mainly moves (eq 2.13): collective -> thrust, tail -> yaw,
longitudinal flapping -> pitch, lateral flapping -> roll."""
AFTER_S = 15.0
CONTROLLER_MASS_KG = NOMINAL.m
"""The mass the controllers compute their force with (they always use the nominal model), kg."""
HIGHPASS_HZ = 5.0
CLIMB_HEIGHT_M = 10.0
DIVERGENCE_M = 50.0


class ExitStatus(Enum):
    """How a flight ended."""

    COMPLETE = "complete"  # flew its whole duration
    DIVERGED = "diverged"  # the state became non-finite or left the reference far behind: stopped early
    INVERTER_REFUSED = "inverter refused"  # the controller asked for a U with no finite Ua: stopped there
    INTERRUPTED = "interrupted"  # Ctrl-C or SIGTERM: the record holds what was flown


@dataclass
class FlightRecord:
    """What the metrics need. Shapes: ``t`` (n,), ``position``/``reference``/``attitude`` (n, 3);
    ``t_command`` (m,), ``actuators`` (m, 4) in rad, ``virtual_control`` (m, 4), ``f_hat`` (m, 6);
    ``actuators_applied`` (m, 4) rad: what the rotor saw at each command's stamp (the plant's
    actuator positions; equal to ``actuators`` with ideal actuators)."""

    t: np.ndarray
    position: np.ndarray
    reference: np.ndarray
    t_command: np.ndarray
    actuators: np.ndarray
    attitude: np.ndarray | None = None
    virtual_control: np.ndarray | None = None
    f_hat: np.ndarray | None = None
    states: np.ndarray | None = None  # (n, 12) full plant states, when the engine has them
    duration_s: float | None = None
    status: ExitStatus = ExitStatus.COMPLETE
    actuator_clamps: int = 0  # commands the inverter clamped (offline engine)
    skipped_messages: int = 0  # bad messages found in a bag and left out (graph engines)
    ticks_without_u: int = 0  # state ticks (the last excepted) with no virtual control in a bag: the controller skipped them
    actuators_applied: np.ndarray | None = None
    sliding: np.ndarray | None = None  # (m, 6) the sliding variables S at the control ticks (offline engine)
    measured: np.ndarray | None = None  # (m, 12) the state the controller read at each tick (offline engine)
    turbulence: np.ndarray | None = None  # (m, 3) the turbulence's disturbance at each tick, m/s^2 (offline engine, when flown)
    demanded_force: np.ndarray | None = None  # (m, 3) world-frame force the position loop demanded, N, before the tilt limiter
    tilt_max_deg: float | None = None  # the controller's tilt limit, deg
    actuator_limits: np.ndarray | None = None  # (4, 2) the inverter's [min, max] per actuator, rad
    servo_range: np.ndarray | None = None  # (4, 2) the servo profile's range per actuator, rad (None: ideal actuators)


def error_norm(rec: FlightRecord) -> np.ndarray:
    return np.linalg.norm(rec.reference - rec.position, axis=1)


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _trim_scales() -> dict[str, float]:
    """Per actuator, rad per unit (N or N m) of its own channel of U at the nominal hover trim:
    1 / |dU_j / dUa_i| by central differences of the nominal rotor map (2.13)."""
    from heli_inverter_node.inverter import forward, hover_trim

    trim = np.array(hover_trim(NOMINAL))
    h = 1e-6
    out = {}
    for i, name in enumerate(ACTUATORS):
        up, down = trim.copy(), trim.copy()
        up[i] += h
        down[i] -= h
        j = ACTUATOR_CHANNEL[name]
        out[name] = float(2 * h / abs(forward(up, NOMINAL)[j] - forward(down, NOMINAL)[j]))
    return out


TRIM_SCALES = _trim_scales()
"""rad per N (theta_m) or per N m (theta_t, a_s, b_s) at the nominal hover trim; see module doc."""


def _median_frequency(x: np.ndarray, fs: float) -> float:
    """The frequency (Hz) below which half of the power of ``x`` above the high-pass corner lies."""
    f, pxx = welch(x, fs=fs, nperseg=min(len(x), 1024))
    keep = f >= HIGHPASS_HZ
    f, pxx = f[keep], pxx[keep]
    total = pxx.sum()
    if not total > 0:
        return float("nan")
    return float(f[np.searchsorted(np.cumsum(pxx), 0.5 * total)])


def chattering(t: np.ndarray, u: np.ndarray, after_s: float = AFTER_S, virtual_control: np.ndarray | None = None) -> dict[str, dict]:
    """Chattering measures over ``t >= after_s`` (see module doc).

    Parameters
    ----------
    t : (m,) array
        Command times, s (one per control tick).
    u : (m, 4) array
        Actuator commands Ua, rad.
    virtual_control : (m, 4) array or None
        The virtual control U at the same ticks, N and N m; without it the ``*_u`` keys are None.
    """
    mask = t >= after_s - 1e-9
    tv: dict[str, float | None] = {}
    hf: dict[str, float | None] = {}
    tt, uu = t[mask], u[mask]
    n = len(tt)
    if n < 16 or not np.all(np.isfinite(uu)):
        none = dict.fromkeys(ACTUATORS)
        return {"tv_per_s": none, "hf_rms": dict(none), "hf_rms_norm": dict(none), "range_after_15s": dict(none),
                "hf_rms_u": dict.fromkeys(U_CHANNELS), "hf_median_hz_u": dict.fromkeys(U_CHANNELS)}
    dt = float(np.median(np.diff(tt)))
    span = n * dt
    sos = butter(4, HIGHPASS_HZ, btype="highpass", fs=1.0 / dt, output="sos")
    for i, name in enumerate(ACTUATORS):
        tv[name] = _f(np.abs(np.diff(uu[:, i])).sum() / span)
        hp = sosfiltfilt(sos, uu[:, i])
        hf[name] = _f(np.sqrt(np.mean(hp * hp)))
    norm = {k: (None if v is None else v / TRIM_SCALES[k]) for k, v in hf.items()}
    rng = {k: [_f(uu[:, i].min()), _f(uu[:, i].max())] for i, k in enumerate(ACTUATORS)}
    hf_u: dict[str, float | None] = dict.fromkeys(U_CHANNELS)
    med_u: dict[str, float | None] = dict.fromkeys(U_CHANNELS)
    if virtual_control is not None and len(virtual_control) == len(t):
        vc = virtual_control[mask]
        if np.all(np.isfinite(vc)):
            for i, name in enumerate(U_CHANNELS):
                hp = sosfiltfilt(sos, vc[:, i])
                hf_u[name] = _f(np.sqrt(np.mean(hp * hp)))
                med_u[name] = _f(_median_frequency(hp, 1.0 / dt))
    return {"tv_per_s": tv, "hf_rms": hf, "hf_rms_norm": norm, "range_after_15s": rng, "hf_rms_u": hf_u, "hf_median_hz_u": med_u}


def servo_range(actuators) -> np.ndarray | None:
    """The (4, 2) ``[min, max]`` range of a :class:`heli_common.scenario.Actuators` profile, or None
    when it has none (the ideal profile, or every bound infinite)."""
    rng = np.array(actuators.range, dtype=float)
    if actuators.profile == "ideal" or not np.isfinite(rng).any():
        return None
    return rng


def tilt_clip(demanded_force: np.ndarray, tilt_max_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The controller's tilt limiter on demanded forces (m, 3), world frame, N: which are clipped
    (m,) (the kernel's test ``hypot(fx, fy) > fz tan(tilt_max)``) and the horizontal force the clip
    adds (m, 2), ``f_limited - f_demanded`` (the clip scales x and y onto the cone, z unchanged)."""
    h = np.hypot(demanded_force[:, 0], demanded_force[:, 1])
    hmax = demanded_force[:, 2] * math.tan(math.radians(tilt_max_deg))
    limited = h > hmax
    scale = np.where(limited, hmax / np.where(limited, h, 1.0), 1.0)
    return limited, (scale - 1.0)[:, None] * demanded_force[:, :2]


def saturation(t: np.ndarray, actuators: np.ndarray, demanded_force: np.ndarray | None = None, tilt_max_deg: float | None = None,
               actuator_limits: np.ndarray | None = None, servo_limits: np.ndarray | None = None, mass_kg: float | None = None,
               after_s: float = AFTER_S) -> dict:
    """How often the loop runs into its limits over ``t >= after_s`` (see module doc).

    Parameters
    ----------
    t : (m,) array
        Control-tick times, s.
    actuators : (m, 4) array
        The commands Ua after the inverter's clamp, rad.
    demanded_force : (m, 3) array or None
        The force the position loop demanded before the tilt limiter, world frame, N.
    tilt_max_deg : float or None
        The controller's tilt limit, deg.
    actuator_limits, servo_limits : (4, 2) arrays or None
        The inverter's clamp and the servo profile's range per actuator, ``[min, max]`` rad.
    mass_kg : float or None
        The mass the controller's force is computed with (for ``limiter_bias_m_s2``).
    """
    mask = t >= after_s - 1e-9
    n = int(mask.sum())
    out: dict = {"tilt_limited_fraction": None, "demanded_tilt_mean_deg": None, "limiter_bias_m_s2": None,
                 "at_limit_fraction": {a: {"inverter": None, "servo": None} for a in ACTUATORS}}
    if n == 0:
        return out
    if demanded_force is not None and tilt_max_deg is not None and len(demanded_force) == len(t):
        f = demanded_force[mask]
        limited, clip = tilt_clip(f, tilt_max_deg)
        out["tilt_limited_fraction"] = _f(np.count_nonzero(limited) / n)
        out["demanded_tilt_mean_deg"] = _f(np.degrees(np.arctan2(np.hypot(f[:, 0], f[:, 1]), f[:, 2])).mean())
        if mass_kg:
            bias = clip.mean(axis=0) / mass_kg
            out["limiter_bias_m_s2"] = {"x": _f(bias[0]), "y": _f(bias[1])}
    ua = actuators[mask]
    for i, name in enumerate(ACTUATORS):
        if actuator_limits is not None:
            lo, hi = actuator_limits[i]
            out["at_limit_fraction"][name]["inverter"] = _f(np.count_nonzero((ua[:, i] == lo) | (ua[:, i] == hi)) / n)
        if servo_limits is not None:
            lo, hi = servo_limits[i]
            out["at_limit_fraction"][name]["servo"] = _f(np.count_nonzero((ua[:, i] <= lo) | (ua[:, i] >= hi)) / n)
    return out


def compute_metrics(rec: FlightRecord) -> dict:
    """All indices of the module doc as a JSON-ready dict (non-finite values become None)."""
    t = rec.t
    e = error_norm(rec)
    finite = bool(np.all(np.isfinite(rec.position)))
    ef = np.where(np.isfinite(e), e, np.inf)
    after = t >= AFTER_S - 1e-9
    grid = np.arange(0.0, t[-1] + 1e-12, 1e-3)
    if len(t) > 1 and abs((t[1] - t[0]) - 1e-3) < 1e-12:
        iae_paper = float(np.sum(e))
    else:
        iae_paper = float(np.sum(np.interp(grid, t, e)))
    e0 = e[0]
    reached = np.nonzero(ef <= 0.1 * e0)[0]
    rise = float(t[reached[0]]) if len(reached) else None
    dz = rec.position[:, 2] - rec.reference[:, 2]
    overshoot = 100.0 * max(0.0, float(np.nanmax(dz))) / CLIMB_HEIGHT_M
    short = rec.duration_s is not None and t[-1] < rec.duration_s - 1e-6
    diverged = bool((not finite) or np.nanmax(ef) > DIVERGENCE_M or rec.status in (ExitStatus.DIVERGED, ExitStatus.INVERTER_REFUSED) or short)
    m = {
        "mse_m2": _f(np.mean(e * e)),
        "mae_m": _f(np.mean(e)),
        "iae_m_s": _f(np.trapezoid(e, t)),
        "iae_paper": _f(iae_paper),
        "mae_after_15s_m": _f(np.mean(e[after])) if after.any() else None,
        "max_error_after_15s_m": _f(np.max(e[after])) if after.any() else None,
        "rise_time_s": rise,
        "overshoot_pct": _f(overshoot),
        "diverged": diverged,
        "sim_time_s": _f(t[-1]),
        "chattering": chattering(rec.t_command, rec.actuators, virtual_control=rec.virtual_control),
        "saturation": saturation(rec.t_command, rec.actuators, rec.demanded_force, rec.tilt_max_deg, rec.actuator_limits, rec.servo_range,
                                 CONTROLLER_MASS_KG),
        # Only the offline engine counts clamps in its record (a bag does not carry them).
        "actuator_clamps": int(rec.actuator_clamps) if rec.states is not None else None,
    }
    return m


def segment_metrics(rec: FlightRecord, starts_s: list[float]) -> list[dict]:
    """Error figures of the stretches of a flight between run-time changes: one dict per segment,
    ``from_s`` (the flight's start, then each of ``starts_s``, s) up to the next, with the mean and
    the largest position error in it (m) and its samples; None where a segment holds none."""
    e = error_norm(rec)
    edges = [float(rec.t[0])] + sorted(t for t in starts_s if rec.t[0] < t <= rec.t[-1])
    out = []
    for i, t0 in enumerate(edges):
        last = i + 1 == len(edges)
        t1 = float(rec.t[-1]) if last else edges[i + 1]
        mask = (rec.t >= t0) & ((rec.t <= t1) if last else (rec.t < t1))
        out.append({"from_s": t0, "to_s": t1, "samples": int(mask.sum()),
                    "mae_m": _f(np.mean(e[mask])) if mask.any() else None, "max_error_m": _f(np.max(e[mask])) if mask.any() else None})
    return out


POSITION_CHANNELS = ("x", "y", "z")
ALL_CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
AT_BOUND = 0.95
"""|f_hat| at or above this fraction of the projection bound theta_max counts as saturated."""
PAPER_WIND = {"x": (40.0, 80.0), "y": (40.0, 80.0), "z": (80.0, 120.0)}
"""Where eq 5.50's wind ``sin(pi t)`` acts on each axis, s."""


def adaptation_metrics(t: np.ndarray, f_hat: np.ndarray, theta_max_position: float, rise_time_s: float | None,
                       wind: str = "paper", after_s: float = AFTER_S) -> dict:
    """What the fuzzy estimate ``f_hat`` does: early saturation, learned bias, wind following.

    Parameters
    ----------
    t : (m,) array
        Control-tick times, s.
    f_hat : (m, 6) array
        The fuzzy estimate of the model mismatch per channel, m/s^2 and rad/s^2.
    theta_max_position : float
        The projection bound on each position weight, m/s^2. With normalised rule strengths
        ``|f_hat| <= theta_max``, equality meaning every active weight at the bound.
    rise_time_s : float or None
        The flight's rise time (:func:`compute_metrics`).

    Returns
    -------
    dict
        ``mean_after_15s`` and ``std_after_15s`` per channel; ``first_at_bound_s`` (first t
        with ``|f_hat| >= 0.95 theta_max`` on any position axis, or None), ``at_bound_before_rise_s``
        (time spent there before the rise time); with the paper's wind, ``wind_gain`` per
        position axis: the amplitude of f_hat's component at the wind's pi rad/s over the
        window where the wind acts on that axis, per m/s^2 of wind (1 would follow the wind).
    """
    after = t >= after_s - 1e-9
    out: dict = {
        "mean_after_15s": {c: _f(v) for c, v in zip(ALL_CHANNELS, f_hat[after].mean(axis=0))} if after.any() else None,
        "std_after_15s": {c: _f(v) for c, v in zip(ALL_CHANNELS, f_hat[after].std(axis=0))} if after.any() else None,
        "theta_max_position": float(theta_max_position),
    }
    sat = np.abs(f_hat[:, :3]).max(axis=1) >= AT_BOUND * theta_max_position if theta_max_position > 0 else np.zeros(len(t), bool)
    idx = np.nonzero(sat)[0]
    out["first_at_bound_s"] = float(t[idx[0]]) if len(idx) else None
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    out["at_bound_before_rise_s"] = float(np.count_nonzero(sat & (t <= rise_time_s)) * dt) if rise_time_s is not None else None
    gains: dict[str, float | None] = {}
    if wind == "paper":
        for i, c in enumerate(POSITION_CHANNELS):
            lo, hi = PAPER_WIND[c]
            w = (t > lo) & (t <= hi)
            if w.sum() < 100:
                gains[c] = None
                continue
            basis = np.column_stack([np.ones(w.sum()), np.sin(np.pi * t[w]), np.cos(np.pi * t[w])])
            coef, *_ = np.linalg.lstsq(basis, f_hat[w, i], rcond=None)
            gains[c] = _f(math.hypot(coef[1], coef[2]))
    out["wind_gain"] = gains or None
    return out
