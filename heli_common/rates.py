"""Loop rates: physics, control, approximation and adaptation, and their consistency rules."""

from __future__ import annotations

from dataclasses import dataclass

from heli_common.paramspec import ParamSpec

RATE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("rates.physics_hz", "int", 1000, "Plant integration rate (RK4 step = 1/physics_hz)", 1, 100000, read_only=True),
    ParamSpec("rates.control_hz", "int", 500, "Control-law rate; physics_hz must be a multiple of it", 1, 100000, read_only=True),
    ParamSpec("rates.approximation_hz", "int", 250, "Fuzzy approximation (f_hat = theta^T xi) rate; divides control_hz", 1, 100000, read_only=True),
    ParamSpec("rates.adaptation_hz", "int", 100, "Adaptive-law (theta update) rate; divides control_hz", 1, 100000, read_only=True),
)


@dataclass(frozen=True)
class Rates:
    """Loop rates in Hz. All loops tick on the control grid, the plant substeps it."""

    physics_hz: int = 1000
    control_hz: int = 500
    approximation_hz: int = 250
    adaptation_hz: int = 100

    def __post_init__(self) -> None:
        for name in ("physics_hz", "control_hz", "approximation_hz", "adaptation_hz"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise ValueError(f"rates.{name}: must be a positive integer, got {v!r}")
        if self.physics_hz % self.control_hz:
            raise ValueError(f"rates: physics_hz ({self.physics_hz}) must be a multiple of control_hz ({self.control_hz})")
        if 1_000_000_000 % self.physics_hz:
            raise ValueError(f"rates: physics_hz ({self.physics_hz}) must divide 1e9 so that stamps are exact in ns")
        for name in ("approximation_hz", "adaptation_hz"):
            if self.control_hz % getattr(self, name):
                raise ValueError(f"rates: {name} ({getattr(self, name)}) must divide control_hz ({self.control_hz})")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return self.physics_hz // self.control_hz

    @property
    def approximation_every(self) -> int:
        """Control ticks between approximation ticks."""
        return self.control_hz // self.approximation_hz

    @property
    def adaptation_every(self) -> int:
        return self.control_hz // self.adaptation_hz

    @property
    def control_period_ns(self) -> int:
        return 1_000_000_000 // self.control_hz

    @classmethod
    def from_parameters(cls, values: dict) -> Rates:
        return cls(**{k.split(".", 1)[1]: int(values[k]) for k in (s.name for s in RATE_SPECS)})
