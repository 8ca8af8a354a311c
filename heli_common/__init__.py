"""Shared pure pieces of heli-afsmc: Table 2 parameters, signal layouts, rotations, rates, scenarios.

Nothing in this package imports rclpy or ROS message types outside :mod:`heli_common.ros`, the
ROS layer the nodes use (tests/test_layering.py checks it).
"""

from heli_common import numba_cache as _numba_cache  # stdlib only

_numba_cache.configure()  # before any project module decorates a compiled function (see numba_cache)
