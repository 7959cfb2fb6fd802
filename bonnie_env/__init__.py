"""Bonnie in MuJoCo as Gymnasium environments, with the ``wbc`` controller as the action layer.

``import bonnie_env`` registers (version history in :class:`bonnie_env.env.BonnieEnv`):

- ``BonnieWalk-v9``/``BonnieStand-v9``: v6's tasks, action layer and reward, the walking
  task's terrain mixture weighted to steps taken from flat ground (flat 0.2, rough 0.2, slope
  0.2, steps 0.4): the ``walk_v10_ppo`` retrain's;
- ``BonnieWalk-v8``/``BonnieStand-v8``: v6's tasks, action layer and reward, the walking
  task's terrain mixture weighted to steps (flat 0.4, rough 0.1, slope 0.1, steps 0.4, from
  0.4/0.2/0.2/0.2): the ``walk_v8_ppo`` retrain's (not shipped: it fell less on steps and
  more under 8 N s pushes than v6) and the ``walk_v9_ppo`` branch's;
- ``BonnieWalk-v7``/``BonnieStand-v7``: v6's tasks and reward through the v5 action layer
  (:mod:`wbc.locomotion.layers`: v4's with the swing path's clearance at 0.15): the
  ``walk_v7_ppo`` retrain's (not shipped: it fell more under pushes and tracked the yaw rate
  worse than v6);
- ``BonnieWalk-v6``/``BonnieStand-v6``: the v4 tasks, action layer and all, with the reward's
  yaw-rate tracking term at 0.75 (between v4's 0.5 and v5's 1.0): the shipped policy's
  (``models/policies/walk``, the ``walk_v6_ppo`` retrain);
- ``BonnieWalk-v5``/``BonnieStand-v5``: the v4 tasks, action layer and all, with the reward's
  yaw-rate tracking term at twice its weight (1.0 from 0.5): the v5 retrain's
  (``walk_v5_ppo``);
- ``BonnieWalk-v4``/``BonnieStand-v4``: the v3 tasks through the v4 action layer (v3's with
  the WBC's yaw damping raised to 80), the walking task's pushes up to 12 N s (from 10: the 8 N s
  the envelope asks to survive from any side, and the 12 N s of its stretch, inside the range
  trained on): the previous policy's (``models/policies/walk_v4``, the ``walk_v4_ppo``
  retrain);
- ``BonnieWalk-v3``/``BonnieStand-v3``: the v2 tasks through the v3 action layer
  (:mod:`wbc.locomotion.layers`: the action ranges the v2 policy pressed against widened, the
  swing foot held at the heading, everything else v2's): the v3 policy's
  (``models/policies/walk_v3``, the ``walk_v3_ppo`` retrain);
- ``BonnieWalk-v2``: the v2 policy's (``models/policies/walk_v2``); on estimated state
  (the MJCF's IMU and encoders with hardware noise and latency, through
  :mod:`wbc.estimation`), track a velocity command (forward -0.5..1.2 m/s,
  lateral +-0.4 m/s, yaw +-1.2 rad/s, redrawn every 10 s) on flat, rough, sloped or stepped
  ground (drawn per episode), under pushes up to 10 N s, foot friction 0.4..1.2 and mass and
  motor randomization;
- ``BonnieStand-v2``: stand (zero command) on estimated state, flat ground, no randomization;
- ``BonnieWalk-v1``/``BonnieStand-v1``: the first versions (privileged simulator state, flat
  ground, forward -0.3..0.8 m/s, lateral +-0.3 m/s, yaw +-0.8 rad/s, pushes up to 2 N s), kept
  for the first policy (``models/policies/walk_v1``), trained on them.

- ``BonnieJointWalk-v2``/``BonnieJointWalk-v1``: the same walking tasks with joint position
  targets as the action, tracked by a joint PD (:class:`bonnie_env.joint_env.BonnieJointEnv`),
  for the study of what the WBC layer buys.

All end after 1000 policy steps (20 s at 50 Hz). It also chooses headless rendering (EGL) when
there is no display, before MuJoCo loads (:mod:`bonnie_env.headless`).
"""

from bonnie_env.extras import require_extra
from bonnie_env.headless import choose_gl_backend

choose_gl_backend()  # before the first import of mujoco, which reads MUJOCO_GL once
require_extra("bonnie_env", "sim", ("mujoco", "gymnasium"))

from gymnasium.envs.registration import register  # noqa: E402  (after the two checks)

from bonnie_env.env import ACTION_TABLE, BonnieEnv  # noqa: E402
from bonnie_env.joint_env import BonnieJointEnv  # noqa: E402
from wbc.locomotion.layers import DEFAULT_ACTION_LAYER  # noqa: E402

#: What the second version's walking task draws: the envelope of the walking-envelope issue.
WALK_V2_KWARGS = {
    "command_ranges": {"vx": (-0.5, 1.2), "vy": (-0.4, 0.4), "wz": (-1.2, 1.2)},
    "push_interval_s": (3.0, 6.0),
    "push_impulse_ns": 10.0,
    "push_duration_s": 0.1,
    "friction_range": (0.4, 1.2),
    "mass_scale_range": (0.9, 1.1),
    "motor_strength_range": (0.9, 1.1),
    "observation_noise": 1.0,
    "terrain": {"flat": 0.4, "rough": 0.2, "slope": 0.2, "steps": 0.2},
}
_WALK_V4_KWARGS = {**WALK_V2_KWARGS, "push_impulse_ns": 12.0, "action_layer": "v4"}
_STAND_V4_KWARGS = {"stand_only": True, "action_layer": "v4"}
#: v8's walking terrain: the steps, the terrain group v6 fell on (4-6 % per block of 100
#: seeds), given twice the episodes, taken from rough ground and slopes, where it did not fall.
STEPS_WEIGHTED_TERRAIN = {"flat": 0.4, "rough": 0.1, "slope": 0.1, "steps": 0.4}
#: v9's: the steps' doubled share taken from flat ground instead. v8 kept v6's flat share,
#: where the 8 N s pushes of the envelope are met, and still lost push recovery; what it had
#: less of was pushes met on rough ground and slopes.
STEPS_OVER_FLAT_TERRAIN = {"flat": 0.2, "rough": 0.2, "slope": 0.2, "steps": 0.4}
#: The versions on v4's tasks, each a change of one thing against the one it follows (the
#: README's retrain sections give each one's measurements): version -> (action layer, the
#: reward's yaw-rate tracking weight (v4's 0.5), the walking task's terrain mixture or None for
#: v4's). v5 doubled the weight, for the v4 policy's yaw-rate sway within each step; v6 set it
#: between, 0.75, to keep v4's push recovery (shipped); v7 ran v6 through the v5 layer (the
#: swing path's clearance, for steps; not shipped: push recovery and yaw tracking fell); v8 is
#: v6 on the steps-weighted terrain (not shipped: push recovery fell); v9 is v6 with the steps'
#: share taken from flat ground. The standing tasks are flat in every version.
_V4_TASK_VERSIONS = {9: ("v4", 0.75, STEPS_OVER_FLAT_TERRAIN),
                     8: ("v4", 0.75, STEPS_WEIGHTED_TERRAIN), 7: ("v5", 0.75, None),
                     6: ("v4", 0.75, None), 5: ("v4", 1.0, None)}
for _version, (_layer, _weight, _terrain) in _V4_TASK_VERSIONS.items():
    for _task, _kwargs in (("Walk", _WALK_V4_KWARGS), ("Stand", _STAND_V4_KWARGS)):
        _ground = {"terrain": _terrain} if _terrain is not None and _task == "Walk" else {}
        register(
            id=f"Bonnie{_task}-v{_version}",
            entry_point="bonnie_env.env:BonnieEnv",
            max_episode_steps=1000,
            kwargs={**_kwargs, "action_layer": _layer,
                    "reward_weights": {"tracking_ang_vel": _weight}, **_ground},
        )
del _version, _layer, _weight, _terrain, _task, _kwargs, _ground
# The fourth version: the v4 action layer (yaw damping 80), pushes up to 12 N s: the v4
# policy's (models/policies/walk_v4).
register(
    id="BonnieWalk-v4",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs=_WALK_V4_KWARGS,
)
register(
    id="BonnieStand-v4",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs=_STAND_V4_KWARGS,
)
# The third version: v2's tasks through the v3 action layer (wbc.locomotion.layers: the wider
# action space, the swing foot on the heading): the previous (v3) policy's.
register(
    id="BonnieWalk-v3",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs={**WALK_V2_KWARGS, "action_layer": "v3"},
)
register(
    id="BonnieStand-v3",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs={"stand_only": True, "action_layer": "v3"},
)
register(
    id="BonnieWalk-v2",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs=WALK_V2_KWARGS,
)
register(
    id="BonnieStand-v2",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs={"stand_only": True},
)
# The first version: privileged state, flat ground, the narrower envelope; the first policy
# (walk_v1) was trained on it.
_WALK_V1_KWARGS = {
    "push_interval_s": (4.0, 8.0),
    "push_impulse_ns": 2.0,
    "friction_range": (0.7, 1.2),
    "mass_scale_range": (0.9, 1.1),
    "motor_strength_range": (0.9, 1.1),
    "observation_noise": 1.0,
    "action_layer": "v1",
    "state_source": "true",
}
register(
    id="BonnieWalk-v1",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs=_WALK_V1_KWARGS,
)
register(
    id="BonnieStand-v1",
    entry_point="bonnie_env.env:BonnieEnv",
    max_episode_steps=1000,
    kwargs={"stand_only": True, "action_layer": "v1", "state_source": "true"},
)

# The joint-space twins (joint position targets tracked by a PD, no WBC): the same tasks, for
# the study of what the WBC layer buys.
register(
    id="BonnieJointWalk-v2",
    entry_point="bonnie_env.joint_env:BonnieJointEnv",
    max_episode_steps=1000,
    kwargs=WALK_V2_KWARGS,
)
register(
    id="BonnieJointWalk-v1",
    entry_point="bonnie_env.joint_env:BonnieJointEnv",
    max_episode_steps=1000,
    kwargs={key: value for key, value in _WALK_V1_KWARGS.items() if key != "action_layer"},
)


def registered_action_layer(env_id: str) -> str | None:
    """The action layer (:data:`wbc.locomotion.ACTION_LAYERS`) that ``env_id`` builds: the
    ``action_layer`` of its registration, or the environment's default; None for an id
    without one (the joint-space twins)."""
    import gymnasium

    spec = gymnasium.spec(env_id)
    if spec.entry_point != "bonnie_env.env:BonnieEnv":
        return None
    return str(spec.kwargs.get("action_layer", DEFAULT_ACTION_LAYER))


__all__ = ["ACTION_TABLE", "BonnieEnv", "BonnieJointEnv", "registered_action_layer"]
