"""The front's statistics on synthetic fronts with known answers: activity, Pareto cut, matching
in log-log, the paired bootstrap, and reading the rows. No flight here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_afsmc.analysis import fronts as fr
from heli_afsmc.analysis.metrics import U_CHANNELS

# Curves sampled at their breakpoints are power laws, exact in log-log: ratios hold to rounding.
EXACT = 1e-12


def test_hover_trim_scales_are_the_hover_thrust_and_the_rotor_torque_at_it():
    t0 = 8.75 * 9.81  # Table 2: m g
    q0 = 0.004 * t0 ** 1.5 + 0.63  # (2.16) Qm = Cqm Tm^1.5 + Dqm at Table 2's Cqm, Dqm
    assert fr.TRIM_SCALES_U == pytest.approx({"Tm_N": t0, "L_Nm": q0, "M_Nm": q0, "N_Nm": q0}, rel=EXACT)


def test_activity_sums_the_channels_over_their_trim_scales():
    assert fr.activity(dict(fr.TRIM_SCALES_U)) == pytest.approx(4.0, rel=EXACT)
    one = dict.fromkeys(U_CHANNELS, 0.0) | {"M_Nm": 2 * fr.TRIM_SCALES_U["M_Nm"]}
    assert fr.activity(one) == pytest.approx(2.0, rel=EXACT)
    assert fr.activity(dict(fr.TRIM_SCALES_U) | {"N_Nm": None}) is None


def test_pareto_keeps_the_non_dominated_points_by_activity():
    a = np.array([1.0, 2.0, 3.0, 4.0, 2.5, np.inf, 5.0])
    m = np.array([1.0, 0.5, 0.6, 0.2, 0.5, 0.1, 0.2])  # 3.0 and 2.5 dominated by 2.0; 5.0 by 4.0; inf is no point
    assert fr.pareto(a, m).tolist() == [0, 1, 3]


def curve(a, mae):
    a = np.asarray(a, float)
    return fr.Curve(np.arange(len(a), dtype=float), a, np.asarray(mae, float))


def test_matching_two_parallel_power_laws():
    smc = curve([1, 2, 5, 10], [1.0, 0.5, 0.2, 0.1])  # MAE = 1 / A on [1, 10]
    afsmc = curve([2, 4, 20], [0.25, 0.125, 0.025])  # MAE = 0.5 / A on [2, 20]
    m = fr.matched(afsmc, smc)
    ratio, lo, hi, a0, a1 = m["mae_ratio"]
    assert (ratio, lo, hi) == pytest.approx((0.5, 0.5, 0.5), rel=EXACT)
    assert (a0, a1) == pytest.approx((2.0, 10.0), rel=EXACT)
    ratio, lo, hi, m0, m1 = m["activity_ratio"]
    assert (ratio, lo, hi) == pytest.approx((0.5, 0.5, 0.5), rel=EXACT)  # at the same MAE, half the activity
    assert (m0, m1) == pytest.approx((0.1, 0.25), rel=EXACT)


def test_matching_power_laws_of_different_slopes():
    a = np.array([1.0, 2.0, 4.0])
    smc, afsmc = curve(a, 1 / a), curve(a, 0.5 / a ** 2)
    m = fr.matched(afsmc, smc)
    # log ratio = log 0.5 - log A, its mean over log A in [0, log 4] is log 0.5 - log 2
    assert m["mae_ratio"][:3] == pytest.approx((0.25, 0.125, 0.5), rel=EXACT)
    # at matched MAE: A_afsmc / A_smc = sqrt(0.5 M) / (1 / M) ... = sqrt(0.5) M^0.5 over M in [0.25, 0.5] (the overlap)
    ratio, lo, hi, m0, m1 = m["activity_ratio"]
    assert (m0, m1) == pytest.approx((0.25, 0.5), rel=EXACT)
    assert ratio == pytest.approx(math.sqrt(0.5) * (0.25 * 0.5) ** 0.25, rel=EXACT)
    assert (lo, hi) == pytest.approx((math.sqrt(0.5 * 0.25), math.sqrt(0.5 * 0.5)), rel=EXACT)


def test_dominated_points_and_failures_do_not_move_the_match():
    smc = curve([1, 2, 5, 10, 12], [1.0, 0.5, 0.2, 0.1, 0.3])  # the last point: more activity, worse: dominated
    afsmc = curve([2, 4, 20, np.inf], [0.25, 0.125, 0.025, np.inf])  # the last: more than half of its flights failed
    assert fr.matched(afsmc, smc)["mae_ratio"][:3] == pytest.approx((0.5, 0.5, 0.5), rel=EXACT)


def test_fronts_that_do_not_overlap_give_no_ratio():
    smc, afsmc = curve([1, 2], [1.0, 0.5]), curve([3, 4], [0.2, 0.1])
    assert fr.matched(afsmc, smc)["mae_ratio"] is None
    assert fr.matched(afsmc, smc)["activity_ratio"] is None
    assert fr.matched(curve([0.5], [0.1]), smc) == {"mae_ratio": None, "activity_ratio": None}  # a point left of SMC's range


def test_a_front_of_one_point_is_matched_where_it_lies():
    smc = curve([1, 2, 5, 10], [1.0, 0.5, 0.2, 0.1])  # MAE = 1 / A
    afsmc = curve([2.5, 4, 8], [0.1, 0.2, 0.4])  # only its first point is non-dominated: MAE 0.1 at A = 2.5
    m = fr.matched(afsmc, smc)
    assert m["mae_ratio"] == pytest.approx((0.25, 0.25, 0.25, 2.5, 2.5), rel=EXACT)  # SMC's MAE at 2.5 is 0.4
    assert m["activity_ratio"] == pytest.approx((0.25, 0.25, 0.25, 0.1, 0.1), rel=EXACT)  # SMC needs A = 10 for 0.1


def test_median_interval():
    rng = np.random.default_rng(1)
    idx = fr.resamples(5, rng, 500)
    med, lo, hi = fr.median_interval(np.array([1.0, 2.0, 3.0, 4.0, np.inf]), idx)
    assert med == 3.0 and lo <= med <= hi and lo >= 1.0
    assert fr.median_interval(np.full(5, np.inf), idx) == (math.inf, math.inf, math.inf)
    assert all(math.isnan(v) for v in fr.median_interval(np.full(5, np.nan), idx))
    med, lo, hi = fr.median_interval(np.array([0.1, np.nan, 0.3, np.nan, 0.2]), idx)  # fractions some flights lack
    assert med == pytest.approx(0.2) and 0.1 <= lo <= med <= hi <= 0.3


def rows_of(mae, act, laws=("sign", "sign"), names=("afsmc", "smc")):
    """Front rows from arrays (controller, scale, plant); inf MAE = a diverged flight."""
    out = []
    for c, name in enumerate(names):
        for s in range(mae.shape[1]):
            for p in range(mae.shape[2]):
                bad = not math.isfinite(mae[c, s, p])
                out.append({"controller_name": name, "law": laws[c], "scale": 2.0 ** s, "sample": p,
                            "status": "diverged" if bad else "ok", "mae_after_15s_m": 99.0 if bad else mae[c, s, p],
                            "activity": None if bad else act[c, s, p], fr.TILT_KEY: 0.0,
                            **{f"chattering.hf_rms_u.{k}": 1.0 for k in U_CHANNELS}})
    return out


def synthetic(plants=12, seed=3):
    """SMC: MAE = g_p / A at activity A = 2^s h_p; AFSMC the same plants at half the MAE (g_p, h_p per plant)."""
    rng = np.random.default_rng(seed)
    g, h = rng.uniform(0.5, 2.0, plants), rng.uniform(0.8, 1.25, plants)
    a = 2.0 ** np.arange(5)[:, None] * h[None, :]
    smc = g[None, :] / a
    return np.stack([0.5 * smc, smc]), np.stack([a, a])


def test_verdict_of_a_known_ensemble_and_its_interval():
    mae, act = synthetic()
    ens = fr.ensemble_from_rows(rows_of(mae, act))
    idx = fr.resamples(len(ens.plants), np.random.default_rng(0), 300)
    v = fr.verdict(ens, idx)
    # paired: in every resample AFSMC's plant-for-plant half MAE at equal activity gives exactly 0.5
    assert v.mae_ratio == pytest.approx(0.5, rel=1e-9)
    assert v.mae_ratio_interval == pytest.approx((0.5, 0.5), rel=1e-9)
    assert v.activity_ratio == pytest.approx(0.5, rel=1e-9)
    assert v.defined == (300, 300)
    lines = "\n".join(fr.verdict_lines(v, ens))
    assert "0.5 x SMC's" in lines and "lower than SMC's" in lines  # the whole interval below 1


def test_a_diverged_minority_leaves_the_medians_finite_and_is_counted():
    mae, act = synthetic(plants=5)
    mae[0, 4, 0] = np.inf  # one AFSMC flight of five diverges at the largest scale
    ens = fr.ensemble_from_rows(rows_of(mae, act))
    assert ens.diverged[0, 4].sum() == 1 and np.isinf(ens.mae[0, 4, 0]) and np.isinf(ens.activity[0, 4, 0])
    assert np.isfinite(ens.curve(0).mae).all()
    table = fr.point_table(ens, fr.resamples(5, np.random.default_rng(0), 200))
    p = next(r for r in table if r["controller"] == "afsmc" and r["scale"] == 16.0)
    assert p["diverged"] == 1 and p["divergence_rate"][0] == pytest.approx(0.2)
    mae[0, 4, :3] = np.inf  # three of five: the point's median is infinitely bad, off the front
    assert np.isinf(fr.ensemble_from_rows(rows_of(mae, act)).curve(0).mae[4])


def test_rows_must_cover_every_point_once():
    mae, act = synthetic(plants=3)
    rows = rows_of(mae, act)
    with pytest.raises(ValueError, match="no flight of"):
        fr.ensemble_from_rows(rows[1:])
    with pytest.raises(ValueError, match="two flights of"):
        fr.ensemble_from_rows(rows + rows[:1])


def test_no_verdict_without_both_controllers():
    mae, act = synthetic(plants=3)
    ens = fr.ensemble_from_rows(rows_of(mae[:1], act[:1], names=("afsmc",)))
    assert fr.verdict(ens, fr.resamples(3, np.random.default_rng(0), 10)) is None
