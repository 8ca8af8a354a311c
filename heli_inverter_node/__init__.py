"""heli_inverter_node: the Dynamic Inverter. Core: :mod:`.inverter` (Lemma 2.1, Fig. 4); node: :mod:`.node`."""

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)
