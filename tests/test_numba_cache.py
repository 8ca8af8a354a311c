"""numba's on-disk cache follows the project's sources: a change to a callee's file is never served stale."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from heli_common import numba_cache

ROOT = Path(__file__).resolve().parent.parent

CALLEE = "from numba import njit\n\n\n@njit\ndef g():\n    return {value}\n"
CALLER = "from numba import njit\n\nimport a\n\n\n@njit(cache=True)\ndef f():\n    return a.g()\n"


def _env(**extra: str) -> dict[str, str]:
    """This environment without the cache settings the test process itself made, plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", numba_cache.BASE_ENV)}
    env["PYTHONPATH"] = str(ROOT)
    return env | extra


def _fly_f(folder: Path, hook: str, env: dict[str, str]) -> float:
    """``b.f()`` of ``folder`` in a fresh interpreter, after ``hook``."""
    code = f"import sys; sys.path.insert(0, {str(folder)!r})\n{hook}\nimport b; print(b.f())"
    return float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout)


def _edit_callee_between_two_runs(folder: Path, hook: str, env: dict[str, str]) -> tuple[float, float]:
    folder.mkdir()
    (folder / "a.py").write_text(CALLEE.format(value=1.0))
    (folder / "b.py").write_text(CALLER)
    first = _fly_f(folder, hook, env)
    (folder / "a.py").write_text(CALLEE.format(value=2.0))  # b.py, the cached caller's file, unchanged
    return first, _fly_f(folder, hook, env)


def test_a_cached_caller_is_stale_after_its_callees_file_changes_unless_the_cache_follows_the_sources(tmp_path):
    # numba alone: the caller's cache is keyed on b.py's stamp, so the edited a.g is not flown.
    # (If a numba release keys on callees too, this control says so.)
    assert _edit_callee_between_two_runs(tmp_path / "plain", "", _env()) == (1.0, 1.0)
    # The project's mechanism over the same two files: the edit moves the cache to a new directory.
    hook = f"from heli_common.numba_cache import configure; configure([__import__('pathlib').Path({str(tmp_path / 'hashed')!r})])"
    env = _env(NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    assert _edit_callee_between_two_runs(tmp_path / "hashed", hook, env) == (1.0, 2.0)
    project = f"numba-{numba_cache.source_hash([ROOT / name for name in numba_cache.PACKAGES])}"  # importing heli_common made it
    others = {p.name for p in (tmp_path / "cache").glob("numba-*")} - {project}
    assert len(others) == 2  # one per version of a.py


# Compiles a project kernel that calls another file's kernels (signals -> rotations), reports where
# its cache is and whether it was loaded from there; with --child, also from a child that inherits
# this process's environment, as Dask's workers and the engine's node processes do.
PROBE = """
import json, subprocess, sys
import numpy as np
import numba
import heli_common.signals as s
s._yaw_as_sent(np.zeros(1), np.zeros(1))
st = s._yaw_as_sent.stats
out = {"config": numba.core.config.CACHE_DIR, "path": s._yaw_as_sent._cache._cache_path, "hits": len(st.cache_hits), "misses": len(st.cache_misses)}
if "--child" in sys.argv:
    out["child"] = json.loads(subprocess.run([sys.executable, "-c", sys.argv[1]], capture_output=True, text=True, check=True).stdout)
print(json.dumps(out))
"""


def _probe(env: dict[str, str], *args: str) -> dict:
    run = subprocess.run([sys.executable, "-c", PROBE, PROBE, *args], env=env, capture_output=True, text=True, check=True)
    return json.loads(run.stdout)


def test_project_kernels_are_cached_under_the_sources_hash_and_shared_by_processes(tmp_path):
    roots = [ROOT / name for name in numba_cache.PACKAGES]
    expected = tmp_path / f"numba-{numba_cache.source_hash(roots)}"
    env = _env(NUMBA_CACHE_DIR=str(tmp_path))

    first = _probe(env)
    assert first["config"] == str(expected)
    assert Path(first["path"]).is_relative_to(expected)
    assert first["misses"] == 1 and first["hits"] == 0  # a fresh directory: compiled, then saved
    index = sorted(p.relative_to(expected) for p in expected.rglob("*.nbi"))
    assert any(p.name.startswith("signals._yaw_as_sent") for p in index), index

    second = _probe(env, "--child")
    for run in (second, second["child"]):  # a fresh process, and one that inherits second's environment
        assert run["config"] == str(expected) and run["path"] == first["path"]
        assert run["hits"] == 1 and run["misses"] == 0  # loaded from the first run's cache: no compile
    assert sorted(p.relative_to(expected) for p in expected.rglob("*.nbi")) == index
    assert [p.name for p in tmp_path.iterdir()] == [expected.name]


def test_prune_keeps_the_newest_directories_the_recent_ones_and_the_current_one(tmp_path):
    now, keep = time.time(), numba_cache.KEEP
    ages = [0.0] * keep + [numba_cache.GRACE_S / 2] + [1e9] * 3  # the newest KEEP, one recent beyond them, three long unused
    dirs = [tmp_path / f"numba-{i:016x}" for i in range(len(ages))]
    for d, age in zip(dirs, ages, strict=True):
        d.mkdir()
        os.utime(d, (now - age, now - age))
    numba_cache._prune(tmp_path, keep=dirs[-1])  # the current one, whatever its age
    assert sorted(tmp_path.iterdir()) == dirs[:keep + 1] + [dirs[-1]]
