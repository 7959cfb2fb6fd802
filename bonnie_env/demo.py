"""The main job: run Bonnie in MuJoCo and print what it does.

``python -m bonnie_env.demo`` runs the scripted controller on ``BonnieStand-v1`` (standing, a
3 N s push, stepping in place, walking at 0.2 m/s), then, when a walking policy is shipped
(``models/policies/walk/policy.onnx``), that policy through onnxruntime on the environment its
``config.yaml`` says it was trained on (``BonnieWalk-v1`` without one): walking forward, then
turning, with a 2 N s push in each part, on flat ground. Each part prints how long the
robot stayed up and how far it went, in SI units. ``--video runs/bonnie.mp4`` records it
offscreen (EGL, chosen by itself without a display), ``--picture docs/bonnie.png`` saves the
README's picture (half-way through stepping in place); ``--viewer`` opens the MuJoCo viewer.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.robot import model_dir
from bonnie_env.scripted import ScriptedController
from bonnie_env.versions import make_quietly, trained_on

#: Where a push comes from, by the direction of its impulse (world frame, the robot faces +x).
_PUSH_SIDES = {(1, 0): "from behind", (-1, 0): "from the front", (0, 1): "from the right",
               (0, -1): "from the left"}


@dataclass(frozen=True)
class Push:
    """A horizontal push ``impulse_ns`` (N s, world frame) at ``at_s`` (s) into a part, or
    half-way through a part shorter than ``2 at_s``."""

    at_s: float
    impulse_ns: tuple[float, float]

    def time_s(self, part_s: float) -> float:
        return min(self.at_s, 0.5 * part_s)

    def describe(self, part_s: float) -> str:
        size = math.hypot(*self.impulse_ns)
        unit = (round(self.impulse_ns[0] / size), round(self.impulse_ns[1] / size))
        side = _PUSH_SIDES.get(unit, f"towards {self.impulse_ns} (x, y)")
        return f"push {size:.1f} N s {side} at {self.time_s(part_s):.1f} s"


@dataclass(frozen=True)
class Part:
    """One part of the demo: a policy, a held command ``[vx, vy, wz]`` (m/s, m/s, rad/s,
    heading frame; ``None`` keeps the env's) and an optional push."""

    name: str
    command: tuple[float, float, float] | None = None
    push: Push | None = None


SCRIPTED_PARTS = (Part("stand"), Part("pushed", push=Push(0.5, (0.0, 3.0))), Part("step"),
                  Part("walk", command=(0.2, 0.0, 0.0)))
POLICY_PARTS = (Part("forward", command=(0.5, 0.0, 0.0), push=Push(2.5, (0.0, -2.0))),
                Part("turn", command=(0.3, 0.0, 0.5), push=Push(2.5, (-2.0, 0.0))))


def describe_command(command: tuple[float, float, float]) -> str:
    vx, vy, wz = command
    return f"command forward {vx:.2f} m/s, lateral {vy:.2f} m/s, yaw {wz:.2f} rad/s"


def kernels_cached() -> bool | None:
    """Whether numba's on-disk cache already holds the compiled control loop.

    ``None`` when the loop is not compiled (no numba, ``WBC_DISABLE_NUMBA=1``) or numba's cache
    layout is not the one this reads (``Dispatcher._cache``, not public API).
    """
    from bonnie_env import loop

    try:
        return Path(loop.control_loop._cache._cache_file._index_path).exists()
    except AttributeError:
        return None


class Recorder:
    """Steps an env with a policy, keeps video frames, and measures a part of the demo."""

    def __init__(self, env: gym.Env, record: bool, picture_part: str | None = None) -> None:
        self.env, self.record, self.frames = env, record, []
        self.picture_part = picture_part
        self.picture: NDArray[np.uint8] | None = None
        self.raw = env.unwrapped
        self.time_s = 0.0  # since reset
        self.info: dict = {}
        self._first_step = True

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float32], bool, dict]:
        if self._first_step and kernels_cached() is False:
            print("compiling the control kernels (first run only, about 20 s)...", end="",
                  flush=True)
            start = time.perf_counter()
            result = self.env.step(action)
            print(f" done in {time.perf_counter() - start:.0f} s", flush=True)
        else:
            result = self.env.step(action)
        self._first_step = False
        observation, _, terminated, truncated, info = result
        self.time_s, self.info = info["time_s"], info
        if self.record and round(info["time_s"] / self.raw.dt) % 2 == 0:
            self.frames.append(self.env.render())
        return observation, terminated or truncated, info

    def run_part(self, part: Part, policy: object, observation: NDArray[np.float32],
                 seconds: float) -> tuple[NDArray[np.float32], bool, str]:
        """Run ``part`` for ``seconds``; returns the observation, whether the episode ended,
        and the line that says what happened."""
        raw = self.raw
        if part.command is not None:
            raw.set_command(part.command)
        start_s = self.time_s
        steps = round(seconds / raw.dt)
        cycle = max(1, round(0.5 / raw.dt))  # sample the CoM once per gait cycle: no sway
        start_xy = raw.robot.com_position()[:2].copy()
        path_m, last_xy = 0.0, start_xy.copy()
        turned_rad, last_yaw = 0.0, _yaw(raw.robot.base_rotation())
        ended, errors = False, []
        for k in range(steps):
            if part.push is not None and k == round(part.push.time_s(seconds) / raw.dt):
                raw.apply_impulse(np.array([*part.push.impulse_ns, 0.0]))
            action = policy.predict(observation)[0]
            observation, ended, info = self.step(action)
            yaw = _yaw(raw.robot.base_rotation())  # summed per step: turns past 180 deg count
            turned_rad, last_yaw = turned_rad + _wrap(yaw - last_yaw), yaw
            if part.name == self.picture_part and k == steps // 2:
                self.picture = self.env.render()
            if part.command is not None:
                errors.append(abs(info["command"][0] - info["velocity_heading"][0]))
            if (k + 1) % cycle == 0 or ended:
                xy = raw.robot.com_position()[:2].copy()
                path_m, last_xy = path_m + float(np.linalg.norm(xy - last_xy)), xy
            if ended:
                break
        up_s = self.time_s - start_s
        moved = raw.robot.com_position()[:2] - start_xy
        turned = math.degrees(turned_rad)
        words = [f"{part.name:8s}"]
        if part.command is not None:
            words.append(describe_command(part.command) + ";")
        if part.push is not None:
            words.append(part.push.describe(seconds) + ";")
        status = f"fell after {up_s:.1f} s" if self.info.get("fall") else f"{up_s:.1f} s up"
        if part.command is not None:
            words.append(f"{status}, walked {path_m:.2f} m ({path_m / max(up_s, 1e-9):.2f} m/s, "
                         f"mean forward speed error {np.mean(errors):.2f} m/s), turned "
                         f"{turned:+.0f} deg")
        else:
            words.append(f"{status}, CoM moved {np.linalg.norm(moved):.2f} m")
        return observation, ended, " ".join(words)


def _yaw(rotation: NDArray[np.float64]) -> float:
    return math.atan2(rotation[1, 0], rotation[0, 0])


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def run(video: str | None, viewer: bool, seconds_per_part: float,
        picture: str | None = None) -> None:
    """The scripted parts on BonnieStand-v1, then the shipped policy on the env it was
    trained on (:func:`run_policy`)."""
    render_mode = "human" if viewer else "rgb_array" if video or picture else None
    size = {"width": 480, "height": 360} if picture else {}
    frames: list[NDArray[np.uint8]] = []
    total = len(SCRIPTED_PARTS) * seconds_per_part
    print(f"scripted controller on BonnieStand-v1 (no randomization), {seconds_per_part:.0f} s "
          f"per part:")
    # v1 on purpose (simulator state, no randomization: the controller alone)
    env = make_quietly("BonnieStand-v1", render_mode=render_mode,
                       max_episode_steps=round(total * 50) + 10, **size)
    recorder = Recorder(env, bool(video), "step" if picture else None)
    observation, _ = env.reset(seed=0)
    for part in SCRIPTED_PARTS:
        behaviour = "stand" if part.name == "pushed" else part.name
        observation, ended, line = recorder.run_part(
            part, ScriptedController(behaviour), observation, seconds_per_part)
        print("  " + line)
        if ended:
            break
    print(f"  WBC ({env.unwrapped.controller.config.solver} solver): residual |A u - b_d| "
          f"{recorder.info['wbc_residual_n']:.2f} N on the last tick, "
          f"{recorder.info['wbc_fallbacks']} fallbacks")
    env.close()
    frames += recorder.frames
    policy_file = model_dir() / "policies" / "walk" / "policy.onnx"
    if policy_file.exists():
        try:
            frames += run_policy(policy_file, render_mode, seconds_per_part, bool(video), size)
        except ImportError as missing:  # onnxruntime: the deploy extra (train includes it)
            print(f"shipped policy skipped: {missing}")
    else:
        print(f"no shipped walking policy at {policy_file}: scripted controller only")
    if picture and recorder.picture is not None:
        import imageio

        Path(picture).parent.mkdir(parents=True, exist_ok=True)
        imageio.imwrite(picture, recorder.picture)
        print(f"picture: {picture} (half-way through stepping in place)")
    if video:
        import imageio

        Path(video).parent.mkdir(parents=True, exist_ok=True)
        imageio.mimsave(video, frames, fps=25)
        print(f"video: {video} ({len(frames)} frames, {len(frames) / 25:.0f} s)")


def run_policy(path: Path, render_mode: str | None, seconds_per_part: float, record: bool,
               size: dict[str, int] | None = None) -> list[NDArray[np.uint8]]:
    """The shipped policy on the env it was trained on (:func:`trained_on`), flat ground: its
    friction, mass, motor and sensor randomization, with the two announced pushes of
    :data:`POLICY_PARTS` instead of random ones."""
    from wbc.locomotion.onnx_policy import OnnxPolicy

    policy = OnnxPolicy(str(path))
    env_id = trained_on(path.parent)
    print(f"shipped policy ({path.parent.name}) on {env_id} (flat ground; randomized "
          f"friction, mass, motors, sensor noise):")
    # the policy's own env, however old
    env = make_quietly(env_id, render_mode=render_mode, push_interval_s=None,
                       max_episode_steps=round(len(POLICY_PARTS) * seconds_per_part * 50) + 10,
                       terrain="flat", **(size or {}))
    recorder = Recorder(env, record)
    observation, _ = env.reset(seed=0)
    for part in POLICY_PARTS:
        observation, ended, line = recorder.run_part(part, policy, observation,
                                                     seconds_per_part)
        print("  " + line)
        if ended:
            break
    env.close()
    return recorder.frames


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m bonnie_env.demo",
        description="Run Bonnie in MuJoCo: the scripted controller (stand, a push, stepping, "
                    "walking), then the shipped walking policy; print what happened.")
    parser.add_argument("--video", help="write an mp4 here, e.g. runs/bonnie.mp4 (offscreen)")
    parser.add_argument("--picture", help="save one 480x360 frame here (docs/bonnie.png)")
    parser.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer")
    parser.add_argument("--seconds", type=float, default=5.0,
                        help="seconds per part (default 5)")
    args = parser.parse_args()
    run(args.video, args.viewer, args.seconds, args.picture)


if __name__ == "__main__":
    main()
