"""DIR/sweep.md and its figures from the rows of a sweep (see :mod:`heli_afsmc.sweep`).

Definitions (also written into the report):

* A flight *succeeds* when its status is ``ok`` (it did not diverge, see metrics.py) and it meets
  every bound of the SPEC's ``success``. Error rows (software failures, not the controller's) are
  counted apart and left out of the rates.
* Success rate: k of n with the Wilson score 95 % interval (z = 1.96).
* Statistics of ``mae_after_15s_m`` and chattering: over the flights with status ``ok``;
  p90 is numpy's linear-interpolation percentile.
* Chattering: the ``chattering.hf_rms_u.<channel>`` keys when the rows have them, else
  ``chattering.hf_rms.<actuator>``; per channel, never summed across units.
* Paired win rate of each controller entry A over each later one B, over the samples where
  neither row is an error: A wins a sample when it succeeds and B fails, or both succeed with A's
  ``mae_after_15s_m`` lower; it loses in the mirrored cases; both failing, or equal errors, is a tie.
  Win rate = wins / (wins + losses), with its Wilson interval.
* Sensitivity: Spearman's rank correlation of each numeric sampled value with
  ``mae_after_15s_m``, per controller, over ``ok`` flights.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Z95 = 1.959963984540054
ERROR_KEY = "mae_after_15s_m"
CHATTER_GROUPS = ("chattering.hf_rms_u.", "chattering.hf_rms.")


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (``(nan, nan)`` for n = 0)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def chattering_keys(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The chattering columns the report uses: the first group of :data:`CHATTER_GROUPS` the rows have."""
    names = dict.fromkeys(k for r in rows for k in r)
    for prefix in CHATTER_GROUPS:
        keys = [k for k in names if k.startswith(prefix)]
        if keys:
            return keys
    return []


def numeric_dimensions(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Sampled columns (``sample.*``) that hold numbers and vary."""
    names = dict.fromkeys(k for r in rows for k in r if k.startswith("sample."))
    return [k for k in names if all(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool) for r in rows)
            and len({r.get(k) for r in rows}) > 1]  # numbers checked first: a list value is unhashable


def _values(rows, key) -> np.ndarray:
    return np.array([r[key] for r in rows if isinstance(r.get(key), (int, float))], dtype=float)


def _stats(x: np.ndarray) -> tuple[float, float, float]:
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    return float(np.median(x)), float(np.percentile(x, 90)), float(np.max(x))


def _g(v: float) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.4g}"


def controller_summary(rows: Sequence[Mapping[str, Any]], labels: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Per controller label: n, successes, diverged, errors, the success rate and its Wilson interval, error stats."""
    out = {}
    for label in labels:
        mine = [r for r in rows if r["controller"] == label]
        flown = [r for r in mine if r["status"] != "error"]
        k = sum(bool(r.get("success")) for r in flown)
        ok = [r for r in flown if r["status"] == "ok"]
        out[label] = {
            "rows": len(mine), "n": len(flown), "succeeded": k, "diverged": sum(r["status"] == "diverged" for r in flown),
            "errors": len(mine) - len(flown), "rate": k / len(flown) if flown else math.nan, "wilson": wilson(k, len(flown)),
            "mae": _stats(_values(ok, ERROR_KEY)),
        }
    return out


def paired(rows: Sequence[Mapping[str, Any]], a: str, b: str) -> dict[str, Any]:
    """Wins, losses and ties of controller ``a`` over ``b`` on the same samples (module doc)."""
    by = {(r["sample"], r["controller"]): r for r in rows}
    wins = losses = ties = 0
    for s in sorted({r["sample"] for r in rows}):
        ra, rb = by.get((s, a)), by.get((s, b))
        if ra is None or rb is None or "error" in (ra["status"], rb["status"]):
            continue
        sa, sb = bool(ra.get("success")), bool(rb.get("success"))
        if sa and sb:
            ea, eb = ra.get(ERROR_KEY), rb.get(ERROR_KEY)
            if ea is None or eb is None:  # a flight shorter than 15 s has no error after 15 s
                ties += 1
                continue
            wins += ea < eb
            losses += eb < ea
            ties += ea == eb
        elif sa or sb:
            wins += sa
            losses += sb
        else:
            ties += 1
    decided = wins + losses
    return {"wins": wins, "losses": losses, "ties": ties, "rate": wins / decided if decided else math.nan, "wilson": wilson(wins, decided)}


def spearman(rows: Sequence[Mapping[str, Any]], labels: Sequence[str]) -> dict[str, dict[str, float]]:
    """Spearman rho of each numeric sampled value with ``mae_after_15s_m``, per label, over ok rows."""
    from scipy.stats import spearmanr

    dims = numeric_dimensions(rows)
    out: dict[str, dict[str, float]] = {}
    for label in labels:
        ok = [r for r in rows if r["controller"] == label and r["status"] == "ok" and isinstance(r.get(ERROR_KEY), (int, float))]
        y = np.array([r[ERROR_KEY] for r in ok], dtype=float)
        out[label] = {}
        for d in dims:
            x = np.array([r[d] for r in ok], dtype=float)
            if len(ok) >= 3 and np.ptp(x) > 0 and np.ptp(y) > 0:
                out[label][d] = float(spearmanr(x, y).statistic)
            else:
                out[label][d] = math.nan
    return out


def ranked_dimensions(rho: Mapping[str, Mapping[str, float]]) -> list[str]:
    """Dimensions by their largest |rho| over the controllers, largest first."""
    dims: dict[str, float] = {}
    for per in rho.values():
        for d, v in per.items():
            if math.isfinite(v):
                dims[d] = max(dims.get(d, 0.0), abs(v))
    return sorted(dims, key=lambda d: -dims[d])


def _cell_text(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{path} = {json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v}" for path, v in values.items())


def _grid_table(rows: Sequence[Mapping[str, Any]], spec, labels: Sequence[str]) -> list[str]:
    """With grid dimensions: the success table again per grid cell (the rows of a cell are its
    samples; cells do not share plants, the controllers within a cell do)."""
    from heli_afsmc.sweep import grid_cell

    if spec.grid_cells <= 1:
        return []
    cells: dict[str, list] = {}
    for r in rows:
        cells.setdefault(_cell_text(grid_cell(spec, r["sample"])), []).append(r)
    out = ["", "## Per grid cell", "", "| cell | controller | flights | succeeded | success rate (Wilson 95 %) | diverged | "
           "mae_after_15s_m median | p90 | max |", "|---|---|---|---|---|---|---|---|---|"]
    for text, mine in cells.items():
        summary = controller_summary(mine, labels)
        out += [f"| {text} | {label} | " + _success_cells(summary[label], errors=False) for label in labels]
    return out


def _success_cells(s: Mapping[str, Any], errors: bool = True) -> str:
    """The success table's cells after the controller's, from its :func:`controller_summary` entry ``s``."""
    lo, hi = s["wilson"]
    med, p90, mx = s["mae"]
    return (f"{s['n']} | {s['succeeded']} | {_pct(s['rate'])} [{_pct(lo)}, {_pct(hi)}] | {s['diverged']} | "
            + (f"{s['errors']} | " if errors else "") + f"{_g(med)} | {_g(p90)} | {_g(mx)} |")


def sweep_markdown(rows: Sequence[Mapping[str, Any]], spec, run=None) -> str:
    labels = [c.label for c in spec.controllers]
    summary = controller_summary(rows, labels)
    success_rule = "status ok" + "".join(f" and {k} <= {v:g}" for k, v in spec.success.items())
    lines = [f"# Monte Carlo sweep: {spec.source}", "",
             f"{spec.samples} samples (seed {spec.seed}) x {len(labels)} controllers = {len(rows)} rows; "
             f"every sample is flown by every controller (paired). Success: {success_rule}. "
             "Statistics of the errors and chattering are over the flights with status ok.", ""]
    if run is not None:
        warm = [v for v in run.warm_s.values() if math.isfinite(v)]
        lines += [f"Run: {run.flown} flights flown now on {run.workers} Dask worker(s) in {run.wall_s:.1f} s "
                  f"({run.flown / run.wall_s if run.wall_s > 0 else math.nan:.2f} flights/s)"
                  + (f"; kernel warm-up per worker {min(warm):.1f}-{max(warm):.1f} s" if warm else "") + ".", ""]
    commits = sorted({str(r.get("git_commit")) for r in rows})
    versions = sorted({str(r.get("package_version")) for r in rows})
    lines += [f"Package {', '.join(versions)}, commit {', '.join(commits)}.", ""]
    lines += ["## Success and tracking error after 15 s", "",
              "| controller | flights | succeeded | success rate (Wilson 95 %) | diverged | errors | mae_after_15s_m median | p90 | max |",
              "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {label} | " + _success_cells(summary[label]) for label in labels]
    lines += _grid_table(rows, spec, labels)
    keys = chattering_keys(rows)
    if keys:
        group = keys[0].rsplit(".", 1)[0]
        lines += ["", f"## Chattering (`{group}.<channel>`, t >= 15 s, ok flights)", "",
                  "| controller | channel | median | p90 | max |", "|---|---|---|---|---|"]
        for label in labels:
            ok = [r for r in rows if r["controller"] == label and r["status"] == "ok"]
            for k in keys:
                med, p90, mx = _stats(_values(ok, k))
                lines.append(f"| {label} | {k.rsplit('.', 1)[1]} | {_g(med)} | {_g(p90)} | {_g(mx)} |")
    pairs = [(a, b) for i, a in enumerate(labels) for b in labels[i + 1:]]
    if pairs:
        lines += ["", "## Paired: each law against each other on the same samples", "",
                  "A win for A: A succeeds where B fails, or both succeed and A's mae_after_15s_m is lower (losses mirrored; "
                  "both failing or equal errors: a tie). Win rate = wins / (wins + losses).", "",
                  "| A | B | wins of A | losses of A | ties | win rate of A (Wilson 95 %) |", "|---|---|---|---|---|---|"]
        for a, b in pairs:
            p = paired(rows, a, b)
            lo, hi = p["wilson"]
            lines.append(f"| {a} | {b} | {p['wins']} | {p['losses']} | {p['ties']} | {_pct(p['rate'])} [{_pct(lo)}, {_pct(hi)}] |")
    rho = spearman(rows, labels)
    top = ranked_dimensions(rho)[:8]
    if top:
        lines += ["", "## Sensitivity: Spearman rank correlation with mae_after_15s_m (ok flights)", "",
                  "| sampled value | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
        for d in top:
            lines.append(f"| {d[len('sample.'):]} | " + " | ".join(_g(rho[label][d]) for label in labels) + " |")
    errors = [r for r in rows if r["status"] == "error"]
    if errors:
        lines += ["", "## Error rows", ""] + [f"- sample {r['sample']}, {r['controller']}: {r['message']}" for r in errors[:20]]
    lines += ["", "Figures: `sweep_cdf.png` (CDF of mae_after_15s_m per controller; the curve ends at the share of ok flights), "
              "`sweep_sensitivity.png` (the rank correlations, and the error against the two sampled values that matter most). "
              "Rows: `sweep.parquet` and `sweep.csv`.", ""]
    return "\n".join(lines)


def _pct(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{100 * v:.1f} %"


def _styles(rows, labels) -> dict[str, tuple[str, str]]:
    """Each controller label's colour (its law's, :mod:`heli_afsmc.palette`) and line style."""
    from heli_afsmc.palette import series_styles

    law = {r["controller"]: r.get("controller_name") for r in rows}
    return series_styles((label, law.get(label)) for label in labels)


def plot_cdf(rows, labels, path: Path) -> Path:
    from heli_afsmc.figures import plt, save_figure

    styles = _styles(rows, labels)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label in labels:
        mine = [r for r in rows if r["controller"] == label and r["status"] != "error"]
        x = np.sort(_values([r for r in mine if r["status"] == "ok"], ERROR_KEY))
        x = x[x > 0]
        if len(x) and mine:
            color, ls = styles[label]
            ax.step(x, np.arange(1, len(x) + 1) / len(mine), where="post", color=color, ls=ls, label=f"{label} ({len(x)} of {len(mine)} ok)")
    ax.set_xscale("log")
    ax.set_xlabel("mae_after_15s_m (m)")
    ax.set_ylabel("fraction of flights")
    ax.set_ylim(0, 1.02)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title("Tracking error after 15 s over the sweep")
    fig.tight_layout()
    return save_figure(fig, path, dpi=120, bbox_inches=None)


def plot_sensitivity(rows, labels, path: Path, n_bars: int = 12) -> Path:
    from heli_afsmc.figures import plt, save_figure

    rho = spearman(rows, labels)
    ranked = ranked_dimensions(rho)
    styles = _styles(rows, labels)
    fig = plt.figure(figsize=(12, 4.6))
    gs = fig.add_gridspec(1, 3, width_ratios=[1.4, 1, 1])
    ax = fig.add_subplot(gs[0])
    dims = ranked[:n_bars]
    if dims:
        width = 0.8 / len(labels)
        ypos = np.arange(len(dims))
        for i, label in enumerate(labels):
            ax.barh(ypos + i * width, [rho[label][d] for d in dims], height=width, color=styles[label][0], label=label)
        ax.set_yticks(ypos + 0.4 - width / 2, [d[len("sample."):] for d in dims])
        ax.invert_yaxis()
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("Spearman rho with mae_after_15s_m")
        ax.legend()
    else:
        ax.text(0.5, 0.5, "no numeric sampled value varies", ha="center", va="center", transform=ax.transAxes)
    ax.set_title("Sensitivity")
    for j in range(2):
        axs = fig.add_subplot(gs[j + 1])
        if j < len(ranked):
            d = ranked[j]
            for label in labels:
                ok = [r for r in rows if r["controller"] == label and r["status"] == "ok" and isinstance(r.get(ERROR_KEY), (int, float))]
                axs.scatter([r[d] for r in ok], [r[ERROR_KEY] for r in ok], s=10, alpha=0.6, color=styles[label][0], label=label)
            axs.set_yscale("log")
            axs.set_xlabel(d[len("sample."):])
            axs.set_ylabel("mae_after_15s_m (m)")
            axs.grid(True, which="both", alpha=0.3)
            axs.legend(fontsize=8)
        else:
            axs.set_axis_off()
    fig.tight_layout()
    return save_figure(fig, path, dpi=120, bbox_inches=None)


def write_report(rows: Sequence[Mapping[str, Any]], spec, out: Path, run=None) -> list[Path]:
    """``out/sweep.md``, ``out/sweep_cdf.png`` and ``out/sweep_sensitivity.png``."""
    out = Path(out)
    labels = [c.label for c in spec.controllers]
    md = out / "sweep.md"
    md.write_text(sweep_markdown(rows, spec, run))
    return [md, plot_cdf(rows, labels, out / "sweep_cdf.png"), plot_sensitivity(rows, labels, out / "sweep_sensitivity.png")]
