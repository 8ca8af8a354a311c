"""heli-afsmc runners: the CLI, the flight engines (offline, graph, processes), bags and figures."""

__version__ = "0.1.0"
