"""The real-time loop across the process boundary: tick jitter and missed deadlines.

Starts the simulator's process (``python -m bonnie_env.sim_server``: MuJoCo at 1 kHz) and runs
the controller (the shipped policy at 50 Hz, estimator and action layer at 500 Hz) in this
process, which imports no mujoco, for ``--seconds`` (60) of walking at 0.5 m/s in 20 s
episodes; prints each side's period jitter (|period - nominal|: p50, p99, max), busy time per
tick and missed deadlines: a physics step that ended after the next was due; a controller tick
that took longer than the simulator waits for its torques (0.7 ms), and the torques that came
back too late to the simulator.

    python benchmarks/realtime_loop.py                   # 60 s, normal scheduling
    python benchmarks/realtime_loop.py --seconds 5
    python benchmarks/realtime_loop.py --rt-priority 80  # both loops under SCHED_FIFO

The action layer is the one the shipped policy was trained with, which its ONNX file names
(``wbc.deploy.PolicyRunner`` takes it from there).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wbc.deploy.__main__ import forbidden_imports, run  # noqa: E402
from wbc.deploy.realtime import add_priority_argument  # noqa: E402
from wbc.deploy.timing import format_summary  # noqa: E402
from wbc.locomotion.onnx_policy import OnnxPolicy  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="loop time (s, default 60)")
    add_priority_argument(parser, "both loops")
    args = parser.parse_args()
    policy = ROOT / "models" / "policies" / "walk"
    trained_on = yaml.safe_load((policy / "config.yaml").read_text())["env"]["id"]
    layer = OnnxPolicy(policy / "policy.onnx").action_layer  # the export names it
    simulator = subprocess.Popen([sys.executable, "-m", "bonnie_env.sim_server", "--port", "0",
                                  "--rt-priority", str(args.rt_priority)],
                                 cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                                 stdout=subprocess.PIPE, text=True)
    try:
        port = int(simulator.stdout.readline().rsplit(":", 1)[1])  # type: ignore[union-attr]
        episodes = max(1, round(args.seconds / 20.0))
        out = run(policy / "policy.onnx", ROOT / "models" / "bonnie_description.json", port,
                  episodes=episodes, seconds=args.seconds / episodes,
                  rt_priority=args.rt_priority)  # the runner takes the file's layer
    finally:
        try:
            simulator.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            simulator.kill()
    sim = out["simulator"]
    load = os.getloadavg()[0]
    print(f"{args.seconds:.0f} s of the loop on {os.cpu_count()} cores, load average "
          f"{load:.1f} while it ran; the policy trained on {trained_on} (action layer {layer})")
    print(f"scheduling: controller {out['realtime']}; simulator {sim['realtime']}")
    print(format_summary("simulator 1 kHz", sim["period"]))
    print(format_summary("controller 500 Hz", out["controller"]))
    late = sim["late_torques"]
    print(f"torques back later than the simulator waits: {late} of {sim['samples']} samples "
          f"({100.0 * late / max(1, sim['samples']):.2f} %); samples the controller never saw: "
          f"{out['skipped_samples']}; falls {sim['falls']}, limp {sim['limp_events']}, "
          f"resyncs {sim['resyncs']}")
    print(f"controller process imported: {forbidden_imports() or 'no mujoco/gymnasium/torch'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
