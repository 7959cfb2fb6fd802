"""Bonnie in MuJoCo as Gymnasium environments, with the ``wbc`` controller as the action layer.

``import bonnie_env`` registers:

- ``BonnieWalk-v0``: track a velocity command (forward -0.3..0.8 m/s, lateral +-0.3 m/s, yaw
  +-0.8 rad/s, redrawn every 10 s) under pushes and friction, mass and motor randomization;
- ``BonnieStand-v0``: stand (zero command), no randomization.

Both end after 1000 policy steps (20 s at 50 Hz).
"""

from gymnasium.envs.registration import register

from bonnie_env.env import ACTION_TABLE, BonnieEnv

register(
    id="BonnieWalk-v0",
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
    id="BonnieStand-v0",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs={"stand_only": True},
)

__all__ = ["ACTION_TABLE", "BonnieEnv"]
