"""Bring your own controller: a law from another package (tests/example_law, the README's PD
example) registers under the entry point group ``heli_afsmc.controllers`` and flies offline and
through the graph with this project unedited; laws that raise, give a non-finite U or have the
wrong layout are refused with one line naming the law and the tick."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from heli_common.params import NOMINAL
from heli_common.scenario import Scenario
from heli_common.signals import Reference, VehicleState
from heli_controller_node.config import ControllerConfig
from heli_controller_node.law import HEAD_SIZE, ControlLaw, LawError, Loops

EXAMPLE = Path(__file__).parent / "example_law"
SHORT = Scenario(duration_s=3.0)


@pytest.fixture(scope="module")
def pd_installed(tmp_path_factory):
    """The example package installed into this venv for this module's tests, then removed (other tests see the built-in laws only).
    Built from a copy, so that the build leaves nothing in the source tree."""
    pip = [sys.executable, "-m", "pip", "-q", "--disable-pip-version-check"]
    source = tmp_path_factory.mktemp("example") / "example_law"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    subprocess.run(pip + ["install", "--no-deps", "--no-build-isolation", "--no-cache-dir", str(source)], check=True,
                   capture_output=True)
    try:
        yield
    finally:
        subprocess.run(pip + ["uninstall", "-y", "heli-pd-example"], check=True, capture_output=True)


def test_an_entry_point_law_is_registered_and_flies_offline(pd_installed):
    from heli_afsmc.engines.offline import fly_scenario
    from heli_controller_node import law_names

    assert "pd" in law_names()
    config = ControllerConfig.from_file(overrides={"controller": "pd", "pd.kp": 1.2})
    assert config.sections["pd"]["kp"] == 1.2  # its section is validated with the rest of the parameter file
    with pytest.raises(ValueError, match="pd.kd"):
        ControllerConfig.from_file(overrides={"pd.kd": -1.0})
    res = fly_scenario(SHORT, config)
    assert res.status.value == "complete" and res.refusal is None
    assert np.all(np.isfinite(res.record.virtual_control))
    # its demanded force (the shared head, written by the shared inversion) reaches the record and the saturation metrics
    f = res.record.demanded_force
    assert f.shape == (len(res.record.t_command), 3) and np.all(np.isfinite(f)) and np.all(f[:, 2] > 0)


def test_an_entry_point_law_flies_the_graph_as_offline(pd_installed, tmp_path):
    from heli_afsmc.engines.graph import fly_graph
    from heli_afsmc.engines.offline import fly_scenario

    base = int(os.environ["ROS_DOMAIN_ID"])
    g = fly_graph(SHORT, "pd", tmp_path, domain_id=(base + 57) % 100 + 1)
    off = fly_scenario(SHORT, ControllerConfig.from_file(), "pd")
    np.testing.assert_array_equal(g.record.position, off.record.position[::SHORT.rates.substeps])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)
    np.testing.assert_array_equal(g.record.demanded_force, off.record.demanded_force)  # /heli/demanded_force for a plugin law


@njit
def _raises_at_tick_3(meas, ref, loops, params, state, outputs):
    if state[0] >= 3.0:
        raise ValueError("no solution")
    state[0] += 1.0
    outputs[0] = 20.0


@njit
def _nan_at_tick_2(meas, ref, loops, params, state, outputs):
    outputs[0] = math.nan if state[0] >= 2.0 else 20.0
    state[0] += 1.0


class _Counting(ControlLaw):
    def setup(self, config):
        return np.zeros(1), np.zeros(1), np.zeros(self.outputs_size)

    outputs_size = HEAD_SIZE


class Raises(_Counting):
    name, kernel = "raises", _raises_at_tick_3


class NaN(_Counting):
    name, kernel = "nan", _nan_at_tick_2


class Short(_Counting):
    name, kernel, outputs_size = "short", _nan_at_tick_2, 3


def _fly(law_cls):
    from heli_afsmc.engines.offline import fly_offline
    from heli_inverter_node.inverter import Inverter
    from heli_sim_node.simulator import Simulator
    from trajectory_node.reference import make_trajectory

    law = law_cls(ControllerConfig.from_file(), NOMINAL)
    return fly_offline(Simulator(SHORT, NOMINAL), law, Inverter(NOMINAL), make_trajectory("figure8"), 1.0)


def test_a_law_that_raises_is_refused_naming_it_and_the_tick():
    with pytest.raises(LawError, match=r"^controller raises: raised ValueError: no solution at tick 3 \(t = 0.006 s\)$"):
        _fly(Raises)
    law = Raises(ControllerConfig.from_file())  # the node's path: the same refusal from Python
    x, ref = VehicleState(*(np.zeros(3),) * 4), Reference(np.zeros(3), np.zeros(3), np.zeros(3))
    for k in range(3):
        law.checked_step(x, ref, Loops(), k)
    with pytest.raises(LawError, match=r"^controller raises: raised ValueError: no solution at tick 3$"):
        law.checked_step(x, ref, Loops(), 3)


def test_a_non_finite_u_is_refused_naming_the_law_and_the_tick():
    res = _fly(NaN)
    assert res.status.value == "inverter refused" and len(res.record.t_command) == 2
    assert res.refusal.startswith("controller nan: non-finite U [nan, ") and res.refusal.endswith(" at tick 2 (t = 0.004 s)")


def test_a_law_of_the_wrong_layout_is_refused_before_it_flies():
    with pytest.raises(LawError, match=rf"^controller short: outputs must be a contiguous float64 vector of >= {HEAD_SIZE} values, got \(3,\)"):
        _fly(Short)


def test_the_readme_example_is_the_package_the_tests_install():
    readme = (Path(__file__).parent.parent / "README.md").read_text()
    assert (EXAMPLE / "heli_pd_example" / "__init__.py").read_text() in readme
    assert 'pd = "heli_pd_example:PD"' in (EXAMPLE / "pyproject.toml").read_text()
