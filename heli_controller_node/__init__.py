"""heli_controller_node: SMC and AFSMC.

Core: :mod:`.config` (gains, fuzzy sets, rates), :mod:`.fuzzy` (3.38-3.40),
:mod:`.command_filter`, :mod:`.sliding` (the hierarchical laws, 3.34 / 3.43, adaptive law);
node: :mod:`.node`.
"""

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)

CONTROLLERS: tuple[str, ...] = ("afsmc", "smc")
"""The laws this package implements (the ``controller`` parameter's choices); here, not in
:mod:`.config`, so that the CLI's parser has them without loading numpy."""
