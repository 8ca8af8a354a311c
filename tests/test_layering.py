"""The house's rules, from the code's own imports: a pure core under a ROS layer, imports downward only.

Pure: every module of ``heli_common`` outside ``heli_common/ros``, every node folder's modules
except its ``node.py``, and ``heli_afsmc/analysis`` and the offline engine. They never import
rclpy or ROS messages (statically, nor at run time). Downward: ``heli_common`` imports no node
folder and no runner; no node folder's core imports another node folder.
"""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NODE_FOLDERS = ("heli_sim_node", "trajectory_node", "heli_controller_node", "heli_estimator_node", "heli_inverter_node", "heli_bag_recorder",
                "heli_foxglove_bridge")
ROS_ROOTS = {"rclpy", "geometry_msgs", "sensor_msgs", "std_msgs", "rosgraph_msgs", "diagnostic_msgs", "builtin_interfaces",
             "rcl_interfaces", "nav_msgs", "visualization_msgs", "tf2_msgs"}


def _modules(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


def _pure_modules() -> list[Path]:
    mods = [p for p in _modules("heli_common") if "ros" not in p.relative_to(ROOT / "heli_common").parts[:-1]]
    for folder in NODE_FOLDERS:
        mods += [p for p in _modules(folder) if p.name != "node.py"]
    return mods + _modules("heli_afsmc/analysis") + [ROOT / "heli_afsmc/engines/offline.py"]


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _roots(path: Path) -> set[str]:
    return {n.split(".")[0] for n in _imports(path)}


def test_the_pure_layer_is_found_by_glob_and_covers_every_core():
    pure = {p.relative_to(ROOT).as_posix() for p in _pure_modules()}
    for must in ("heli_common/signals.py", "heli_sim_node/dynamics.py", "heli_controller_node/kernel.py", "heli_inverter_node/inverter.py",
                 "trajectory_node/reference.py", "heli_bag_recorder/writer.py", "heli_afsmc/analysis/metrics.py"):
        assert must in pure


def test_pure_sources_import_no_ros():
    for path in _pure_modules():
        bad = _roots(path) & ROS_ROOTS
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_heli_common_imports_no_node_and_no_runner():
    for path in _modules("heli_common"):
        bad = _roots(path) & (set(NODE_FOLDERS) | {"heli_afsmc"})
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_no_node_core_imports_another_node():
    for folder in NODE_FOLDERS:
        for path in _modules(folder):
            bad = _roots(path) & (set(NODE_FOLDERS) - {folder}) | (_roots(path) & {"heli_afsmc"})
            assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_pure_modules_do_not_load_rclpy_at_run_time():
    mods = [p.relative_to(ROOT).with_suffix("").as_posix().replace("/", ".") for p in _pure_modules()]
    mods = [m.removesuffix(".__init__") for m in mods]
    code = "import sys\n" + "".join(f"import {m}\n" for m in mods) + f"print(sorted(m for m in sys.modules if m.split('.')[0] in {ROS_ROOTS!r}))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_cli_parser_loads_no_numpy():
    """``heli-afsmc --help``, ``param``, ``up`` and ``graph`` start without the numerical stack
    (about 0.2 s here): its modules load inside the commands that use them."""
    import subprocess
    import sys

    code = "import sys, heli_afsmc.cli; heli_afsmc.cli.build_parser(); print(sorted(m for m in ('numpy', 'yaml', 'rclpy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
