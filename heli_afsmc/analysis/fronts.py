"""Fronts: tracking error against control activity over an ensemble, and the verdict drawn from them.

A front is one controller flown at several aggressiveness scales s over the same ensemble of
plants (:mod:`heli_afsmc.front` flies it). Per flight it has ``mae_after_15s_m`` and an
*activity*, one scalar of the high-frequency content of the virtual control U:

    activity = hf(Tm) / T0 + (hf(L) + hf(M) + hf(N)) / Q0

with ``hf`` the RMS of each channel after the 5 Hz zero-phase high-pass over t >= 15 s
(:func:`heli_afsmc.analysis.metrics.chattering`, ``hf_rms_u``), and the hover-trim scales of
the nominal Table 2 plant (:func:`hover_trim_scales`): T0 = m g, the main rotor's thrust in
level hover (the trim's Tm), and Q0 = Cqm T0^1.5 + Dqm, the main rotor's reaction torque at that
thrust (2.16), the torque the hover trim balances. A unit of activity is one hover thrust of
thrust chatter, or one hover rotor torque of moment chatter; the sum is dimensionless.

Statistics (every one computed over the plants of the ensemble, paired):

* a point (controller, s): the median over the plants of MAE, activity, each channel's hf RMS
  and the tilt-limited fraction, with 95 % percentile-bootstrap intervals (resampling plants);
  a flight that diverged or failed counts as infinitely bad in MAE and activity (the median
  stays finite while fewer than half fail); its divergence rate k / N with the Wilson interval.
* a controller's front: its points with finite medians, cut to the non-dominated ones (no other
  point has both lower activity and lower MAE: :func:`pareto`), joined by straight lines in
  log(activity)-log(MAE).
* the verdict (:func:`verdict`): over the activity range both fronts cover, the geometric mean
  of AFSMC's MAE over SMC's at the same activity (the mean of the log ratio over log activity,
  integrated exactly between breakpoints); the same with the axes swapped for the activity ratio
  at matched MAE; intervals by resampling the plants (the same resample for every controller
  and scale, so the pairing is kept) and recomputing the fronts and the ratio.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from heli_afsmc.analysis.metrics import U_CHANNELS

BOOTSTRAP = 2000
"""Bootstrap resamples of the plants for every interval."""
CONFIDENCE = 0.95
SATURATED = 0.05
"""A point whose median tilt-limited fraction exceeds this rides the tilt limit (marked in the figure)."""


def hover_trim_scales(params=None) -> dict[str, float]:
    """The activity's scale per channel of U: T0 = m g (N) for Tm and Q0 = Cqm T0^1.5 + Dqm (N m)
    for L, M and N, from the nominal Table 2 plant (module doc)."""
    from heli_common.params import NOMINAL
    from heli_common.rotor import rotor_torque

    p = params or NOMINAL
    t0 = p.m * p.g
    q0 = float(rotor_torque(p.Cqm, p.Dqm, t0))
    return {"Tm_N": float(t0), "L_Nm": q0, "M_Nm": q0, "N_Nm": q0}


TRIM_SCALES_U = hover_trim_scales()


def activity(hf_rms_u: Mapping[str, float | None]) -> float | None:
    """The scalar activity of one flight from its ``hf_rms_u`` (None if a channel has none)."""
    vals = [hf_rms_u.get(k) for k in U_CHANNELS]
    if any(v is None or not math.isfinite(v) for v in vals):
        return None
    return float(sum(v / TRIM_SCALES_U[k] for k, v in zip(U_CHANNELS, vals)))


def resamples(n: int, rng: np.random.Generator, count: int = BOOTSTRAP) -> np.ndarray:
    """(count, n) plant indices drawn with replacement: one paired resample per row."""
    return rng.integers(0, n, size=(count, n))


def _quantiles(x: np.ndarray) -> tuple[float, float]:
    """The two-sided CONFIDENCE interval of bootstrap values ``x``; order statistics, never
    interpolated (an infinite median stays infinite, not nan)."""
    a = (1.0 - CONFIDENCE) / 2.0
    lo, hi = np.quantile(x, [a, 1.0 - a], method="inverted_cdf")
    return float(lo), float(hi)


def median_interval(values: np.ndarray, idx: np.ndarray) -> tuple[float, float, float]:
    """Median of ``values`` (n,) and its percentile-bootstrap interval over resamples ``idx``
    (B, n). NaN entries (no value) are left out; all NaN gives nans."""
    values = np.asarray(values, dtype=float)
    if np.isnan(values).all():
        return math.nan, math.nan, math.nan
    with warnings.catch_warnings():  # a resample may hold only flights without a value: its median is nan, left out
        warnings.simplefilter("ignore", RuntimeWarning)
        boot = np.nanmedian(values[idx], axis=1)
    lo, hi = _quantiles(boot[~np.isnan(boot)])
    return float(np.nanmedian(values)), lo, hi


def median_ratio_interval(a: np.ndarray, b: np.ndarray, idx: np.ndarray) -> tuple[float, float, float]:
    """median(a) / median(b) of two rows of values (n,) over the same plants, NaN entries left
    out, and its percentile-bootstrap interval over the paired resamples ``idx`` (B, n): each
    resample takes the same plants for both. A resample in which either has no value is left
    out; nans when either row has none."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if np.isnan(a).all() or np.isnan(b).all():
        return math.nan, math.nan, math.nan
    with warnings.catch_warnings():  # as in median_interval: a resample without a value gives nan, left out
        warnings.simplefilter("ignore", RuntimeWarning)
        boot = np.nanmedian(a[idx], axis=1) / np.nanmedian(b[idx], axis=1)
    lo, hi = _quantiles(boot[np.isfinite(boot)])
    return float(np.nanmedian(a) / np.nanmedian(b)), lo, hi


@dataclass(frozen=True)
class Curve:
    """One controller's points in order of scale: median activity and MAE (inf where half or more failed)."""

    scales: np.ndarray  # (S,)
    activity: np.ndarray  # (S,)
    mae: np.ndarray  # (S,) m


def pareto(activity: np.ndarray, mae: np.ndarray) -> np.ndarray:
    """Indices of the finite, non-dominated points, by increasing activity (so MAE strictly
    decreases): a point is dropped when another has activity and MAE no larger, one of them smaller."""
    a, m = np.asarray(activity, float), np.asarray(mae, float)
    ok = np.nonzero(np.isfinite(a) & np.isfinite(m) & (a > 0) & (m > 0))[0]
    order = ok[np.lexsort((m[ok], a[ok]))]
    keep, best = [], math.inf
    for i in order:
        if m[i] < best:
            keep.append(i)
            best = m[i]
    return np.array(keep, dtype=int)


def _log_mean_ratio(xa: np.ndarray, ya: np.ndarray, xb: np.ndarray, yb: np.ndarray) -> tuple[float, float, float, float, float] | None:
    """Two curves y(x) given by increasing breakpoints (log x, log y), linear between them.

    Over the overlap of their x ranges: (exp of the mean of ya - yb over x, exp of its min, exp
    of its max, overlap low, overlap high) in the original units, or None when they do not
    overlap. ya - yb is linear between the merged breakpoints, so the trapezoid rule is exact.
    A curve of one point covers that x alone: the overlap is the point, the ratio the one there."""
    lo, hi = max(xa[0], xb[0]), min(xa[-1], xb[-1])
    if hi < lo:
        return None
    grid = np.unique(np.concatenate([[lo, hi], xa[(xa > lo) & (xa < hi)], xb[(xb > lo) & (xb < hi)]]))
    d = np.interp(grid, xa, ya) - np.interp(grid, xb, yb)
    mean = float(d[0]) if hi == lo else float(np.sum((d[1:] + d[:-1]) * np.diff(grid)) / 2.0 / (hi - lo))
    return math.exp(mean), math.exp(d.min()), math.exp(d.max()), math.exp(lo), math.exp(hi)


def matched(a: Curve, b: Curve) -> dict[str, tuple | None]:
    """Curve ``a`` against ``b`` on their Pareto fronts (module doc).

    Returns
    -------
    dict
        ``mae_ratio``: (geometric-mean MAE ratio a / b at matched activity, its min, its max,
        activity low, activity high) or None; ``activity_ratio``: the same for the activity
        ratio a / b at matched MAE, over MAE low, high.
    """
    pa, pb = pareto(a.activity, a.mae), pareto(b.activity, b.mae)
    if len(pa) == 0 or len(pb) == 0:
        return {"mae_ratio": None, "activity_ratio": None}
    la, ma = np.log(a.activity[pa]), np.log(a.mae[pa])
    lb, mb = np.log(b.activity[pb]), np.log(b.mae[pb])
    return {"mae_ratio": _log_mean_ratio(la, ma, lb, mb),
            # MAE falls along a Pareto front: reversed, log MAE is increasing and activity a function of it
            "activity_ratio": _log_mean_ratio(ma[::-1], la[::-1], mb[::-1], lb[::-1])}


@dataclass
class Ensemble:
    """Per-flight values of a front study on arrays (controller, scale, plant).

    ``mae`` and ``activity`` are inf for a flight that diverged or failed; ``channels`` holds
    each channel's hf RMS of U (nan when failed); ``tilt`` the tilt-limited fraction (nan where
    a flight has none); ``failed`` and ``diverged`` are booleans."""

    controllers: list[str]
    laws: dict[str, str]
    scales: np.ndarray  # (S,)
    plants: list[int]
    mae: np.ndarray  # (C, S, N)
    activity: np.ndarray
    channels: dict[str, np.ndarray]
    tilt: np.ndarray
    diverged: np.ndarray
    failed: np.ndarray
    errors: int = 0
    extra: dict = field(default_factory=dict)

    def curve(self, c: int, idx: np.ndarray | None = None) -> Curve:
        """Controller ``c``'s median points over all plants, or over the resample ``idx`` (n,)."""
        sel = slice(None) if idx is None else idx
        return Curve(self.scales, np.median(self.activity[c][:, sel], axis=1), np.median(self.mae[c][:, sel], axis=1))


TILT_KEY = "saturation.tilt_limited_fraction"


def ensemble_from_rows(rows: Sequence[Mapping]) -> Ensemble:
    """The arrays of the flights of a front (``front.parquet``'s rows: ``controller_name``,
    ``law``, ``scale``, ``sample``, ``status``, ``mae_after_15s_m``, ``activity``,
    ``chattering.hf_rms_u.*``, the tilt-limited fraction). Every (controller, scale, plant)
    must be present exactly once; raises ValueError otherwise."""
    controllers = list(dict.fromkeys(r["controller_name"] for r in rows))
    scales = np.array(sorted({float(r["scale"]) for r in rows}))
    plants = sorted({int(r["sample"]) for r in rows})
    shape = (len(controllers), len(scales), len(plants))
    ci, si, pi = ({v: i for i, v in enumerate(x)} for x in (controllers, scales.tolist(), plants))
    mae, act, tilt = np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan)
    chans = {k: np.full(shape, np.nan) for k in U_CHANNELS}
    diverged, failed, seen = np.zeros(shape, bool), np.zeros(shape, bool), np.zeros(shape, bool)
    laws, errors = {}, 0
    for r in rows:
        at = (ci[r["controller_name"]], si[float(r["scale"])], pi[int(r["sample"])])
        if seen[at]:
            raise ValueError(f"front: two flights of {r['controller_name']} at scale {r['scale']:g}, plant {r['sample']}")
        seen[at] = True
        laws[r["controller_name"]] = r.get("law", "")
        ok = r["status"] == "ok" and r.get("mae_after_15s_m") is not None and r.get("activity") is not None
        diverged[at] = r["status"] == "diverged"
        errors += r["status"] == "error"
        failed[at] = not ok
        mae[at] = r["mae_after_15s_m"] if ok else math.inf
        act[at] = r["activity"] if ok else math.inf
        for k in U_CHANNELS:
            v = r.get(f"chattering.hf_rms_u.{k}")
            chans[k][at] = v if ok and v is not None else math.nan
        v = None if r["status"] == "error" else r[TILT_KEY]  # a flight that raised has no metrics; None: no tick after 15 s
        tilt[at] = math.nan if v is None else v
    if not seen.all():
        c, s, p = (int(i[0]) for i in np.nonzero(~seen))
        raise ValueError(f"front: no flight of {controllers[c]} at scale {scales[s]:g}, plant {plants[p]}")
    return Ensemble(controllers, laws, scales, plants, mae, act, chans, tilt, diverged, failed, errors)


def point_table(ens: Ensemble, idx: np.ndarray) -> list[dict]:
    """Per (controller, scale): medians with intervals over the resamples ``idx`` (B, N), and the divergence rate."""
    from heli_afsmc.sweep_report import wilson

    n = len(ens.plants)
    out = []
    for c, name in enumerate(ens.controllers):
        for s, scale in enumerate(ens.scales):
            row = {"controller": name, "law": ens.laws.get(name, ""), "scale": float(scale), "plants": n,
                   "mae_after_15s_m": median_interval(ens.mae[c, s], idx), "activity": median_interval(ens.activity[c, s], idx),
                   "hf_rms_u": {k: median_interval(v[c, s], idx) for k, v in ens.channels.items()},
                   "tilt_limited_fraction": median_interval(ens.tilt[c, s], idx),
                   "diverged": int(ens.diverged[c, s].sum()), "failed": int(ens.failed[c, s].sum())}
            row["divergence_rate"] = (row["diverged"] / n, *wilson(row["diverged"], n))
            out.append(row)
    return out


@dataclass(frozen=True)
class Verdict:
    """AFSMC (``a``) against SMC (``b``) on their fronts, with bootstrap intervals; None where the fronts do not overlap."""

    a: str
    b: str
    mae_ratio: float | None  # geometric mean of MAE_a / MAE_b at matched activity
    mae_ratio_interval: tuple[float, float] | None
    mae_ratio_span: tuple[float, float] | None  # its min and max over the overlap (point estimate)
    activity_overlap: tuple[float, float] | None
    activity_ratio: float | None  # geometric mean of activity_a / activity_b at matched MAE
    activity_ratio_interval: tuple[float, float] | None
    activity_ratio_span: tuple[float, float] | None
    mae_overlap: tuple[float, float] | None  # m
    resamples: int
    defined: tuple[int, int]  # resamples in which each ratio exists (the fronts overlap)


def _summary(values: list[float]) -> tuple[tuple[float, float] | None, int]:
    v = np.array(values, float)
    return (_quantiles(v) if len(v) else None), len(v)


def verdict(ens: Ensemble, idx: np.ndarray, a: str = "afsmc", b: str = "smc") -> Verdict | None:
    """The verdict of the module doc from ``ens`` and the resamples ``idx`` (B, N); None without both controllers."""
    if a not in ens.controllers or b not in ens.controllers:
        return None
    ia, ib = ens.controllers.index(a), ens.controllers.index(b)
    point = matched(ens.curve(ia), ens.curve(ib))
    boot_m, boot_a = [], []
    for row in idx:
        m = matched(ens.curve(ia, row), ens.curve(ib, row))
        if m["mae_ratio"] is not None:
            boot_m.append(m["mae_ratio"][0])
        if m["activity_ratio"] is not None:
            boot_a.append(m["activity_ratio"][0])
    ci_m, nm = _summary(boot_m)
    ci_a, na = _summary(boot_a)
    pm, pa = point["mae_ratio"], point["activity_ratio"]
    return Verdict(a, b, pm and pm[0], ci_m, pm and pm[1:3], pm and pm[3:5], pa and pa[0], ci_a, pa and pa[1:3], pa and pa[3:5],
                   len(idx), (nm, na))


def verdict_lines(v: Verdict | None, ens: Ensemble) -> list[str]:
    """The verdict in words, every number from ``v`` (markdown bullet lines)."""
    if v is None:
        return ["- No verdict: the front study lacks AFSMC or SMC."]
    lines = []
    if v.mae_ratio is None:
        lines.append("- Matched activity: the two fronts (their non-dominated points) share no range of activity, so no MAE ratio "
                     "at matched activity exists for this ensemble.")
    else:
        lo, hi = v.activity_overlap
        word = "lower" if v.mae_ratio_interval and v.mae_ratio_interval[1] < 1 else (
            "higher" if v.mae_ratio_interval and v.mae_ratio_interval[0] > 1 else "not distinguishable from SMC's")
        where = (f"({lo:.3g} to {hi:.3g}, the range both fronts cover)" if hi > lo else
                 f"(activity {lo:.3g} only: one front has a single non-dominated point)")
        lines.append(f"- At matched activity {where}: AFSMC's MAE after 15 s is "
                     f"{v.mae_ratio:.3g} x SMC's (geometric mean over the range; 95 % interval "
                     + (f"{v.mae_ratio_interval[0]:.3g} to {v.mae_ratio_interval[1]:.3g}" if v.mae_ratio_interval else "n/a")
                     + f"; from {v.mae_ratio_span[0]:.3g} to {v.mae_ratio_span[1]:.3g} across the range): {word}"
                     + ("" if word.startswith("not") else " than SMC's") + ".")
    if v.activity_ratio is None:
        lines.append("- Matched MAE: the fronts share no range of MAE, so no activity ratio at matched MAE exists.")
    else:
        lo, hi = v.mae_overlap
        where = f"({1e3 * lo:.3g} to {1e3 * hi:.3g} mm)" if hi > lo else f"({1e3 * lo:.3g} mm only: one front has a single point)"
        lines.append(f"- At matched MAE {where}: AFSMC's activity is {v.activity_ratio:.3g} x SMC's "
                     "(95 % interval " + (f"{v.activity_ratio_interval[0]:.3g} to {v.activity_ratio_interval[1]:.3g}"
                                           if v.activity_ratio_interval else "n/a")
                     + f"; from {v.activity_ratio_span[0]:.3g} to {v.activity_ratio_span[1]:.3g} across the range).")
    nm, na = v.defined
    if min(nm, na) < v.resamples:
        lines.append(f"- The fronts overlap in {nm} (activity) and {na} (MAE) of {v.resamples} bootstrap resamples; the intervals "
                     "are over those.")
    return lines
