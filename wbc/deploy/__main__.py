"""The controller's process: ``python -m wbc.deploy --onnx POLICY --port PORT``.

Runs an ONNX policy with :class:`wbc.deploy.PolicyRunner` against the simulator's process
(``python -m bonnie_env.sim_server``) through :class:`wbc.deploy.udp_robot.UdpRobot`, for
seeded episodes, and prints each episode, the loop's timing on both sides and which modules it
imported: none of mujoco, gymnasium, torch or Stable-Baselines3 (``python -m train deploy``
starts both processes).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wbc.deploy.control_loop import SENSOR_TIMEOUT_S, EpisodeResult, run_episode
from wbc.deploy.realtime import add_priority_argument, check_priority, enter_realtime
from wbc.deploy.runner import PolicyRunner
from wbc.deploy.timing import PeriodRecorder, format_summary
from wbc.deploy.udp_robot import UdpRobot
from wbc.locomotion import ACTION_LAYERS, RobotDescription

#: What the controller's process must never import.
FORBIDDEN = ("mujoco", "gymnasium", "torch", "stable_baselines3", "bonnie_env")


def forbidden_imports() -> list[str]:
    """The :data:`FORBIDDEN` modules this process has imported."""
    return [name for name in FORBIDDEN if name in sys.modules]


def run(onnx: str | Path, description: str | Path, port: int, *, episodes: int = 1,
        seconds: float = 20.0, command: tuple[float, float, float] = (0.5, 0.0, 0.0),
        seed: int = 0, timeout_s: float = SENSOR_TIMEOUT_S,
        stop_simulator: bool = True, action_layer: str | None = None,
        rt_priority: int = 0) -> dict[str, Any]:
    """Run the episodes; returns each episode's :class:`EpisodeResult` (as dicts), the
    controller's tick timing, the scheduling it obtained and the simulator's figures.
    ``action_layer`` names the action layer the policy was trained with
    (:data:`wbc.locomotion.ACTION_LAYERS`: ``"v1"`` for a policy of the v1 environments, whose
    ground features are off); None takes the one the ONNX file names, else v2 with a warning
    (:class:`wbc.deploy.PolicyRunner`); ``rt_priority`` > 0 runs the loop under
    ``SCHED_FIFO`` at that priority (:func:`wbc.deploy.realtime.enter_realtime`)."""
    from wbc.locomotion.onnx_policy import OnnxPolicy

    with open(description) as file:
        robot_description = RobotDescription.from_dict(json.load(file))
    policy = OnnxPolicy(onnx)
    if action_layer is None and policy.action_layer is None:
        print(f"controller: {onnx} names no action layer (an export before session 13): "
              f"running v2's; pass --action-layer {', '.join(sorted(ACTION_LAYERS))} to say "
              f"which", flush=True)
    runner = PolicyRunner(robot_description, policy, action_layer=action_layer)
    print(f"controller: action layer {runner.action_layer.name}", flush=True)
    check_priority(rt_priority)
    runner.warm_up()
    # After the warm-up (compiling runs at normal priority), before the loop.
    realtime = enter_realtime(rt_priority)
    print(f"controller: {realtime}", flush=True)
    robot = UdpRobot(port)
    robot.start()
    recorder = PeriodRecorder(runner.control_dt)
    results: list[EpisodeResult] = []
    try:
        for episode in range(episodes):
            p_base = robot.start_episode(seed + episode, np.asarray(command, dtype=float))
            begin_episode(runner, p_base, command)
            recorder.restart()
            result = run_episode(robot, runner, seconds, timeout_s=timeout_s,
                                 recorder=recorder)
            results.append(result)
            print(f"episode {episode} (seed {seed + episode}): {result.seconds:.2f} s, "
                  f"fell={result.fell}{', ' + result.message if result.damped else ''}",
                  flush=True)
            if result.damped and episode + 1 < episodes:
                print("controller: the next episode starts from a reset", flush=True)
        simulator = robot.close_session() if stop_simulator else {}
    finally:
        robot.stop()
    return {"episodes": [vars(r) | {"damped": r.damped} for r in results],
            "controller": recorder.summary(), "skipped_samples": robot.skipped,
            "realtime": realtime, "simulator": simulator}


def begin_episode(runner: PolicyRunner, p_base_world_m: np.ndarray,
                  command: Sequence[float]) -> None:
    """Reset ``runner`` standing at ``p_base_world_m`` (m, world) and ask for ``command``
    (vx, vy, wz), approached at the rate limit as every command of training was. In force
    from the first tick, a step from standing to 0.5 m/s felled 2 of 20 lockstep episodes at
    about 1.4 s that the same policy walks in one process with the ramp."""
    runner.reset(p_base_world_m)
    runner.set_velocity_command(command, ramp=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m wbc.deploy", description=__doc__.split(
        "\n\n")[0])
    parser.add_argument("--onnx", required=True, help="an exported policy.onnx")
    parser.add_argument("--description", required=True,
                        help="the robot description (models/bonnie_description.json)")
    parser.add_argument("--port", type=int, required=True, help="the simulator's UDP port")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=20.0, help="episode length (s)")
    parser.add_argument("--command", type=float, nargs=3, default=(0.5, 0.0, 0.0),
                        metavar=("VX", "VY", "WZ"), help="velocity command (m/s, m/s, rad/s)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument("--timeout-ms", type=float, default=1e3 * SENSOR_TIMEOUT_S,
                        help="damping after this long without a sample (default 20)")
    parser.add_argument("--json", help="write the figures to this file")
    parser.add_argument("--action-layer", choices=sorted(ACTION_LAYERS),
                        help="the action layer the policy was trained with (default: the one "
                             "the ONNX file names, else v2; v1: no touch-down detection, fixed "
                             "ground); one the file contradicts is refused")
    add_priority_argument(parser)
    args = parser.parse_args(argv)
    out = run(args.onnx, args.description, args.port, episodes=args.episodes,
              seconds=args.seconds, command=tuple(args.command), seed=args.seed,
              timeout_s=args.timeout_ms / 1e3, action_layer=args.action_layer,
              rt_priority=args.rt_priority)
    falls = sum(e["fell"] for e in out["episodes"])
    print(f"controller: {len(out['episodes'])} episodes, {falls} falls; "
          f"{out['skipped_samples']} samples skipped", flush=True)
    print(format_summary("controller 500 Hz", out["controller"]))
    sim = out["simulator"]
    if sim:
        print(format_summary("simulator 1 kHz", sim["period"]))
        print(f"simulator: {sim['samples']} samples, {sim['late_torques']} late torques, "
              f"{sim['limp_events']} limp events, {sim['resyncs']} resyncs")
    out["forbidden_imports"] = forbidden_imports()
    print(f"controller process imported mujoco, gymnasium, torch, SB3 or bonnie_env: "
          f"{out['forbidden_imports'] or 'none'}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0 if all(not e["damped"] for e in out["episodes"]) else 1


if __name__ == "__main__":
    sys.exit(main())
