"""trajectory_node: the reference. Core: :mod:`.reference` (figure-8 of eq 5.49, hover); node: :mod:`.node`."""
