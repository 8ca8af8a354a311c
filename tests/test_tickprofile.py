"""`make bench`'s tick breakdown (benchmarks/tickprofile.py) still wraps what the graph calls.

The breakdown wraps the nodes' functions by name; a renamed function makes `make bench` fail
after its first half hour. This flies the breakdown's own 2 s in-process flight in a fresh
process (the wrapping changes the modules of the process it runs in).
"""

import json
import subprocess
import sys

from tests.conftest import ROOT


def test_the_tick_breakdown_books_every_node_s_stages():
    run = subprocess.run([sys.executable, "-m", "benchmarks.bench", "_graph", "afsmc", "2", "split", "events"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    stages = out["per_tick_us"]
    # Each node's own callback and its compiled step ran on every tick, and got CPU time.
    for node in ("plant", "trajectory", "controller", "inverter", "recorder"):
        assert stages[f"{node}: callback"] > 0, node
    for node in ("plant", "trajectory", "controller", "inverter"):
        assert stages[f"{node}: kernel"] > 0, node
