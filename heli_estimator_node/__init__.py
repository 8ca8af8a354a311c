"""heli_estimator_node: the EKF that fuses a vehicle's sensors into the estimate the controller reads."""

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)
