"""Figures in the spirit of the paper's Figs 6-9, drawn from bags."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from heli_afsmc.analysis.metrics import ACTUATORS, FlightRecord, error_norm  # noqa: E402
from heli_afsmc.palette import LAW_LABELS, REFERENCE_COLOR, law_label, series_styles  # noqa: E402

FORMATS = ("png", "pdf", "svg")

ZOOM_S = 0.1
"""The length of Fig. 9's (and 11's) default zoom, s: 50 ticks at 500 Hz, so that a law that
switches every tick is drawn as steps a reader can count, not as a filled block."""
ZOOM_DOTS = 100
"""A zoom of at most this many ticks marks each tick with a dot."""
BAND_BUCKETS = 600
"""Full-flight control panels draw each law's command as its range (shaded) and mean (line) over
this many equal time buckets: about one bucket per pixel column of a 5-inch panel at 110 dpi,
where 500 Hz chattering drawn point for point fills the panel."""


MAX_LINE_POINTS = 200_000
"""Longer lines (flights over 400 s at 500 Hz) are drawn as their min/max envelope over
ENVELOPE_BUCKETS buckets, and long 3D paths every k-th point: the soak's 30-minute bags plot in
bounded memory and time. Shorter flights are drawn point for point."""
ENVELOPE_BUCKETS = 10_000
"""About nine buckets per pixel column of the 10-inch, 110 dpi figures: the envelope drawn is the line's."""


def _thin(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)``, or for a long line the samples holding each bucket's min and max, in time order."""
    n = len(t)
    if n <= MAX_LINE_POINTS:
        return t, y
    buckets = ENVELOPE_BUCKETS
    size = n // buckets
    body = y[:buckets * size].reshape(buckets, size)
    base = np.arange(buckets) * size
    idx = np.sort(np.concatenate([base + body.argmin(axis=1), base + body.argmax(axis=1), np.arange(buckets * size, n)]))
    return t[idx], y[idx]


def _stride(points: np.ndarray) -> np.ndarray:
    """Every k-th row of a long 3D path (its shape, not its chattering, is what Fig. 7 shows)."""
    return points[::len(points) // ENVELOPE_BUCKETS + 1] if len(points) > MAX_LINE_POINTS else points


def _label(name: str) -> str:
    return law_label(name) if name.lower() in LAW_LABELS else name


def _title(flights) -> str:
    return " vs ".join(_label(n) for n in flights)


def _until(rec: FlightRecord, tmax: float) -> FlightRecord:
    """The part of a record up to ``tmax`` s."""
    from dataclasses import replace

    keep, cmd = rec.t <= tmax + 1e-9, rec.t_command <= tmax + 1e-9
    return replace(rec, t=rec.t[keep], position=rec.position[keep], reference=rec.reference[keep],
                   attitude=None if rec.attitude is None else rec.attitude[keep], states=None,
                   t_command=rec.t_command[cmd], actuators=rec.actuators[cmd],
                   virtual_control=None if rec.virtual_control is None or len(rec.virtual_control) != len(cmd) else rec.virtual_control[cmd],
                   f_hat=None if rec.f_hat is None or len(rec.f_hat) != len(cmd) else rec.f_hat[cmd])


def plot_all(flights: dict[str, FlightRecord], out: Path, zoom: tuple[float, float] | None = None, fmt: str = "png",
             tmax: float | None = None, laws: dict[str, str] | None = None) -> list[Path]:
    """Write fig6_position, fig7_path3d, fig8_error and fig9_control (``fmt``: png, pdf or svg); return the paths.

    ``flights`` maps a label to each flight, one line each; ``laws`` maps a label to the law it
    flew (its colour, :mod:`heli_afsmc.palette`), by default the label itself (``smc``,
    ``afsmc``). ``zoom`` is the window of Fig. 9's right-hand panels, s: by default
    :data:`ZOOM_S` from 60 s (inside the lateral wind), or the last such window before the end
    of a shorter flight. ``tmax`` cuts every flight at that time, s."""
    if fmt not in FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    out.mkdir(parents=True, exist_ok=True)
    if tmax is not None:
        flights = {name: _until(rec, tmax) for name, rec in flights.items()}
    styles = series_styles((name, (laws or {}).get(name, name)) for name in flights)
    zoom = zoom or default_zoom(flights.values())
    paths = [_fig6(flights, styles, out, fmt), _fig7(flights, styles, out, fmt), _fig8(flights, styles, out, fmt),
             control_figure(flights, styles, zoom, f"Fig. 9 - control efforts Ua = [theta_m, theta_t, a_s, b_s], {_title(flights)}",
                            out / f"fig9_control.{fmt}")]
    plt.close("all")
    return paths


def default_zoom(records, width: float = ZOOM_S) -> tuple[float, float]:
    """Fig. 9's zoom window: ``width`` s from 60 s (inside the lateral wind), or the last such window of a shorter flight."""
    end = min(r.t_command[-1] for r in records if len(r.t_command))
    return (60.0, 60.0 + width) if end >= 60.0 + width else (max(0.0, end - width), max(width, end))


def _line(styles, name):
    color, ls = styles[name]
    return {"color": color, "ls": ls}


def _legend_above(fig, handles, labels, title: str, ncol: int | None = None) -> None:
    """The figure's title and, under it, one legend for every panel, outside the data (``ncol``
    columns, filled column by column; default one row)."""
    fig.suptitle(title)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.965), ncol=ncol or min(len(labels), 6), fontsize=9, frameon=False)


def _fig6(flights, styles, out, fmt):
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.4), sharex=True)
    first = next(iter(flights.values()))
    for i, (ax, axis) in enumerate(zip(axes, "xyz")):
        ax.plot(*_thin(first.t, first.reference[:, i]), "--", color=REFERENCE_COLOR, lw=1.2, label="reference")
        for name, rec in flights.items():
            ax.plot(*_thin(rec.t, rec.position[:, i]), lw=0.9, label=_label(name), **_line(styles, name))
        ax.set_ylabel(f"{axis} (m)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    _legend_above(fig, *axes[0].get_legend_handles_labels(), f"Fig. 6 - position tracking, {_title(flights)}")
    return save_figure(fig, out / f"fig6_position.{fmt}")


def _fig7(flights, styles, out, fmt):
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    first = next(iter(flights.values()))
    ax.plot(*_stride(first.reference).T, "--", color=REFERENCE_COLOR, lw=1.0, label="reference")
    for name, rec in flights.items():
        ax.plot(*_stride(rec.position).T, lw=0.8, label=_label(name), **_line(styles, name))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    _legend_above(fig, *ax.get_legend_handles_labels(), f"Fig. 7 - 3D path, {_title(flights)}")
    return save_figure(fig, out / f"fig7_path3d.{fmt}")


def _fig8(flights, styles, out, fmt):
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 7.4))
    for name, rec in flights.items():
        e = error_norm(rec)
        a.plot(*_thin(rec.t, e), lw=0.9, label=_label(name), **_line(styles, name))
        late = rec.t >= 15.0
        b.plot(*_thin(rec.t[late], 1000 * e[late]), lw=0.7, **_line(styles, name))
    a.set_ylabel("||P_d - P|| (m)")
    a.set_yscale("log")
    b.set_ylabel("||P_d - P|| (mm), t >= 15 s")
    b.set_xlabel("time (s)")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    _legend_above(fig, *a.get_legend_handles_labels(), f"Fig. 8 - tracking error, {_title(flights)}")
    return save_figure(fig, out / f"fig8_error.{fmt}")


def _band(t: np.ndarray, y: np.ndarray, buckets: int = BAND_BUCKETS) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t_mid, low, mean, high)`` of ``y`` over ``buckets`` equal spans of ``t`` (empty spans dropped)."""
    if len(t) == 0:
        return (np.empty(0),) * 4
    edges = np.linspace(t[0], t[-1], min(buckets, len(t)) + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(edges) - 2)
    count = np.bincount(idx, minlength=len(edges) - 1)
    keep = count > 0
    low = np.full(len(edges) - 1, np.inf)
    high = np.full(len(edges) - 1, -np.inf)
    np.minimum.at(low, idx, y)
    np.maximum.at(high, idx, y)
    mean = np.bincount(idx, weights=y, minlength=len(edges) - 1)[keep] / count[keep]
    mid = 0.5 * (edges[:-1] + edges[1:])
    return mid[keep], low[keep], mean, high[keep]


def control_figure(flights: dict[str, FlightRecord], styles: dict[str, tuple[str, str]], zoom: tuple[float, float], title: str,
                   path: Path, applied: bool = False) -> Path:
    """The (4, n + 1) actuator panels of Figs 9 and 11: one column per flight over the whole
    flight (the commanded Ua's range per bucket shaded, its mean, or with ``applied`` the applied
    Ua, as a line), the rows sharing their y axis; the last column the ``zoom`` window with every
    flight's commanded Ua as steps with a dot per tick (and the applied Ua as a line). One
    legend, above the panels."""
    n = len(flights)
    fig = plt.figure(figsize=(4.0 + 3.6 * n, 10.5))
    gs = fig.add_gridspec(len(ACTUATORS), n + 1, width_ratios=[3] * n + [2.4])
    handles: dict[str, dict[str, object]] = {name: {} for name in flights}  # per flight: one legend column each
    for i, act in enumerate(ACTUATORS):
        first = None
        for j, (name, rec) in enumerate(flights.items()):
            ax = fig.add_subplot(gs[i, j], sharex=first, sharey=first)
            first = first or ax
            color, ls = styles[name]
            mid, low, mean, high = _band(rec.t_command, rec.actuators[:, i])
            band = ax.fill_between(mid, low, high, color=color, alpha=0.3, lw=0)
            if applied:
                (line,) = ax.plot(*_thin(rec.t_command, rec.actuators_applied[:, i]), color=color, ls=ls, lw=1.0)
            else:
                (line,) = ax.plot(mid, mean, color=color, ls=ls, lw=0.9)
            ax.axvspan(*zoom, color="0.5", alpha=0.4, lw=1)
            handles[name].setdefault(f"{_label(name)}: commanded, range over {_bucket(rec)}", band)
            handles[name].setdefault(f"{_label(name)}: " + ("applied" if applied else f"commanded, mean over {_bucket(rec)}"), line)
            if i == 0:
                ax.set_title(_label(name), color=color, fontsize=10)
            if j == 0:
                ax.set_ylabel(f"{act} (rad)")
            else:
                ax.tick_params(labelleft=False)
            if i == len(ACTUATORS) - 1:
                ax.set_xlabel("time (s)")
            else:
                ax.tick_params(labelbottom=False)
            ax.grid(alpha=0.3)
        z = fig.add_subplot(gs[i, n])
        for name, rec in flights.items():
            color, ls = styles[name]
            m = (rec.t_command >= zoom[0]) & (rec.t_command <= zoom[1])
            dots = {"marker": ".", "ms": 3} if m.sum() <= ZOOM_DOTS else {}
            (step,) = z.step(rec.t_command[m], rec.actuators[m, i], where="post", color=color, ls=ls, lw=0.9, **dots)
            handles[name].setdefault(f"{_label(name)}: commanded" + (", a dot per tick" if dots else "") + " (zoom)", step)
            if applied:
                (wide,) = z.plot(rec.t_command[m], rec.actuators_applied[m, i], color=color, lw=2.5, alpha=0.45)
                handles[name].setdefault(f"{_label(name)}: applied (zoom)", wide)
        if i == 0:
            z.set_title(f"zoom {zoom[0]:g}-{zoom[1]:g} s", fontsize=10)
        if i == len(ACTUATORS) - 1:
            z.set_xlabel("time (s)")
        z.grid(alpha=0.3)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    labels = [label for mine in handles.values() for label in mine]
    _legend_above(fig, [h for mine in handles.values() for h in mine.values()], labels, title, ncol=n)
    return save_figure(fig, path)


def _bucket(rec: FlightRecord) -> str:
    span = (rec.t_command[-1] - rec.t_command[0]) / min(BAND_BUCKETS, len(rec.t_command)) if len(rec.t_command) > 1 else 0.0
    return f"{span:.2g} s"


def save_figure(fig, path: Path, dpi: int = 110, bbox_inches: str | None = "tight") -> Path:
    fig.savefig(path, dpi=dpi, bbox_inches=bbox_inches)
    plt.close(fig)
    return path
