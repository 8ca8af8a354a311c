"""ament_python entry point: metadata lives in pyproject.toml; this adds the ROS layout."""

from glob import glob

from setuptools import setup

PACKAGE = "heli_afsmc"

setup(
    name="heli-afsmc",
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("heli_common/config/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("heli_common/config/scenarios/*.yaml") + glob("heli_common/config/scenarios/*.csv")),
        (f"share/{PACKAGE}/config/sweeps", glob("heli_common/config/sweeps/*.yaml")),
    ],
)
