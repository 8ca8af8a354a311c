"""The README's command blocks run as written, from a fresh directory holding only `.venv` and `config`.

Shortened where they must be: every flight, study and graph started by a block flies a few
seconds of sim time instead of its own duration (`SHORT_S`: 2 s; a graph started with `up` 30 s,
so that `graph` and the block's six `param` calls find it running (at pace 0.5: 60 s; a `param get`
took 23-36 s on a machine loaded twentyfold, and the block passed in 160 s there); a study and `bounds` 16 s, so that their
after-15 s figures exist);
the commands are otherwise the README's, word for word. Left out: `make` (the set-up itself, and the long jobs it names), and
the sweep block, whose SPEC.yaml and scheduler address are placeholders (tests/test_sweep.py
flies sweeps, on a real scheduler too).
"""

import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHORT_S = {"fly": "2", "compare": "2", "up": "30", "study": "16", "bounds": "16"}
DURATION = re.compile(r"--duration \S+")
FLIES = re.compile(r"heli-afsmc (fly|compare|up|study|bounds)\b")
SIM_DURATION = re.compile(r"scenario\.duration_s:=\S+")


def blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```bash\n(.*?)```", text, flags=re.S)


def shortened(block: str) -> str:
    out = []
    for line in block.splitlines():
        if line.lstrip().startswith("make "):
            continue
        found = FLIES.search(line)
        if found:
            code, sep, comment = line.partition("  #")
            short = SHORT_S[found.group(1)]
            code = DURATION.sub(f"--duration {short}", code) if DURATION.search(code) else code.replace(
                found.group(0), found.group(0) + f" --duration {short}", 1)
            line = code + sep + comment
        out.append(SIM_DURATION.sub(f"scenario.duration_s:={SHORT_S['fly']}.0", line))
    return "\n".join(out)


RUNNABLE = [b for b in blocks() if "heli-afsmc sweep SPEC.yaml" not in b and "heli" in b]


def test_the_readme_has_the_blocks_this_test_runs():
    # The flying, node-by-hand (up, param, graph) and plain console-script blocks.
    assert len(RUNNABLE) >= 3
    assert any("heli-afsmc up" in b for b in RUNNABLE) and any("heli_sim_node $P" in b for b in RUNNABLE)


@pytest.mark.parametrize("index", range(len(RUNNABLE)))
def test_a_readme_block_runs_as_written(index, tmp_path, domain_id):
    (tmp_path / ".venv").symlink_to(ROOT / ".venv")
    (tmp_path / "config").symlink_to(ROOT / "config")
    script = "set -euo pipefail\n" + shortened(RUNNABLE[index])
    # The README's own `export ROS_DOMAIN_ID=...` lines are kept; this test's domain replaces them.
    script = re.sub(r"ROS_DOMAIN_ID=\d+", f"ROS_DOMAIN_ID={domain_id}", script)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    # The timeout guards against a hang only: the first block, 22 commands, took more than 600 s in a
    # fresh-clone make test beside two looping graph flights.
    run = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, f"block {index}:\n{script}\n--- stdout\n{run.stdout[-3000:]}\n--- stderr\n{run.stderr[-3000:]}"
    assert "Traceback" not in run.stderr
