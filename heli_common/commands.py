"""What a scenario commands beyond its named trajectory: a waypoint file and scripted setpoints.

A waypoint file (scenario ``trajectory: {waypoints: FILE.csv}``) is CSV with the header
``t_s,x_m,y_m,z_m`` and optionally ``yaw_rad``: time-stamped world positions (m, z up) and yaws
(rad), at least two rows, times strictly increasing (the vehicle holds the first waypoint before
its time and the last after its time). :mod:`trajectory_node.commanded` interpolates it.

Scripted setpoints (scenario ``setpoints: [{t_s: 40, position: [x, y, z], yaw: 0.3}, ...]``) are
what a ``/heli/setpoint`` message does at run time, at a time known in advance, so both engines
fly them the same: from the first control tick at or after ``t_s`` the reference leaves its
trajectory for a smooth, feasible transition to the point, and holds it.

Bad files and keys raise :class:`~heli_common.imperfections.ScenarioError`, one line naming the
key, the file and its line.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from heli_common.imperfections import ScenarioError, checked_keys, checked_number

WAYPOINT_COLUMNS = ("t_s", "x_m", "y_m", "z_m", "yaw_rad")
"""The header of a waypoint file (``yaw_rad`` may be left out: yaw 0)."""
MAX_WAYPOINTS = 100_000


@dataclass(frozen=True)
class Waypoints:
    """A waypoint file's rows: ``t_s`` (n,) s, strictly increasing; ``position`` (n, 3) m; ``yaw`` (n,) rad."""

    path: str
    t_s: tuple[float, ...]
    position: tuple[tuple[float, float, float], ...]
    yaw: tuple[float, ...]


@dataclass(frozen=True)
class Setpoint:
    """Go to ``position`` (3,) m with yaw ``yaw`` rad from the first control tick at or after ``t_s``."""

    t_s: float
    position: tuple[float, float, float]
    yaw: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"t_s": self.t_s, "position": list(self.position), "yaw": self.yaw}


def load_waypoints(path: Path | str) -> Waypoints:
    """Read and check a waypoint file (see the module docstring)."""
    path = Path(path)
    where = f"waypoint file {path}"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{where}: cannot read it ({exc.__class__.__name__}: {exc})") from None
    rows = list(csv.reader(text.splitlines()))
    rows = [(i, r) for i, r in enumerate(rows, start=1) if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ScenarioError(f"{where}: empty; expected the header {','.join(WAYPOINT_COLUMNS)} and at least two rows")
    line, header = rows[0]
    header = [h.strip() for h in header]
    if header not in (list(WAYPOINT_COLUMNS), list(WAYPOINT_COLUMNS[:4])):
        raise ScenarioError(f"{where}:{line}: expected the header {','.join(WAYPOINT_COLUMNS)} (yaw_rad optional), got {','.join(header)}")
    body = rows[1:]
    if len(body) < 2 or len(body) > MAX_WAYPOINTS:
        raise ScenarioError(f"{where}: expected 2 to {MAX_WAYPOINTS} waypoints, got {len(body)}")
    t, pos, yaw = [], [], []
    for line, row in body:
        if len(row) != len(header):
            raise ScenarioError(f"{where}:{line}: expected {len(header)} values ({','.join(header)}), got {len(row)}")
        vals = []
        for name, cell in zip(header, row):
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise ScenarioError(f"{where}:{line}: {name}: expected a finite number, got {cell.strip()!r}")
            vals.append(v)
        if t and vals[0] <= t[-1]:
            raise ScenarioError(f"{where}:{line}: t_s must increase strictly, got {vals[0]:g} after {t[-1]:g}")
        t.append(vals[0])
        pos.append((vals[1], vals[2], vals[3]))
        yaw.append(vals[4] if len(vals) == 5 else 0.0)
    if t[0] < 0.0:
        raise ScenarioError(f"{where}:{body[0][0]}: t_s must be >= 0, got {t[0]:g}")
    return Waypoints(str(path), tuple(t), tuple(pos), tuple(yaw))


def setpoints_from_list(data: Any) -> tuple[Setpoint, ...]:
    """The scenario's ``setpoints:`` key: a list of ``{t_s, position, yaw}`` maps, ``t_s`` increasing."""
    if not isinstance(data, Sequence) or isinstance(data, (str, bytes)):
        raise ScenarioError(f"scenario key 'setpoints': expected a list of {{t_s, position: [x, y, z], yaw}}, got {data!r}")
    out: list[Setpoint] = []
    for i, sp in enumerate(data):
        key = f"setpoints[{i}]"
        if not isinstance(sp, Mapping):
            raise ScenarioError(f"scenario key '{key}': expected {{t_s, position: [x, y, z], yaw}}, got {sp!r}")
        checked_keys(key, sp, ("t_s", "position", "yaw"))
        if "t_s" not in sp or "position" not in sp:
            raise ScenarioError(f"scenario key '{key}': needs t_s and position, got {dict(sp)!r}")
        t = checked_number(f"{key}.t_s", sp["t_s"], 0.0)
        p = sp["position"]
        if not isinstance(p, (list, tuple)) or len(p) != 3:
            raise ScenarioError(f"scenario key '{key}.position': expected [x, y, z] in m, got {p!r}")
        position = tuple(checked_number(f"{key}.position", v) for v in p)
        yaw = checked_number(f"{key}.yaw", sp.get("yaw", 0.0))
        if out and t <= out[-1].t_s:
            raise ScenarioError(f"scenario key '{key}.t_s': setpoint times must increase strictly, got {t:g} after {out[-1].t_s:g}")
        out.append(Setpoint(t, position, yaw))  # type: ignore[arg-type]
    return tuple(out)
