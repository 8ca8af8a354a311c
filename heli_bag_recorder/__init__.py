"""heli_bag_recorder: the flight recorder node (rosbag2-layout MCAP)."""

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)
