"""``python -m train deploy``: the shipped policy on the robot's side of a process boundary.

Starts two processes, as on a robot: the simulator (``python -m bonnie_env.sim_server``:
MuJoCo in real time at 1 kHz, the sensors' noise model, a UDP port) and the controller
(``python -m wbc.deploy``: the ONNX policy at 50 Hz, the estimator and the action layer at
500 Hz; numpy, numba and onnxruntime, never mujoco, gymnasium, torch or Stable-Baselines3).
This process only checks the policy file against its manifest, starts both and relays what
they print.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

from bonnie_env.robot import model_dir

#: The repository (or installation) root the two processes run from.
_ROOT = Path(__file__).resolve().parents[1]


def check_onnx(path: str | Path) -> Path:
    """``path``, checked against its folder's manifest where there is one (a shipped policy or
    a run folder: ``train.manifest``); ``FileNotFoundError`` if it is missing."""
    from train import manifest

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no ONNX policy at {path}")
    if (path.parent / manifest.MANIFEST).exists():
        manifest.check(path.parent, path)
    return path


def load_onnx(path: str | Path) -> Any:
    """The ONNX policy at ``path`` (:class:`wbc.locomotion.onnx_policy.OnnxPolicy`), checked
    against its folder's manifest where there is one (:func:`check_onnx`)."""
    from wbc.locomotion.onnx_policy import OnnxPolicy

    return OnnxPolicy(check_onnx(path))


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def start_simulator(randomize: bool = True, extra: tuple[str, ...] = ()) -> tuple[
        subprocess.Popen[str], int]:
    """The simulator's process and its UDP port; its output is relayed to ours."""
    command = [sys.executable, "-m", "bonnie_env.sim_server", "--port", "0", *extra]
    if randomize:
        command.append("--randomize")
    process = subprocess.Popen(command, cwd=_ROOT, env=_environment(), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, bufsize=1)
    assert process.stdout is not None
    first = process.stdout.readline()
    if "listening on" not in first:
        process.kill()
        raise RuntimeError(f"the simulator did not start: {first}{process.stdout.read()}")
    port = int(first.rsplit(":", 1)[1])
    print(first, end="", flush=True)

    def relay() -> None:
        for line in process.stdout:  # type: ignore[union-attr]
            print(line, end="", flush=True)

    threading.Thread(target=relay, daemon=True).start()
    return process, port


def trained_action_layer(path: Path) -> str | None:
    """The action layer (:data:`wbc.locomotion.ACTION_LAYERS`) that the policy at ``path`` (a
    shipped policy or run folder with its ``config.yaml``, or a file in one, such as its
    ``best/best_model.zip`` or a checkpoint) was trained with:
    the one its env id registers (:func:`bonnie_env.registered_action_layer`: v1 for the v1 ids,
    v2 for the v2 ids, v3 for the v3 ids, v4 for the v4 to v6, v8 and v9 ids, v5 for the v7 ids);
    None without a config to
    tell (an ONNX file exported elsewhere) or for an env without a layer."""
    from train import run_folder

    # A file's folder: for a best model or a checkpoint, the run folder above it.
    config_file = (path if path.is_dir() else run_folder.manifest_folder(path)) / "config.yaml"
    if not config_file.is_file():
        return None
    from bonnie_env import registered_action_layer
    from train.config import load_config

    return registered_action_layer(load_config(config_file).env.id)


def choose_action_layer(onnx: Path, action_layer: str) -> str | None:
    """The action layer to run: ``action_layer`` as asked (a name of
    :data:`wbc.locomotion.ACTION_LAYERS`), or for ``"auto"`` the one the policy's config says
    (:func:`trained_action_layer`); None where there is no config, which leaves it to the
    controller: the layer the ONNX file names, else v2 (a note on stderr says so)."""
    from wbc.locomotion import ACTION_LAYERS

    if action_layer != "auto" and action_layer not in ACTION_LAYERS:
        raise ValueError(f"action_layer: expected auto or one of {sorted(ACTION_LAYERS)}, got "
                         f"{action_layer!r}")
    if action_layer != "auto":
        return action_layer
    trained = trained_action_layer(onnx)
    if trained is None:
        print(f"deploy: no config.yaml beside {onnx} naming a WBC env: the controller runs the "
              f"action layer the ONNX file names, else v2's (--action-layer v1|...|v5 says it)",
              file=sys.stderr)
    return trained


def deploy(onnx_path: str | Path, episodes: int = 1, seconds: float = 20.0,
           command: tuple[float, float, float] = (0.5, 0.0, 0.0), seed: int = 0,
           randomize: bool = True, timeout_ms: float | None = None,
           action_layer: str = "auto", *, lockstep: bool = False,
           rt_priority: int = 0) -> dict[str, Any]:
    """Run ``episodes`` seeded episodes through the process boundary in real time (with
    ``lockstep``, the simulator waits for each sample's torques: ``bonnie_env.sim_server``);
    returns the controller's figures (:func:`wbc.deploy.__main__.run`, with
    ``forbidden_imports``). ``action_layer`` is :func:`choose_action_layer`'s; ``rt_priority``
    > 0 runs both processes' loops under ``SCHED_FIFO`` (:mod:`wbc.deploy.realtime`).
    ``timeout_ms`` is the controller's sensor timeout (default 20 ms; 2 s in lockstep, where a
    starved simulator slows the loop down instead of starving it)."""
    from wbc.deploy.realtime import check_priority

    if timeout_ms is None:
        timeout_ms = 2000.0 if lockstep else 20.0
    onnx = check_onnx(onnx_path)
    layer = choose_action_layer(onnx, action_layer)
    priority = ("--rt-priority", str(check_priority(rt_priority)))
    simulator, port = start_simulator(randomize, priority + (("--lockstep",) if lockstep
                                                             else ()))
    try:
        with tempfile.TemporaryDirectory() as folder:
            figures = Path(folder) / "deploy.json"
            controller = [sys.executable, "-m", "wbc.deploy", "--onnx", str(onnx.resolve()),
                          "--description", str(model_dir() / "bonnie_description.json"),
                          "--port", str(port), "--episodes", str(episodes),
                          "--seconds", str(seconds), "--seed", str(seed),
                          "--timeout-ms", str(timeout_ms), "--json", str(figures),
                          "--command", *(str(float(c)) for c in command),
                          *(("--action-layer", layer) if layer else ()), *priority]
            result = subprocess.run(controller, cwd=_ROOT, env=_environment(), check=False)
            if not figures.exists():
                raise RuntimeError(f"the controller's process failed (exit {result.returncode})")
            out = json.loads(figures.read_text())
    finally:
        try:
            simulator.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            simulator.kill()
            simulator.wait()
    return out
