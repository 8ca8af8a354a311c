"""Figures in the spirit of the paper's Figs 6-9, drawn from bags."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from heli_afsmc.analysis.metrics import ACTUATORS, FlightRecord, error_norm  # noqa: E402

COLORS = {"smc": "tab:red", "afsmc": "tab:blue", "ismc": "tab:orange", "pid": "tab:green"}
CYCLE = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
FORMATS = ("png", "pdf", "svg")
_COLOR_OF: dict[str, str] = {}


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
    return {"smc": "SMC", "afsmc": "AFSMC", "ismc": "ISMC", "pid": "PID"}.get(name, name)


def _color(name: str) -> str:
    return COLORS.get(name) or _COLOR_OF.get(name, "k")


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
             tmax: float | None = None) -> list[Path]:
    """Write fig6_position, fig7_path3d, fig8_error and fig9_control (``fmt``: png, pdf or svg); return the paths.

    ``flights`` maps a label to each flight, one line each (``smc``/``afsmc`` keys keep the
    paper's colours). ``zoom`` is the window of Fig. 9's right-hand panels, s: by default
    60-61 s (inside the lateral wind), or the last whole second before the end of a shorter
    flight. ``tmax`` cuts every flight at that time, s."""
    if fmt not in FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    out.mkdir(parents=True, exist_ok=True)
    if tmax is not None:
        flights = {name: _until(rec, tmax) for name, rec in flights.items()}
    _COLOR_OF.clear()
    _COLOR_OF.update({name: CYCLE[i % len(CYCLE)] for i, name in enumerate(flights)})
    zoom = zoom or default_zoom(flights.values())
    paths = [_fig6(flights, out, fmt), _fig7(flights, out, fmt), _fig8(flights, out, fmt), _fig9(flights, out, zoom, fmt)]
    plt.close("all")
    return paths


def default_zoom(records) -> tuple[float, float]:
    """Fig. 9's zoom window: 60-61 s (inside the lateral wind), or the last whole second of a shorter flight."""
    end = min(r.t_command[-1] for r in records if len(r.t_command))
    return (60.0, 61.0) if end >= 61.0 else (max(0.0, end - 1.5), max(0.5, end - 0.5))


def _fig6(flights, out, fmt):
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    first = next(iter(flights.values()))
    for i, (ax, axis) in enumerate(zip(axes, "xyz")):
        ax.plot(*_thin(first.t, first.reference[:, i]), "k--", lw=1.2, label="reference")
        for name, rec in flights.items():
            ax.plot(*_thin(rec.t, rec.position[:, i]), color=_color(name), lw=0.9, label=_label(name))
        ax.set_ylabel(f"{axis} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"Fig. 6 - position tracking, {_title(flights)}")
    return save_figure(fig, out / f"fig6_position.{fmt}")


def _fig7(flights, out, fmt):
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    first = next(iter(flights.values()))
    ax.plot(*_stride(first.reference).T, "k--", lw=1.0, label="reference")
    for name, rec in flights.items():
        ax.plot(*_stride(rec.position).T, color=_color(name), lw=0.8, label=_label(name))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend()
    ax.set_title(f"Fig. 7 - 3D path, {_title(flights)}")
    return save_figure(fig, out / f"fig7_path3d.{fmt}")


def _fig8(flights, out, fmt):
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 7))
    for name, rec in flights.items():
        e = error_norm(rec)
        a.plot(*_thin(rec.t, e), color=_color(name), lw=0.9, label=_label(name))
        late = rec.t >= 15.0
        b.plot(*_thin(rec.t[late], 1000 * e[late]), color=_color(name), lw=0.7, label=_label(name))
    a.set_ylabel("||P_d - P|| (m)")
    a.set_yscale("log")
    b.set_ylabel("||P_d - P|| (mm), t >= 15 s")
    b.set_xlabel("time (s)")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")
    fig.suptitle(f"Fig. 8 - tracking error, {_title(flights)}")
    return save_figure(fig, out / f"fig8_error.{fmt}")


def _fig9(flights, out, zoom, fmt):
    fig, axes = plt.subplots(4, 2, figsize=(13, 10), gridspec_kw={"width_ratios": [3, 1]})
    for i, (full, z) in enumerate(axes):
        for name, rec in flights.items():
            full.plot(*_thin(rec.t_command, rec.actuators[:, i]), color=_color(name), lw=0.5, label=_label(name), alpha=0.8)
            m = (rec.t_command >= zoom[0]) & (rec.t_command <= zoom[1])
            z.step(rec.t_command[m], rec.actuators[m, i], where="post", color=_color(name), lw=0.8, label=_label(name))
    return control_panels(fig, axes, zoom, f"Fig. 9 - control efforts Ua = [theta_m, theta_t, a_s, b_s], {_title(flights)}",
                          out / f"fig9_control.{fmt}")


def control_panels(fig, axes, zoom, title: str, path: Path, **legend) -> Path:
    """Label, shade and save the (4, 2) actuator panels of Figs 9 and 11: full flight left, ``zoom`` right."""
    for i, act in enumerate(ACTUATORS):
        full, z = axes[i]
        full.set_ylabel(f"{act} (rad)")
        full.axvspan(*zoom, color="0.85")
        z.set_title(f"zoom {zoom[0]:g}-{zoom[1]:g} s" if i == 0 else "", fontsize=9)
        for ax in (full, z):
            ax.grid(alpha=0.3)
    axes[0][0].legend(loc="upper right", **legend)
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def save_figure(fig, path: Path, dpi: int = 110, bbox_inches: str | None = "tight") -> Path:
    fig.savefig(path, dpi=dpi, bbox_inches=bbox_inches)
    plt.close(fig)
    return path

