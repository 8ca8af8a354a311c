"""Fuzzy basis functions, eqs (3.38)-(3.40).

One fuzzy system per channel, with two inputs ``(e_i, e_dot_i)``, ``n`` Gaussian sets on each
input (``n^2`` rules), singleton fuzzifier, product inference and centre-average
defuzzification. With normalised firing strengths xi (3.39) the output is
``f_hat = theta^T xi`` (3.40).
"""

from __future__ import annotations

import numpy as np


class FuzzyBasis:
    """The sets of ``c`` channels' fuzzy systems, as the compiled
    :func:`heli_controller_node.kernel.fuzzy_basis` reads them.

    Parameters
    ----------
    e_centers, edot_centers : array_like, shape (c, n)
        Centres of the Gaussian sets on the error and error-rate input of each channel.
    e_sigma, edot_sigma : array_like, shape (c,)
        Widths of those sets (one per channel and input), same units as the inputs.
    """

    def __init__(self, e_centers, e_sigma, edot_centers, edot_sigma) -> None:
        self.e_centers = np.ascontiguousarray(np.atleast_2d(np.asarray(e_centers, dtype=float)))
        self.edot_centers = np.ascontiguousarray(np.atleast_2d(np.asarray(edot_centers, dtype=float)))
        c, n = self.e_centers.shape
        if self.edot_centers.shape != (c, n):
            raise ValueError("error and error-rate centres must have the same shape (channels, sets)")
        self.e_inv = 1.0 / np.asarray(e_sigma, dtype=float).reshape(c)
        self.edot_inv = 1.0 / np.asarray(edot_sigma, dtype=float).reshape(c)
        if not (np.all(np.isfinite(self.e_inv)) and np.all(self.e_inv > 0) and np.all(np.isfinite(self.edot_inv)) and np.all(self.edot_inv > 0)):
            raise ValueError("fuzzy set widths must be positive and finite")
        self.channels, self.rules = c, n * n
