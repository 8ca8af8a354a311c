"""heli_sim_node: the plant. Core: :mod:`.plant` (full model 2.1-2.9), :mod:`.wind` (5.50); node: :mod:`.node`."""
