"""The action layer between a walking policy and the motors, free of any simulator.

A policy step gives a :class:`Command` (CoM feed-forward, trunk orientation, gait period and duty,
footholds, swing height, and the velocity command). Every control tick
:class:`LocomotionController` turns what the robot measures (:class:`State`: IMU, encoders, base
and CoM position and velocity) into the ten joint torques: gait clock and contact schedule, the
WBC reference, the seed's QP, ``tau = -J^T w`` with the ankle strategy on stance legs, Raibert
footholds and task-space PD on swing legs, torque limits, and a guard that never lets a
non-finite torque out. The same compiled code runs in the simulator (``bonnie_env``) and on the
robot; the policy's observation is built here too (:mod:`wbc.locomotion.observation`).

It imports numpy and ``wbc`` only: never mujoco, gymnasium or torch.
"""

from wbc.locomotion.action import (
    ACTION_SIZE,
    ACTION_TABLE,
    ACTION_TABLE_V3,
    ActionSpace,
    action_to_physical,
    command_from_action,
    physical_to_action,
)
from wbc.locomotion.controller import (
    COMMAND_LIMITS,
    LocomotionController,
    check_gains,
    make_command,
    make_state,
)
from wbc.locomotion.layers import ACTION_LAYERS, ActionLayer, action_layer
from wbc.locomotion.observation import (
    OBSERVATION_SIZE,
    OBSERVATION_TABLE,
    ObservationEntry,
    observation_structure,
)
from wbc.locomotion.records import (
    Command,
    LocomotionGains,
    Memory,
    Outputs,
    RobotRecord,
    State,
)
from wbc.locomotion.robot import JOINT_NAMES, SIDES, RobotDescription
from wbc.locomotion.wbc_config import default_wbc_config

__all__ = [
    "ACTION_LAYERS",
    "ACTION_SIZE",
    "ACTION_TABLE",
    "ACTION_TABLE_V3",
    "COMMAND_LIMITS",
    "JOINT_NAMES",
    "OBSERVATION_SIZE",
    "OBSERVATION_TABLE",
    "SIDES",
    "ActionLayer",
    "ActionSpace",
    "Command",
    "LocomotionController",
    "LocomotionGains",
    "Memory",
    "ObservationEntry",
    "Outputs",
    "RobotDescription",
    "RobotRecord",
    "State",
    "action_layer",
    "action_to_physical",
    "check_gains",
    "command_from_action",
    "default_wbc_config",
    "make_command",
    "make_state",
    "observation_structure",
    "physical_to_action",
]
