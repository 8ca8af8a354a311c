"""``heli-afsmc study front``: every controller at several aggressiveness scales over one ensemble of plants.

The switching gain decides how hard a sliding-mode law pushes, and so both its tracking and its
chattering; one gain point cannot say which law is better. A front flies each law of the
registry that has switching gains (:func:`front_laws`: smc, afsmc, ismc and any plugin whose section
is a :class:`~heli_controller_node.config.SwitchingGains`) at every scale s of a log grid (default
:data:`DEFAULT_SCALES`, 1/32 to 8) over the same N plants and starts, and compares the laws at
matched activity (:mod:`heli_afsmc.analysis.fronts`).

The cascaded PID (``pid``) and any other law without an eta is left out: it has no switching gain
to scale, and scaling its loop bandwidths would break the rule its gains come from (each inner loop
>= 3x the outer one, ki = w^2/10, the outer loops on the shared slopes), so no one factor is a
stated aggressiveness for it. It is compared with the others at its own gains (``compare``, ``sweep``).

What a scale does (:func:`scaled_overrides`), for controller ``c`` of the parameter file:

* sign laws (``c.boundary_layer`` 0): every eta of ``c`` (position and attitude) times s;
* smooth laws (``c.boundary_layer`` > 0, e.g. ``config/servo.yaml``): every eta and the boundary
  layer times s. config/servo.yaml's rule 3 sets the layer in proportion to eta (phi = max eta /
  k), so the scaled layer is what that rule gives for the scaled etas: the linear gain eta / phi
  inside the layer stays as it is and s scales what the law applies once outside it.

Nothing else changes: the laws keep sharing every other gain. s = 1 is the parameter file.

The ensemble is the class of ``config/sweeps/robustness.yaml`` (:data:`ENSEMBLE_SPEC`: every
Table 2 parameter but g uniform in +-20 %, the class the switching gains are designed for, and
starts within 5 m of the path's start, yaw +-0.3 rad), plant i drawn from the stream of the
sweep's seed and index i (:mod:`heli_afsmc.sweep`), so the first 8 plants of a 50-plant front
are the plants of an 8-plant one. Every (controller, scale) flies every plant: the comparison is
paired. The flights run on the sweep's Dask machinery (batched tasks, a journal for
``--resume``, rows independent of the number of workers).

Writes into OUT: ``front.parquet`` (one row per flight: the sweep's row with ``law``,
``scale`` and ``activity``), ``front.md`` (the verdict and a row per point) and
``fig12_front.png``; the journal is in ``OUT/front_flights``. comparison.md leads with the
verdict when ``front.parquet`` is in its directory (:func:`verdict_section`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from heli_afsmc.analysis.fronts import (
    BOOTSTRAP,
    SATURATED,
    TRIM_SCALES_U,
    Ensemble,
    activity,
    ensemble_from_rows,
    pareto,
    point_table,
    resamples,
    verdict,
    verdict_lines,
)
from heli_afsmc.analysis.metrics import U_CHANNELS
from heli_afsmc.report import FRONT_MD
from heli_common.files import read_yaml
from heli_common.paramspec import DEFAULT_PARAMS_FILE

ENSEMBLE_SPEC = DEFAULT_PARAMS_FILE.parent / "sweeps" / "robustness.yaml"
"""The sweep SPEC whose dimensions (plants, starts) and seed are the front's ensemble."""
DEFAULT_SCALES = tuple(float(2.0 ** e) for e in range(-5, 4))
"""1/32 to 8 in factors of 2 (9 points). The grid reaches below 1/8 because over the first 8
plants AFSMC's MAE after 15 s still falls from s = 1/4 to 1/8 (2.86 to 2.62 mm: front.md of
``heli-afsmc study front --plants 8 --scales 0.125 0.25 0.5 1 2 4 8`` at commit 508863b)."""
DEFAULT_PLANTS = 50
FRONT_PARQUET = "front.parquet"
FIGURE = "fig12_front.png"
JOURNAL_DIR = "front_flights"
BOOTSTRAP_SEED = 2026
"""Seed of the bootstrap resamples of the plants (front.md and comparison.md draw the same ones)."""


class FrontError(ValueError):
    """A front cannot run as asked: one line for the user."""


def check_scales(scales: Sequence[float]) -> tuple[float, ...]:
    """The scales sorted; refuses fewer than two, a non-positive or non-finite one, or two that
    print the same (a point's label carries its scale to 6 digits)."""
    out = sorted(float(s) for s in scales)
    bad = [s for s in out if not (math.isfinite(s) and s > 0)]
    if bad:
        raise FrontError(f"--scales: expected positive finite factors, got {bad[0]!r}")
    if len(out) < 2:
        raise FrontError("--scales: a front needs at least two scales")
    if len({f"{s:.6g}" for s in out}) != len(out):
        raise FrontError("--scales: two scales are the same to 6 digits")
    return tuple(out)


def front_laws(config) -> tuple[str, ...]:
    """The registered laws the front flies: those whose section in ``config`` has switching gains (module doc)."""
    from heli_controller_node import law_names
    from heli_controller_node.config import SwitchingGains

    return tuple(n for n in law_names() if isinstance(config.sections.get(n), SwitchingGains))


def law_of(config, name: str) -> str:
    """``smooth`` when controller ``name`` has a boundary layer in ``config``, else ``sign``."""
    return "smooth" if config.sections[name].boundary_layer > 0 else "sign"


def scaled_overrides(config, name: str, scale: float) -> dict[str, Any]:
    """Controller ``name``'s parameters at aggressiveness ``scale`` (module doc), as overrides of its parameter file."""
    gains = config.sections[name]
    out: dict[str, Any] = {f"{name}.eta_position": (gains.eta_position * scale).tolist(),
                           f"{name}.eta_attitude": (gains.eta_attitude * scale).tolist()}
    if gains.boundary_layer > 0:
        out[f"{name}.boundary_layer"] = gains.boundary_layer * scale
    return out


def label(name: str, scale: float) -> str:
    return f"{name} x{scale:.6g}"


def ensemble_spec(base: dict, controllers: list[dict], plants: int, seed: int | None = None, source: str = "front",
                  seed_keys: Sequence[str] = ()):
    """The sweep SPEC that flies every entry of ``controllers`` (the sweep's controller entries)
    over ``plants`` plants and starts of :data:`ENSEMBLE_SPEC`'s class (its dimensions, and its
    seed unless ``seed`` is given), from the scenario mapping ``base``: plant i is the same plant
    whatever else the SPEC holds (:mod:`heli_afsmc.sweep`'s streams); ``seed_keys`` take each
    sample's own seed (e.g. ``sensors.seed``: a noise realisation per plant). Raises :class:`FrontError`."""
    from heli_afsmc.sweep import SpecError, spec_from_dict

    ensemble = read_yaml(ENSEMBLE_SPEC, "SPEC", FrontError)
    data = {"samples": plants, "seed": ensemble.get("seed", 0) if seed is None else seed, "scenario": base,
            "dimensions": ensemble.get("dimensions") or {}, "controllers": controllers, "seed_keys": list(seed_keys)}
    try:
        return spec_from_dict(data, ENSEMBLE_SPEC.parent, f"{source} ({plants} plants of {ENSEMBLE_SPEC.name})")
    except SpecError as exc:
        raise FrontError(str(exc)) from None


def front_spec(plants: int, scales: Sequence[float], params: Path | None = None, scenario: Path | None = None,
               duration_s: float | None = None, seed: int | None = None):
    """The sweep SPEC of a front: the ensemble of :data:`ENSEMBLE_SPEC` with ``plants`` samples,
    one controller entry per (controller, scale); returns (spec, {label: (controller, scale, law)})."""
    from heli_controller_node.config import ControllerConfig

    base = dict(read_yaml(ENSEMBLE_SPEC, "SPEC", FrontError).get("scenario") or {})
    if scenario is not None:
        base = read_yaml(scenario, "scenario file", FrontError) or {}
        if not isinstance(base, dict):
            raise FrontError(f"--scenario: {scenario} holds no scenario mapping")
    if duration_s is not None:
        base["duration_s"] = float(duration_s)
    try:
        config = ControllerConfig.from_file(params)
    except ValueError as exc:
        raise FrontError(str(exc)) from None
    entries, points = [], {}
    for name in front_laws(config):
        for s in scales:
            entries.append({"name": name, "label": label(name, s), "overrides": scaled_overrides(config, name, s)}
                           | ({"params": str(Path(params).resolve())} if params else {}))
            points[label(name, s)] = (name, float(s), law_of(config, name))
    return ensemble_spec(base, entries, plants, seed), points


def front_rows(rows: list[dict], points: dict[str, tuple[str, float, str]]) -> list[dict]:
    """The sweep's rows with ``law``, ``scale`` and ``activity``, ordered by controller, scale and plant."""
    order = {n: i for i, n in enumerate(dict.fromkeys(p[0] for p in points.values()))}
    out = []
    for r in rows:
        name, scale, law = points[r["controller"]]
        hf = {k: r.get(f"chattering.hf_rms_u.{k}") for k in U_CHANNELS}
        out.append(r | {"law": law, "scale": scale, "activity": activity(hf) if r["status"] == "ok" else None})
    return sorted(out, key=lambda r: (order[r["controller_name"]], r["scale"], r["sample"]))


@dataclass
class FrontRun:
    rows: list[dict]
    flown: int
    wall_s: float
    workers: int
    out: Path


def run_front(out: Path | str, client, plants: int = DEFAULT_PLANTS, scales: Sequence[float] = DEFAULT_SCALES,
              params: Path | None = None, scenario: Path | None = None, duration_s: float | None = None, seed: int | None = None,
              resume: bool = False, progress: Callable | None = None) -> FrontRun:
    """Fly the front on ``client``'s cluster and write ``front.parquet``, ``front.md`` and the figure into ``out``."""
    from heli_afsmc.sweep import rows_table, run_sweep

    out = Path(out)
    spec, points = front_spec(plants, check_scales(scales), params, scenario, duration_s, seed)
    run = run_sweep(spec, out / JOURNAL_DIR, client, resume=resume, progress=progress)
    rows = front_rows(run.rows, points)
    import pyarrow.parquet as pq

    pq.write_table(rows_table(rows), out / FRONT_PARQUET)
    ens = ensemble_from_rows(rows)
    meta = {"plants": plants, "seed": spec.seed, "params": str(params) if params else "config/heli_afsmc.yaml", "scenario": str(scenario or "the paper's"),
            "duration_s": _flight_duration(rows), "flights": len(rows), "wall_s": run.wall_s, "workers": run.workers, "flown": run.flown}
    v, table = study_verdict(ens)
    (out / FRONT_MD).write_text(front_markdown(ens, meta, v, table))
    figure(ens, table, out / FIGURE)
    return FrontRun(rows, run.flown, run.wall_s, run.workers, out)


def _flight_duration(rows: list[dict]) -> float | None:
    import json

    return json.loads(rows[0]["scenario"]).get("duration_s") if rows else None


def front(out: Path | str, scheduler: str | None = None, workers: int | None = None, **kw) -> FrontRun:
    """The whole job of ``heli-afsmc study front`` (the SPEC is checked before a cluster starts)."""
    from heli_afsmc.sweep import check_resume, dask_client, draw_samples

    spec, _ = front_spec(kw.get("plants", DEFAULT_PLANTS), check_scales(kw.get("scales", DEFAULT_SCALES)), kw.get("params"),
                         kw.get("scenario"), kw.get("duration_s"), kw.get("seed"))
    draw_samples(spec)
    check_resume(spec, Path(out) / JOURNAL_DIR, kw.get("resume", False))
    with dask_client(scheduler, workers) as client:
        return run_front(out, client, **kw)


# -- the report --------------------------------------------------------------------------------

def _ci(t: tuple[float, float, float], scale: float = 1.0, fmt: str = "{:.3g}") -> str:
    m, lo, hi = t
    if math.isnan(m):
        return "n/a"
    if math.isinf(m):
        return "failed"

    def one(v):
        return "inf" if math.isinf(v) else fmt.format(scale * v)

    return f"{one(m)} [{one(lo)}, {one(hi)}]"


def study_verdict(ens: Ensemble):
    """The verdict and the point table with the front's bootstrap (seeded: :data:`BOOTSTRAP_SEED`)."""
    idx = resamples(len(ens.plants), np.random.default_rng(BOOTSTRAP_SEED), BOOTSTRAP)
    return verdict(ens, idx), point_table(ens, idx)


def front_markdown(ens: Ensemble, meta: dict, v, table: list[dict]) -> str:
    """front.md: what was flown, the verdict ``v`` and a row per point of ``table`` (:func:`study_verdict`)."""
    t0, q0 = TRIM_SCALES_U["Tm_N"], TRIM_SCALES_U["L_Nm"]
    lines = ["# Fronts: tracking against control activity over an ensemble", "",
             f"`heli-afsmc study front`: {', '.join(ens.controllers)} ({', '.join(f'{c}: {ens.laws[c]} law' for c in ens.controllers)}; "
             f"parameter file {meta['params']}), each at the scales s = {', '.join(f'{s:.3g}' for s in ens.scales)} of its switching "
             "gains (every eta x s; a smooth law's boundary layer x s with them), over the same "
             f"{len(ens.plants)} plants and starts of the +-20 % class (every Table 2 parameter but g; "
             f"config/sweeps/robustness.yaml, seed {meta['seed']}); scenario: {meta['scenario']}, {meta['duration_s']:g} s, offline "
             f"engine; {meta['flights']} flights ({meta['flown']} flown in this run, {meta['wall_s']:.0f} s on {meta['workers']} Dask "
             "worker(s)).", "",
             f"Activity = hf(Tm) / T0 + (hf(L) + hf(M) + hf(N)) / Q0: the RMS of each channel of U above 5 Hz (t >= 15 s), over "
             f"the nominal hover trim's thrust T0 = m g = {t0:.4g} N and the main rotor's torque at that thrust Q0 = "
             f"{q0:.4g} N m (heli_afsmc/analysis/fronts.py). Every figure is the median over the plants with its 95 % bootstrap "
             f"interval ({BOOTSTRAP} resamples of the plants, paired across controllers and scales); a diverged flight counts as "
             "infinitely bad in MAE and activity. The verdict compares the non-dominated points of each front, joined in "
             f"log-log; points whose median tilt-limited fraction exceeds {100 * SATURATED:g} % ride the 35 deg tilt limit.", "",
             "## Verdict", ""]
    lines += verdict_lines(v, ens)
    lines += ["", f"![Fig. 12]({FIGURE})", "",
              "| controller | law | s | MAE after 15 s (mm) | activity | hf Tm (N) | hf L (N m) | hf M (N m) | hf N (N m) | "
              "tilt-limited fraction | diverged (rate, 95 %) | on the front |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    fronts = {c: set(ens.scales[pareto(ens.curve(i).activity, ens.curve(i).mae)].tolist()) for i, c in enumerate(ens.controllers)}
    for p in table:
        rate, lo, hi = p["divergence_rate"]
        tilt = p["tilt_limited_fraction"]
        lines.append(f"| {p['controller']} | {p['law']} | {p['scale']:.3g} | {_ci(p['mae_after_15s_m'], 1e3)} | {_ci(p['activity'])} | "
                     + " | ".join(_ci(p["hf_rms_u"][k]) for k in U_CHANNELS)
                     + f" | {_ci(tilt, 100.0, '{:.3g} %')} | {p['diverged']}/{p['plants']} ({100 * rate:.0f} %, "
                     f"{100 * lo:.0f}-{100 * hi:.0f} %) | {'yes' if p['scale'] in fronts[p['controller']] else 'no'} |")
    if ens.errors:
        lines += ["", f"{ens.errors} flight(s) raised an error (front.parquet, column message); they count as failed."]
    lines.append("")
    return "\n".join(lines)


def figure(ens: Ensemble, table: list[dict], path: Path) -> Path:
    """fig12_front.png from the point ``table``: median MAE against median activity per controller,
    the band of the MAE interval, activity intervals as bars, saturated points marked."""
    from heli_afsmc.figures import plt, save_figure
    from heli_afsmc.palette import law_color

    fig, ax = plt.subplots(figsize=(9, 6))
    for name in ens.controllers:
        color = law_color(name)
        pts = [p for p in table if p["controller"] == name]
        a = np.array([p["activity"][0] for p in pts])
        m = np.array([p["mae_after_15s_m"][0] for p in pts])
        ok = np.isfinite(a) & np.isfinite(m)
        a_lo, a_hi = np.array([p["activity"][1] for p in pts]), np.array([p["activity"][2] for p in pts])
        m_lo, m_hi = np.array([p["mae_after_15s_m"][1] for p in pts]), np.array([p["mae_after_15s_m"][2] for p in pts])
        order = np.argsort(a[ok])
        band_ok = ok & np.isfinite(m_hi)
        ob = np.argsort(a[band_ok])
        ax.fill_between(a[band_ok][ob], m_lo[band_ok][ob], m_hi[band_ok][ob], color=color, alpha=0.18, lw=0)
        ax.plot(a[ok][order], m[ok][order], "-o", color=color, ms=4, label=f"{name.upper()} ({ens.laws.get(name, '')} law), median, 95 % band")
        xerr = np.vstack([a[ok] - a_lo[ok], np.where(np.isfinite(a_hi[ok]), a_hi[ok] - a[ok], 0.0)])
        ax.errorbar(a[ok], m[ok], xerr=xerr, fmt="none", ecolor=color, alpha=0.5, lw=0.8)
        for p, x, y in zip([p for p, k in zip(pts, ok) if k], a[ok], m[ok]):
            ax.annotate(f"{p['scale']:.2g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7, color=color)
        sat = np.array([(p["tilt_limited_fraction"][0] or 0) > SATURATED for p in pts]) & ok
        ax.plot(a[sat], m[sat], "s", mfc="none", mec=color, ms=11, mew=1.5)
    ax.plot([], [], "ks", mfc="none", ms=9, ls="none", label=f"tilt-limited > {100 * SATURATED:g} % of ticks (median)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("activity: hf(Tm)/T0 + (hf(L)+hf(M)+hf(N))/Q0 (median over the plants)")
    ax.set_ylabel("MAE after 15 s (m, median over the plants)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"Fig. 12 - fronts over {len(ens.plants)} plants (labels: scale s of eta)")
    return save_figure(fig, path)


def verdict_section(out: Path) -> str | None:
    """comparison.md's lead from ``out/front.parquet``, or None when no front is there."""
    path = Path(out) / FRONT_PARQUET
    if not path.is_file():
        return None
    import pyarrow.parquet as pq

    try:
        ens = ensemble_from_rows(pq.read_table(path).to_pylist())
    except (OSError, ValueError, KeyError) as exc:  # not a front's table: say so where the verdict would be
        return f"## Verdict\n\nNo verdict: {path} is not the table of a front ({type(exc).__name__}: {str(exc)[:200]}).\n"
    v, _ = study_verdict(ens)
    names = [c.upper() for c in ens.controllers]
    flown = names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}, each"
    return "\n".join(["## Verdict: AFSMC against SMC over their fronts", "",
                      f"From `heli-afsmc study front` ({FRONT_PARQUET} in this directory): {flown} at "
                      f"{len(ens.scales)} scales of its switching gains ({ens.scales[0]:.3g} to {ens.scales[-1]:.3g}) over the same "
                      f"{len(ens.plants)} plants of the +-20 % class; medians over the plants, 95 % intervals from "
                      f"{BOOTSTRAP} paired bootstrap resamples of the plants. The verdict compares AFSMC with SMC; every "
                      f"law's points: {FRONT_MD}.", ""]
                     + verdict_lines(v, ens) + ["", f"![Fig. 12]({FIGURE})", ""])
