"""Deploying the controller on a robot: the robot's interface, the robot-side runner, the
real-time loop, and the client of the simulator standing in for the hardware.

Free of mujoco, gymnasium, torch and Stable-Baselines3, like the rest of ``wbc``: the
controller's process imports this, numpy and onnxruntime.
"""

from wbc.deploy.robot_interface import (
    DAMPING,
    DAMPING_NMS_PER_RAD,
    FALLEN,
    LIMP,
    Robot,
    RobotSample,
    check_torques,
)
from wbc.deploy.runner import Policy, PolicyRunner

__all__ = [
    "DAMPING",
    "DAMPING_NMS_PER_RAD",
    "FALLEN",
    "LIMP",
    "Policy",
    "PolicyRunner",
    "Robot",
    "RobotSample",
    "check_torques",
]
