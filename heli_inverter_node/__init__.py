"""heli_inverter_node: the Dynamic Inverter. Core: :mod:`.inverter` (Lemma 2.1, Fig. 4); node: :mod:`.node`."""
