"""Progress on a terminal (sim time, real-time factor, ETA); silent when not on a terminal."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from heli_sim_node.lockstep import REALTIME_TARGET


class _TerminalLine:
    """One line rewritten in place on a terminal (``\\r``), silent elsewhere; ``done`` ends it."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._shown = False

    def _show(self, text: str) -> None:
        if not self.enabled:
            return
        self.stream.write("\r" + text)
        self.stream.flush()
        self._shown = True

    def done(self) -> None:
        if self.enabled and self._shown:
            self.stream.write("\n")
            self.stream.flush()


class Progress(_TerminalLine):
    """``update(t_sim, wall)`` about once a sim second; ``file`` also gets the figures as JSON
    (for a parent process that shows several flights at once)."""

    def __init__(self, label: str, duration_s: float, stream=None, file: Path | None = None, pace: float = 0.0) -> None:
        super().__init__(stream)
        self.label, self.duration, self.pace = label, duration_s, pace
        self.file = file
        self.start = time.monotonic()

    def line(self, t_sim: float, wall: float) -> str:
        rtf = t_sim / wall if wall > 0 else float("inf")
        eta = (self.duration - t_sim) / rtf if rtf > 0 else float("inf")
        line = f"{self.label}: t = {t_sim:6.1f} / {self.duration:.1f} s  {rtf:5.1f}x real time  ETA {eta:5.1f} s"
        if self.pace and t_sim >= 1.0 and rtf < REALTIME_TARGET * self.pace:
            line += f"  BEHIND pace {self.pace:g}"
        return line

    def update(self, t_sim: float, wall: float | None = None) -> None:
        wall = time.monotonic() - self.start if wall is None else wall
        if self.file is not None:
            try:
                self.file.write_text(json.dumps({"t_sim": t_sim, "wall": wall, "duration": self.duration}))
            except OSError:
                self.file = None  # progress is a convenience: never fail a flight for it
        self._show(self.line(t_sim, wall))


def watch(files: dict[str, Path], procs, stream=None, period_s: float = 0.5) -> None:
    """Show the progress of several child flights on one terminal line until all have exited."""
    stream = stream or sys.stderr
    tty = hasattr(stream, "isatty") and stream.isatty()
    while any(p.poll() is None for p in procs):
        if tty:
            parts = []
            for name, f in files.items():
                try:
                    d = json.loads(f.read_text())
                    rtf = d["t_sim"] / d["wall"] if d["wall"] > 0 else 0.0
                    eta = (d["duration"] - d["t_sim"]) / rtf if rtf > 0 else float("inf")
                    parts.append(f"{name} {d['t_sim']:5.1f}/{d['duration']:.0f} s {rtf:4.1f}x ETA {eta:4.0f} s")
                except (OSError, ValueError, KeyError):
                    parts.append(f"{name} starting")
            stream.write("\r" + " | ".join(parts))
            stream.flush()
        time.sleep(period_s)  # a terminal display, not the control path
    if tty:
        stream.write("\n")


class TaskProgress(_TerminalLine):
    """``update(done, total, counts)`` for a sweep: flights done of total, counts by status, ETA; silent when not on a terminal."""

    def __init__(self, label: str, stream=None) -> None:
        super().__init__(stream)
        self.label = label
        self.start = time.monotonic()
        self._first: int | None = None

    def line(self, done: int, total: int, counts: dict[str, int], wall: float) -> str:
        first = self._first if self._first is not None else done
        rate = (done - first) / wall if wall > 0 else 0.0
        eta = f"{(total - done) / rate:5.0f} s" if rate > 0 else "    ?"
        width = 30
        filled = int(width * done / total) if total else width
        status = " ".join(f"{k} {v}" for k, v in counts.items())
        return f"{self.label}: [{'#' * filled}{'.' * (width - filled)}] {done}/{total}  {status}  {rate:5.2f}/s  ETA {eta}"

    def update(self, done: int, total: int, counts: dict[str, int]) -> None:
        if self._first is None:
            self._first = done  # rows kept from an earlier run do not count towards the rate
            self.start = time.monotonic()
        self._show(self.line(done, total, counts, time.monotonic() - self.start))
