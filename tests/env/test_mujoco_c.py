"""The binding of MuJoCo's C step functions for the compiled loop, and the Python fallback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from bonnie_env import mujoco_c


@pytest.mark.skipif(not mujoco_c._LIBRARY, reason="no libmujoco.so beside the package")
def test_the_bound_library_is_the_packages_own() -> None:
    assert mujoco_c._binding_problem(mujoco_c._LIBRARY[0]) == ""
    assert mujoco_c.AVAILABLE == (mujoco_c.REASON == "")


@pytest.mark.skipif(not mujoco_c._LIBRARY, reason="no libmujoco.so beside the package")
def test_a_library_of_another_version_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(mujoco, "mj_versionString", lambda: "0.0.0")
    problem = mujoco_c._binding_problem(mujoco_c._LIBRARY[0])
    assert "0.0.0" in problem and mujoco.__version__ in problem


def test_the_python_loop_is_announced_once_with_its_reason() -> None:
    script = ("import warnings; warnings.simplefilter('always');"
              "from bonnie_env.env import BonnieEnv; BonnieEnv(); BonnieEnv()")
    root = Path(__file__).resolve().parents[2]
    run = subprocess.run([sys.executable, "-c", script], cwd=root, capture_output=True,
                         text=True, timeout=120, env={**os.environ, "WBC_DISABLE_NUMBA": "1"})
    assert run.returncode == 0, run.stderr[-2000:]
    lines = [line for line in run.stderr.splitlines() if "compiled control loop" in line]
    assert len(lines) == 1 and "numba is disabled" in lines[0], run.stderr
