"""benchmarks/trunk_heading.py: the base-frame velocity against MuJoCo's own rotation, and a
real run of the shipped policy."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from script_loading import LoadScript

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -100.0, 179.0])
def test_the_base_frame_velocity_is_the_world_velocity_rotated_back(yaw_deg: float,
                                                                   load_script: LoadScript) -> None:
    """Oracle: MuJoCo's quaternion-to-matrix of the same yaw, its transpose applied to the
    world velocity."""
    rng = np.random.default_rng(int(yaw_deg) + 200)
    qpos = np.zeros(7)
    mujoco.mju_axisAngle2Quat(qpos[3:7], np.array([0.0, 0.0, 1.0]), math.radians(yaw_deg))
    qvel = np.array([*rng.uniform(-1, 1, 2), 0.3, 0.0, 0.0, 0.0])
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, qpos[3:7])
    expected = matrix.reshape(3, 3).T @ qvel[0:3]
    forward, lateral = load_script("benchmarks/trunk_heading.py").base_frame_velocity(qpos, qvel)
    np.testing.assert_allclose([forward, lateral], expected[0:2], atol=1e-12)


def test_the_benchmark_runs_the_shipped_policy_and_finds_it_walking() -> None:
    pytest.importorskip("onnxruntime")
    run = subprocess.run([sys.executable, "benchmarks/trunk_heading.py", "--episodes", "1",
                          "--seconds", "4"], cwd=REPO, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    line = run.stdout.strip().splitlines()[-1]
    forward = float(line.split("velocity forward ")[1].split()[0])
    assert "0 fell" in line and 0.3 < forward < 0.7, line  # commanded 0.5 m/s
