"""What two workers can give on this machine, without Dask: the front's flights flown by one
process, then the same flights split in two halves flown by two independent processes at once.

``serial / (2 x parallel)`` is the parallel efficiency two Dask workers could reach at best here
(no scheduler, no transfers, no batching); the bench's front row (benchmarks/bench.py ``_front``)
is read against it. A pure-Python loop is timed the same way, one copy then two at once: the
ceiling of the cores themselves, before memory and caches are shared by two flights.

    python -m benchmarks.parallel_ceiling [PLANTS] [SCALES] [DURATION_S]
"""

from __future__ import annotations

import json
import subprocess
import sys
import time


def _loop() -> None:
    """30 million multiply-adds in pure Python: the cores' own ceiling, with no memory to share."""
    s = 0
    for i in range(30_000_000):
        s += i * i


def _fly(half: int, plants: int, scales: int, duration: float) -> float:
    """Fly half ``half`` (0, 1; 2: all) of the front's flights (bench.front_tasks, as the bench's
    front row) in this process; their wall time."""
    from benchmarks.bench import front_tasks
    from heli_afsmc import sweep as sw

    tasks = front_tasks(plants, scales, duration)
    mine = tasks if half == 2 else tasks[half::2]
    sw.warm_up()
    t0 = time.perf_counter()
    sw.fly_batch(mine)
    return time.perf_counter() - t0


def _together(argvs: list[list[str]]) -> list[float]:
    """Run each argv as a process at the same time; each one's printed wall time."""
    procs = [subprocess.Popen(a, stdout=subprocess.PIPE, text=True) for a in argvs]
    return [float(p.communicate()[0].strip().splitlines()[-1]) for p in procs]


def main(argv: list[str]) -> int:
    if argv and argv[0] == "_fly":
        print(_fly(int(argv[1]), int(argv[2]), int(argv[3]), float(argv[4])))
        return 0
    if argv and argv[0] == "_loop":
        t0 = time.perf_counter()
        _loop()
        print(time.perf_counter() - t0)
        return 0
    try:
        plants, scales, duration = (int(argv[0]) if argv else 10), (int(argv[1]) if len(argv) > 1 else 4), \
            (float(argv[2]) if len(argv) > 2 else 120.0)
        if len(argv) > 3 or plants < 1 or scales < 1 or not duration > 0:
            raise ValueError
    except ValueError:
        print("usage: python -m benchmarks.parallel_ceiling [PLANTS >= 1] [SCALES >= 1] [DURATION_S > 0]", file=sys.stderr)
        return 2
    me = [sys.executable, "-m", "benchmarks.parallel_ceiling"]
    loop_one = _together([me + ["_loop"]])[0]
    loop_two = _together([me + ["_loop"], me + ["_loop"]])
    serial = _together([me + ["_fly", "2", str(plants), str(scales), str(duration)]])[0]
    halves = _together([me + ["_fly", str(h), str(plants), str(scales), str(duration)] for h in (0, 1)])
    out = {"plants": plants, "scales": scales, "duration_s": duration,
           "loop_one_s": loop_one, "loop_two_s": loop_two, "loop_efficiency": loop_one / max(loop_two),
           "serial_s": serial, "halves_s": halves, "flight_efficiency": serial / (2 * max(halves))}
    print(json.dumps(out, indent=1))
    print(f"pure-Python loop: one {loop_one:.2f} s, two at once {loop_two[0]:.2f} / {loop_two[1]:.2f} s: "
          f"efficiency {100 * out['loop_efficiency']:.0f} %")
    print(f"front flights ({plants} plants x {scales} scales x every law, {duration:g} s): one process {serial:.2f} s, "
          f"two halves at once {halves[0]:.2f} / {halves[1]:.2f} s: efficiency {100 * out['flight_efficiency']:.0f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
