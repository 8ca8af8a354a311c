"""One colour per control law in every figure (compare, plot, study, sweep, report).

:data:`LAW_COLORS` is the table, keyed by the controller's name (the name the controller
registry and the bags use: ``smc``, ``afsmc``, ...). A name it does not list (a law added
later, a third-party one) gets a colour from :data:`FALLBACK_COLORS` chosen by a CRC-32 of the
name: the same name is the same colour in every figure, run and process (Python's ``hash`` is
salted per process, so it is not used). Two lines of one law in one figure (two AFSMC bags,
two sweep labels of one law) keep the law's colour and differ in line style
(:func:`series_styles`).
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable

LAW_COLORS: dict[str, str] = {
    "afsmc": "#1f77b4",  # blue
    "smc": "#d62728",  # red
    "ismc": "#2ca02c",  # green
    "pid": "#9467bd",  # purple
}
"""The colour of each known law (matplotlib's tab10 blue, red, green, purple)."""

FALLBACK_COLORS: tuple[str, ...] = ("#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")
"""Colours for laws :data:`LAW_COLORS` does not list: the rest of tab10, none of the table's."""

LAW_LABELS: dict[str, str] = {"afsmc": "AFSMC", "smc": "SMC", "ismc": "ISMC", "pid": "PID"}

LINESTYLES: tuple[str, ...] = ("-", "--", ":", "-.")
"""The line styles of the first, second, ... line of one law in one figure."""

REFERENCE_COLOR = "k"
"""The reference trajectory, in every figure."""


def law_color(name: str | None) -> str:
    """The colour of the law called ``name`` (case-insensitive); a fixed fallback colour for an unknown name."""
    key = (name or "").strip().lower()
    if key in LAW_COLORS:
        return LAW_COLORS[key]
    return FALLBACK_COLORS[zlib.crc32(key.encode()) % len(FALLBACK_COLORS)]


def law_label(name: str | None) -> str:
    """How a figure names the law ``name``: ``SMC``, ``AFSMC``, ..., or the name itself."""
    key = (name or "").strip().lower()
    return LAW_LABELS.get(key, name or "?")


def series_styles(series: Iterable[tuple[str, str | None]]) -> dict[str, tuple[str, str]]:
    """``{label: (colour, line style)}`` for ``(label, law)`` pairs in drawing order: the law's
    colour, and the n-th label of one law the n-th of :data:`LINESTYLES`."""
    seen: dict[str, int] = {}
    out = {}
    for label, law in series:
        key = (law or label).strip().lower()
        n = seen.get(key, 0)
        seen[key] = n + 1
        out[label] = (law_color(key), LINESTYLES[n % len(LINESTYLES)])
    return out
