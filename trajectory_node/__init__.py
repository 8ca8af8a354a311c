"""trajectory_node: the reference. Core: :mod:`.reference` (figure-8 of eq 5.49, hover); node: :mod:`.node`."""

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)
