"""Tracking per sensor suite and law: MAE after 15 s over seeded flights (offline, paper's flight).

Usage: python -m benchmarks.suite_tracking SUITE SECONDS SEEDS. Prints per law the median, min
and max MAE after 15 s over ``sensors.seed`` 0..SEEDS-1 (``perfect``: one flight), the worst
error after 15 s and how the flights ended. Every metric is on the true state, not the estimate.
"""

from __future__ import annotations

import sys

import numpy as np

from heli_afsmc.analysis.metrics import AFTER_S, compute_metrics, error_norm
from heli_afsmc.engines.offline import fly_scenario
from heli_common.scenario import scenario_from_dict
from heli_controller_node.config import ControllerConfig


def main(argv: list[str] | None = None) -> None:
    suite, seconds, seeds = (sys.argv[1:] if argv is None else argv)[:3]
    seconds, seeds = float(seconds), 1 if suite == "perfect" else int(seeds)
    config = ControllerConfig.from_file(None)
    for law in ("smc", "afsmc"):
        maes, worst, statuses = [], [], set()
        for seed in range(seeds):
            sensors = {"suite": suite} | ({} if suite == "perfect" else {"seed": seed})
            res = fly_scenario(scenario_from_dict({"duration_s": seconds, "sensors": sensors}), config, law)
            maes.append(compute_metrics(res.record)["mae_after_15s_m"])
            worst.append(float(error_norm(res.record)[res.record.t >= AFTER_S].max()))
            statuses.add(res.status.name)
        print(f"{suite} {law}: {seeds} flights, MAE after {AFTER_S:g} s median {1e3 * np.median(maes):.1f} mm "
              f"(min {1e3 * min(maes):.1f}, max {1e3 * max(maes):.1f}), worst error after {AFTER_S:g} s {max(worst):.2f} m, "
              f"ended {', '.join(sorted(statuses))}")


if __name__ == "__main__":
    main()
