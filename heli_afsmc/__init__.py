"""heli-afsmc runners: the CLI, the flight engines (offline, graph, processes), bags and figures."""

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)

__version__ = "0.1.0"
