"""The ament_python shape: colcon builds the package into the layout `ros2 run` expects."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NODES = ["heli_sim_node", "trajectory_node", "heli_controller_node", "heli_inverter_node", "heli_estimator_node", "heli_bag_recorder",
         "heli_foxglove_bridge"]


def test_colcon_build_installs_the_ros_layout(tmp_path, domain_id):
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.fail("colcon is not installed in the venv (requirements.txt pins colcon-core and colcon-ros)")
    src = tmp_path / "src" / "heli_afsmc"
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    out = subprocess.run([str(colcon), "build", "--base-paths", "src"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    inst = tmp_path / "install" / "heli_afsmc"
    assert (inst / "share" / "ament_index" / "resource_index" / "packages" / "heli_afsmc").is_file()
    assert (inst / "share" / "heli_afsmc" / "package.xml").is_file()
    assert (inst / "share" / "heli_afsmc" / "config" / "heli_afsmc.yaml").is_file()
    for node in NODES:  # where `ros2 run heli_afsmc <node>` looks
        assert os.access(inst / "lib" / "heli_afsmc" / node, os.X_OK), node
    # The installed executable runs from the install space and refuses a bad parameter clearly.
    site = next((inst / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, PYTHONPATH=str(site), ROS_DOMAIN_ID=str(domain_id))
    run = subprocess.run([str(inst / "lib" / "heli_afsmc" / "heli_sim_node"), "--ros-args", "-p", "pace:=-1.0"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "pace" in run.stderr
    # The default parameter file is found inside the install, not in the source tree.
    where = subprocess.run([sys.executable, "-c", "from heli_common.paramspec import DEFAULT_PARAMS_FILE as f; print(f, f.is_file())"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    path, found = where.stdout.split()
    assert found == "True" and Path(path).is_relative_to(inst), where.stdout + where.stderr
