"""The solver benchmark prints its table and nothing else: no qpsolvers warnings, no HiGHS
banner. The benchmark's own timings are not checked here."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from qpsolvers.warnings import SparseConversionWarning

import wbc

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.skipif("highs" not in wbc.available_solvers, reason="highspy not installed")
def test_highs_gets_no_warm_start_and_so_no_warning() -> None:
    state = wbc.RigidBodyState(
        p_com_world_m=[0, 0, 0.55], v_com_world_mps=[0, 0, 0], R_body_to_world=np.eye(3),
        omega_world_radps=[0, 0, 0], p_foot_world_m=[[0, -0.09, 0], [0, 0.09, 0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", category=SparseConversionWarning)
        controller = wbc.SingleRigidBodyWBC(wbc.WBCConfig(solver="highs"))
        # The second solve is the first with a previous solution; a warning raised as an
        # error here would make it fall back.
        statuses = [controller.solve(state, wbc.Reference(p_com_world_m=[0, 0, 0.55]),
                                     (True, True)).status for _ in range(3)]
    assert statuses == [wbc.WBCStatus.SOLVED] * 3


def test_solver_benchmark_prints_only_its_table() -> None:
    result = subprocess.run(
        [sys.executable, "benchmarks/wbc_solvers.py", "--ticks", "20"], cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True, text=True,
        timeout=600)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    assert lines[0].startswith("floor: numpy.linalg.solve 8x8 median")
    assert lines[1].split()[:3] == ["backend", "solve", "us"] and set(lines[2]) == {"-"}
    rows = [line.split()[0] for line in lines[3:]]
    names = [s for s in ("native", "daqp", "daqp-python", "quadprog", "proxqp", "osqp",
                         "qpsolvers:daqp", "qpsolvers:osqp", "piqp", "clarabel", "highs")
             if s.removesuffix("-python") in wbc.available_solvers]
    assert rows == [*names, "native", "daqp"]  # the last rows are the compiled kernels
