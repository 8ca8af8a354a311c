"""Test-wide setup: DDS stays on loopback, and this run has a domain of its own."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
os.environ.setdefault("MPLBACKEND", "Agg")

import itertools  # noqa: E402

import pytest  # noqa: E402

_DOMAINS = itertools.count(0)


@pytest.fixture
def domain_id() -> int:
    """A ROS domain of this test's own: the run's base domain plus a per-test offset (0..101)."""
    base = int(os.environ["ROS_DOMAIN_ID"])
    return (base + 1 + next(_DOMAINS)) % 100 + 1
