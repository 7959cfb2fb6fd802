"""Bonnie in MuJoCo as Gymnasium environments, with the ``wbc`` controller as the action layer.

``import bonnie_env`` registers (version history in :class:`bonnie_env.env.BonnieEnv`):

- ``BonnieWalk-v1``: track a velocity command (forward -0.3..0.8 m/s, lateral +-0.3 m/s, yaw
  +-0.8 rad/s, redrawn every 10 s) under pushes and friction, mass and motor randomization;
- ``BonnieStand-v1``: stand (zero command), no randomization.

Both end after 1000 policy steps (20 s at 50 Hz). It also chooses headless rendering (EGL) when
there is no display, before MuJoCo loads (:mod:`bonnie_env.headless`).
"""

from bonnie_env.extras import require_extra
from bonnie_env.headless import choose_gl_backend

choose_gl_backend()  # before the first import of mujoco, which reads MUJOCO_GL once
require_extra("bonnie_env", "sim", ("mujoco", "gymnasium"))

from gymnasium.envs.registration import register  # noqa: E402  (after the two checks)

from bonnie_env.env import ACTION_TABLE, BonnieEnv  # noqa: E402

register(
    id="BonnieWalk-v1",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs={
        "push_interval_s": (4.0, 8.0),
        "push_impulse_ns": 2.0,
        "friction_range": (0.7, 1.2),
        "mass_scale_range": (0.9, 1.1),
        "motor_strength_range": (0.9, 1.1),
        "observation_noise": 1.0,
    },
)
register(
    id="BonnieStand-v1",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs={"stand_only": True},
)

__all__ = ["ACTION_TABLE", "BonnieEnv"]
