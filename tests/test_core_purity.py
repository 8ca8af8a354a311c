"""The pure-numpy core never imports rclpy or ROS messages."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORE = [
    "heli_common/params.py", "heli_common/rotations.py", "heli_common/rotor.py", "heli_common/scenario.py",
    "heli_common/metrics.py", "heli_common/paramspec.py", "heli_common/rates.py", "heli_common/rosenv.py",
    "heli_common/cdr.py",
    "heli_sim_node/plant.py", "heli_sim_node/kernel.py", "heli_sim_node/wind.py", "heli_sim_node/simulator.py",
    "trajectory_node/reference.py",
    "heli_controller_node/fuzzy.py", "heli_controller_node/command_filter.py", "heli_controller_node/sliding.py",
    "heli_controller_node/config.py", "heli_controller_node/bounds.py", "heli_controller_node/kernel.py",
    "heli_inverter_node/inverter.py", "heli_inverter_node/kernel.py", "heli_afsmc/engines/offline.py",
]
ROS_ROOTS = {"rclpy", "geometry_msgs", "sensor_msgs", "std_msgs", "rosgraph_msgs", "diagnostic_msgs", "builtin_interfaces"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_core_sources_import_no_ros():
    for rel in CORE:
        bad = _imports(ROOT / rel) & ROS_ROOTS
        assert not bad, f"{rel} imports {bad}"


def test_core_modules_do_not_load_rclpy_at_run_time():
    mods = [rel[:-3].replace("/", ".") for rel in CORE]
    code = "import sys\n" + "".join(f"import {m}\n" for m in mods) + f"print(sorted(m for m in sys.modules if m.split('.')[0] in {ROS_ROOTS!r}))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
