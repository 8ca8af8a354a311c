"""Progress on a terminal (sim time, real-time factor, ETA); silent when not on a terminal."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, label: str, duration_s: float, stream=None) -> None:
        self.label, self.duration = label, duration_s
        self.stream = stream or sys.stderr
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.monotonic()
        self._shown = False

    def line(self, t_sim: float, wall: float) -> str:
        rtf = t_sim / wall if wall > 0 else float("inf")
        eta = (self.duration - t_sim) / rtf if rtf > 0 else float("inf")
        return f"{self.label}: t = {t_sim:6.1f} / {self.duration:.1f} s  {rtf:5.1f}x real time  ETA {eta:5.1f} s"

    def update(self, t_sim: float, wall: float | None = None) -> None:
        if not self.enabled:
            return
        wall = time.monotonic() - self.start if wall is None else wall
        self.stream.write("\r" + self.line(t_sim, wall))
        self.stream.flush()
        self._shown = True

    def done(self) -> None:
        if self.enabled and self._shown:
            self.stream.write("\n")
            self.stream.flush()
