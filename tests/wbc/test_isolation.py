"""wbc runs on the robot: no simulator or learning imports; errors that survive ``python -O``."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import wbc

REPO_ROOT = pathlib.Path(wbc.__file__).resolve().parent.parent
FORBIDDEN = ("mujoco", "gymnasium", "torch", "stable_baselines3", "bonnie_env")


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *args], cwd=REPO_ROOT, capture_output=True, text=True,
                          timeout=120, check=False)


def test_import_wbc_pulls_in_no_simulator_or_learning_package() -> None:
    code = (
        "import sys, wbc\n"
        f"bad = [m for m in {FORBIDDEN!r} if m in sys.modules]\n"
        "print('forbidden:', bad)\n"
        "print('numpy' in sys.modules)\n"
    )
    result = _run("-c", code)
    assert result.returncode == 0, result.stderr
    assert "forbidden: []" in result.stdout
    assert "True" in result.stdout  # the check does see modules that are imported


def test_every_wbc_module_and_backend_imports_clean() -> None:
    """Importing every submodule (all backends, kinematics) adds none of them either."""
    code = (
        "import importlib, pkgutil, sys, wbc\n"
        "names = [m.name for m in pkgutil.walk_packages(wbc.__path__, 'wbc.')]\n"
        "for name in names:\n"
        "    importlib.import_module(name)\n"
        "c = wbc.SingleRigidBodyWBC(wbc.WBCConfig())\n"
        f"bad = [m for m in {FORBIDDEN!r} if m in sys.modules]\n"
        "print(len(names), 'forbidden:', bad)\n"
    )
    result = _run("-c", code)
    assert result.returncode == 0, result.stderr
    count, rest = result.stdout.split(" ", 1)
    assert int(count) >= 15  # wbc.so3, wbc.solvers.daqp_, ...: the walk found the package
    assert rest.strip() == "forbidden: []"


def test_the_deploy_modules_import_clean() -> None:
    """The controller's side of the deploy link (the runner, the UDP client, the loop, the
    controller's command line) adds none of them either."""
    code = (
        "import importlib, pkgutil, sys, wbc.deploy\n"
        "names = [m.name for m in pkgutil.walk_packages(wbc.deploy.__path__, 'wbc.deploy.')]\n"
        "for name in names:\n"
        "    importlib.import_module(name)\n"
        f"bad = [m for m in {FORBIDDEN!r} if m in sys.modules]\n"
        "print(sorted(names), 'forbidden:', bad)\n"
    )
    result = _run("-c", code)
    assert result.returncode == 0, result.stderr
    for name in ("__main__", "control_loop", "protocol", "runner", "udp_robot"):
        assert f"'wbc.deploy.{name}'" in result.stdout
    assert result.stdout.strip().endswith("forbidden: []")


def test_errors_are_raised_not_asserted_under_python_O() -> None:  # noqa: N802
    code = (
        "import sys, numpy as np, wbc\n"
        "assert sys.flags.optimize == 1\n"
        "try:\n"
        "    assert False\n"
        "    print('asserts are off')\n"
        "except AssertionError:\n"
        "    print('asserts are on')\n"
        "checks = {\n"
        "    'state': lambda: wbc.RigidBodyState([np.nan, 0, 0.5], [0, 0, 0], np.eye(3),"
        " [0, 0, 0], [[0, -0.1, 0], [0, 0.1, 0]]),\n"
        "    'rotation': lambda: wbc.so3.log(np.diag([1.0, 1.0, -1.0])),\n"
        "    'config': lambda: wbc.WBCConfig(mass_kg=-1.0),\n"
        "    'contact': lambda: wbc.constraint_bounds((0.3, 1), 0, 1, -1, 1),\n"
        "}\n"
        "for name, check in checks.items():\n"
        "    try:\n"
        "        check()\n"
        "        print(name, 'not raised')\n"
        "    except wbc.InvalidInput as error:\n"
        "        print(name, 'raised', type(error).__name__)\n"
    )
    result = _run("-O", "-c", code)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "asserts are off"
    assert lines[1:] == [f"{name} raised InvalidInput"
                         for name in ("state", "rotation", "config", "contact")]


def test_the_action_layer_runs_a_tick_without_any_simulator() -> None:
    """wbc.locomotion (what the robot runs) builds its robot from plain data, ticks, and never
    imports mujoco, gymnasium, torch, SB3 or bonnie_env."""
    code = (
        "import sys, numpy as np\n"
        "from wbc.kinematics import LegGeometry\n"
        "from wbc.locomotion import (LocomotionController, RobotDescription, make_state,"
        " command_from_action)\n"
        "from wbc.locomotion.action import standing_action\n"
        "legs = (LegGeometry.bonnie_right(), LegGeometry.bonnie_left())\n"
        "robot = RobotDescription.from_dict(RobotDescription(legs, 0.09, 0.06, np.full(10, 33.5),"
        " np.zeros(10), 8.5, [0, 0, 0.08], [0.1, 0.1, 0.02], np.full((2, 5), 0.5),"
        " np.zeros((2, 5, 3)), np.full((2, 5, 3), 1e-3), 0.015).to_dict())\n"
        "controller = LocomotionController(robot)\n"
        "q = np.tile([0.0, 0.0, -0.5, 1.0, -0.5], 2)\n"
        "state = make_state(R_body_to_world=np.eye(3), gyro_body_radps=np.zeros(3), q_rad=q,"
        " qd_radps=np.zeros(10), p_base_world_m=[0, 0, 0.536], v_base_world_mps=np.zeros(3),"
        " p_com_world_m=[0, 0, 0.5], v_com_world_mps=np.zeros(3))\n"
        "command = command_from_action(standing_action(), np.zeros(3))\n"
        "torques = [controller.step(state, command, 0.002).copy() for _ in range(10)]\n"
        f"bad = [m for m in {FORBIDDEN!r} if m in sys.modules]\n"
        "print(bool(np.isfinite(torques).all()), float(np.abs(torques[-1]).max()) > 1.0,"
        " controller.last_solved, 'forbidden:', bad)\n"
    )
    result = _run("-c", code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "True True True forbidden: []"
