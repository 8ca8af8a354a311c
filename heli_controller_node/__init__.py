"""heli_controller_node: SMC and AFSMC.

Core: :mod:`.config` (gains, fuzzy sets, rates), :mod:`.fuzzy` (3.38-3.40),
:mod:`.command_filter`, :mod:`.sliding` (the hierarchical laws, 3.34 / 3.43, adaptive law);
node: :mod:`.node`.
"""
