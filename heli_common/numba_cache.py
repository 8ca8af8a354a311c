"""Where numba keeps the project's compiled kernels: a directory keyed by the project's sources.

numba's ``cache=True`` checks a cached function against its own source file's stamp only, so a
kernel that calls compiled functions of other files (the offline engine's ``fly_ticks`` calls the
plant, the controller, the inverter, the sensors, the EKF) would run its old machine code from the
cache after any of those files changes. Here the cache lives in
``<base>/numba-<hash16>``, ``hash16`` the first 16 hex digits of a SHA-256 over every ``.py`` file
of the project's packages (paths and contents; a few ms), so any change to any source starts a
fresh cache and unchanged sources share one. ``<base>`` is ``$NUMBA_CACHE_DIR`` if the user set
it, else ``$XDG_CACHE_HOME/heli-afsmc`` (``~/.cache/heli-afsmc``); the newest :data:`KEEP`
``numba-*`` directories there, and any used in the last :data:`GRACE_S`, are kept, older ones removed.

The hook: ``heli_common/__init__.py`` calls :func:`configure`, and every other top-level package's
``__init__`` imports ``heli_common`` first, so this runs before any project module decorates a
compiled function, in every process that imports the project (console scripts, pytest, Dask
workers, the benchmarks). It sets ``NUMBA_CACHE_DIR`` in the environment (read by numba on import,
inherited by child processes) and, if numba is already imported, ``numba.core.config.CACHE_DIR``
(read by a dispatcher's cache locator when the function is decorated). It imports only the
standard library: the CLI's parser stays free of numpy.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from collections.abc import Iterable
from pathlib import Path

PACKAGES = ("heli_common", "heli_sim_node", "trajectory_node", "heli_controller_node", "heli_inverter_node", "heli_estimator_node",
            "heli_bag_recorder", "heli_foxglove_bridge", "heli_afsmc")
"""The project's top-level packages, side by side under one directory (the checkout or site-packages)."""

KEEP = 8
"""How many ``numba-*`` cache directories (the newest) survive a prune: a few recent checkouts stay
warm (one holding every kernel takes 4.5 MB here)."""

GRACE_S = 3600.0
"""A directory a process started with in the last hour is never pruned: other checkouts' flights may be using it."""

BASE_ENV = "HELI_AFSMC_NUMBA_CACHE_BASE"
"""Carries the chosen base to child processes, whose inherited ``NUMBA_CACHE_DIR`` is already ours."""


def source_hash(roots: Iterable[Path]) -> str:
    """First 16 hex digits of a SHA-256 over the relative paths and bytes of every ``.py`` file under ``roots``."""
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(Path(root).rglob("*.py")):
            digest.update(f"{root.name}/{path.relative_to(root).as_posix()}\0".encode())
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return digest.hexdigest()[:16]


def cache_base() -> Path:
    """The directory that holds the ``numba-<hash16>`` directories (see the module's docstring)."""
    chosen = os.environ.get(BASE_ENV) or os.environ.get("NUMBA_CACHE_DIR")
    if chosen:
        return Path(chosen)
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "heli-afsmc"


def configure(roots: Iterable[Path] | None = None) -> Path:
    """Point numba's cache at ``<base>/numba-<hash of roots' sources>`` (default: the project's
    packages), prune older sibling directories, and return the directory."""
    if roots is None:
        here = Path(__file__).resolve().parent.parent
        roots = [here / name for name in PACKAGES if (here / name).is_dir()]
    base = cache_base()
    cache_dir = base / f"numba-{source_hash(roots)}"
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        os.utime(cache_dir)  # newest first in the prune below, and in every other process's
        _prune(base, keep=cache_dir)
    except OSError:
        pass  # numba itself reports an unwritable cache (and compiles without it)
    os.environ[BASE_ENV] = str(base)
    os.environ["NUMBA_CACHE_DIR"] = str(cache_dir)
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = str(cache_dir)
    return cache_dir


def _prune(base: Path, keep: Path) -> None:
    """Remove the ``numba-*`` directories of ``base`` beyond the :data:`KEEP` newest and unused for :data:`GRACE_S` (never ``keep``)."""
    siblings = sorted((p for p in base.glob("numba-*") if p.is_dir()), key=lambda p: p.stat().st_mtime, reverse=True)
    for old in siblings[KEEP:]:
        if old != keep and time.time() - old.stat().st_mtime > GRACE_S:
            shutil.rmtree(old, ignore_errors=True)
