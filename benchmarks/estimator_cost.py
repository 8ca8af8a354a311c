"""What the sensor suites and the estimator cost the offline engine: CPU seconds per simulated second.

Usage: python -m benchmarks.estimator_cost [SECONDS] [REPEATS]. Flies the paper's flight (AFSMC)
with each suite in turn, REPEATS rounds (the suites alternate, so a drift of the machine's speed
touches each alike), after one warm-up round that loads the compiled code; prints the median CPU
time of the flight loop (time.process_time) per simulated second and its ratio to ``perfect``.
"""

from __future__ import annotations

import statistics
import sys
import time

from heli_afsmc.engines.offline import fly_scenario
from heli_common.scenario import SUITES, scenario_from_dict
from heli_controller_node.config import ControllerConfig


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    seconds = float(argv[0]) if argv else 20.0
    repeats = int(argv[1]) if len(argv) > 1 else 3
    config = ControllerConfig.from_file(None)
    cpu: dict[str, list[float]] = {s: [] for s in SUITES}
    for round_ in range(repeats + 1):
        for suite in SUITES:
            scenario = scenario_from_dict({"duration_s": seconds, "sensors": {"suite": suite}})
            t0 = time.process_time()
            fly_scenario(scenario, config, "afsmc")
            if round_:
                cpu[suite].append((time.process_time() - t0) / seconds)
    base = statistics.median(cpu["perfect"])
    print(f"offline engine, AFSMC, {seconds:g} s flights, median of {repeats} (CPU s per simulated s)")
    for suite in SUITES:
        m = statistics.median(cpu[suite])
        print(f"  {suite:12s} {m * 1000:7.1f} ms  x{m / base:5.2f}  (runs: {', '.join(f'{x * 1000:.1f}' for x in cpu[suite])})")


if __name__ == "__main__":
    main()
