"""The swing foot's yaw, v2 against v3: what ``LocomotionGains.swing_yaw_world`` changes.

Scripted stepping in place on ``BonnieStand-v2`` and ``BonnieStand-v3`` (seed 0, no
randomization), recorded at every 2 ms control tick (the env's Python tick loop, which runs the
same compiled action layer): the right leg's hip-yaw torque, the trunk's yaw rate, and the right
foot's world yaw off the heading, with its swings shaded.

    python scripts/swing_yaw_figure.py [--out docs/swing_yaw.png] [--seconds 2]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(REPO))


def record(env_id: str, seconds: float, warmup_s: float = 2.0) -> dict[str, np.ndarray]:
    """Per control tick after ``warmup_s``: time (s), the right hip-yaw torque (N m), the
    trunk's yaw rate (rad/s), the right foot's yaw off the heading (rad) and its schedule."""
    import mujoco

    import bonnie_env
    from bonnie_env.scripted import ScriptedController
    from bonnie_env.versions import make_quietly

    env = make_quietly(env_id, compiled_loop=False)
    raw = env.unwrapped
    foot = mujoco.mj_name2id(raw.model, mujoco.mjtObj.mjOBJ_BODY, "right_foot")
    controller = ScriptedController("step", bonnie_env.registered_action_layer(env_id))
    observation, _ = env.reset(seed=0)
    rows = []
    step_controller = raw.controller.step

    def step_and_record(state, command, dt_s):  # one control tick, then a row of it
        torque = step_controller(state, command, dt_s)
        d = raw.data
        R = d.xmat[foot].reshape(3, 3)
        error = math.atan2(R[1, 0], R[0, 0]) - raw.heading_rad
        rows.append((d.time, torque[0], d.qvel[5], math.atan2(math.sin(error), math.cos(error)),
                     float(raw.controller.contact[0])))
        return torque

    raw.controller.step = step_and_record
    for _ in range(round(50 * (warmup_s + seconds))):
        observation, _, terminated, _, _ = env.step(controller.predict(observation)[0])
        if terminated:
            raise RuntimeError(f"{env_id}: the scripted stepping fell")
    env.close()
    data = np.array(rows)
    keep = data[:, 0] >= warmup_s
    names = ("time_s", "hip_yaw_torque_nm", "yaw_rate_radps", "foot_yaw_error_rad", "stance")
    return {name: data[keep, i] for i, name in enumerate(names)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/swing_yaw.png")
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {name: record(f"BonnieStand-{name}", args.seconds) for name in ("v2", "v3")}
    rows = (("hip_yaw_torque_nm", "right hip-yaw torque (N m)"),
            ("yaw_rate_radps", "trunk yaw rate (rad/s)"),
            ("foot_yaw_error_rad", "right foot yaw off heading (rad)"))
    figure, axes = plt.subplots(len(rows), 2, figsize=(11, 7), sharex="col", sharey="row")
    for column, (name, run) in enumerate(runs.items()):
        t = run["time_s"] - run["time_s"][0]
        swing = run["stance"] == 0.0
        for row, (key, label) in enumerate(rows):
            ax = axes[row, column]
            ax.fill_between(t, 0, 1, where=swing, transform=ax.get_xaxis_transform(),
                            color="0.9", step="mid", label="right foot swings")
            ax.plot(t, run[key], lw=1.2)
            ax.axhline(0.0, color="0.5", lw=0.5)
            if column == 0:
                ax.set_ylabel(label)
        axes[0, column].set_title(f"{name}: swing hip yaw "
                                  + ("held at zero (trunk)" if name == "v2" else
                                     "holds the heading (world)"))
        axes[-1, column].set_xlabel("time (s)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    figure.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=110)
    for name, run in runs.items():
        print(f"{name}: |hip-yaw torque| max {np.abs(run['hip_yaw_torque_nm']).max():.1f} N m, "
              f"|trunk yaw rate| mean {np.abs(run['yaw_rate_radps']).mean():.2f} rad/s, "
              f"|foot yaw error| at touch-downs mean "
              f"{np.abs(run['foot_yaw_error_rad'][1:][np.diff(run['stance']) > 0]).mean():.3f} rad")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
