"""Foxglove live view of the graph (foxglove-sdk WebSocket server)."""

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)
