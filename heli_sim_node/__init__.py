"""heli_sim_node: the plant. Core: :mod:`.plant` (full model 2.1-2.9), :mod:`.wind` (5.50); node: :mod:`.node`."""

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)
