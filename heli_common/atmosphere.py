"""The ISA troposphere (ICAO Doc 7488): static pressure of an altitude and back, the barometer's model.

The world frame's z = 0 is taken as ISA sea level (an assumption: set a site's altitude by
offsetting z). The sensor kernel turns an altitude into the pressure on the wire
(:func:`pressure_from_altitude`); the estimator turns it back (:func:`altitude_from_pressure`),
the same functions in every engine.
"""

from __future__ import annotations

from numba import njit

P0_PA = 101325.0  # sea-level pressure
T0_K = 288.15  # sea-level temperature
LAPSE_K_PER_M = 0.0065  # troposphere temperature lapse rate
EXPONENT = 5.25588  # g0 M / (R L), ICAO's value


@njit(cache=True)
def pressure_from_altitude(h_m):
    """Static pressure, Pa, at altitude ``h_m`` (m, up)."""
    return P0_PA * (1.0 - LAPSE_K_PER_M * h_m / T0_K) ** EXPONENT


@njit(cache=True)
def altitude_from_pressure(p_pa):
    """Altitude, m, of static pressure ``p_pa`` (Pa)."""
    return T0_K / LAPSE_K_PER_M * (1.0 - (p_pa / P0_PA) ** (1.0 / EXPONENT))


def pressure_slope_pa_per_m() -> float:
    """|dp/dh| at sea level, Pa/m (about 12.0): the barometer's metres as pascals, for its message's variance."""
    return P0_PA * EXPONENT * LAPSE_K_PER_M / T0_K
