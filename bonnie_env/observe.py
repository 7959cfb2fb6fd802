"""The observation and the raw reward terms after a policy step, as one compiled kernel.

:func:`observe` computes what ``BonnieEnv._observation`` and ``BonnieEnv._reward_terms`` compute
in Python (the tests hold the two to each other), in one call: with the control loop compiled,
the Python that built the 54 observation entries and ten reward terms was a third of
``env.step``. Observation noise and the reward weights stay in Python.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from bonnie_env import rewards
from bonnie_env.tick import _site_jacobian
from wbc._jit import njit

#: Order of the raw terms :func:`observe` writes (``rewards.DEFAULT_WEIGHTS``' keys).
TERMS = ("tracking_lin_vel", "tracking_ang_vel", "alive", "upright", "height", "energy",
         "action_rate", "foot_slip", "wbc_residual", "fall")
if set(TERMS) != set(rewards.DEFAULT_WEIGHTS):
    raise ImportError("bonnie_env.observe.TERMS is out of step with rewards.DEFAULT_WEIGHTS")

_LIN_SIGMA_SQ = rewards.LIN_VEL_SIGMA_MPS ** 2
_ANG_SIGMA_SQ = rewards.ANG_VEL_SIGMA_RADPS ** 2


@njit
def observe(
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    rotation: NDArray[np.float64],
    p_com: NDArray[np.float64],
    v_com: NDArray[np.float64],
    feet: NDArray[np.float64],
    base_position: NDArray[np.float64],
    joint_anchor: NDArray[np.float64],
    joint_axis: NDArray[np.float64],
    leg_joints: NDArray[np.int64],
    leg_dof_start: NDArray[np.int64],
    jacobians: NDArray[np.float64],
    sensordata: NDArray[np.float64],
    touch: NDArray[np.int64],
    joint_qpos: NDArray[np.int64],
    joint_qvel: NDArray[np.int64],
    stand_joints: NDArray[np.float64],
    heading_rad: float,
    phase: float,
    command: NDArray[np.float64],
    step_command: NDArray[np.float64],
    action: NDArray[np.float64],
    previous_action: NDArray[np.float64],
    scalars: NDArray[np.float64],
    observation: NDArray[np.float64],
    terms: NDArray[np.float64],
    velocity_heading: NDArray[np.float64],
) -> None:
    """Fill ``observation`` (54,), the raw reward ``terms`` (10,, order :data:`TERMS`) and
    ``velocity_heading`` (forward and lateral CoM speed in m/s, yaw rate in rad/s).

    ``command`` is the observation's (the next step's) velocity command, ``step_command`` the
    one the step ran with, which tracking is scored against. ``action`` is the step's
    (clipped) action, also the observation's last action;
    ``previous_action`` is the one before it. ``scalars`` is ``[power (W), WBC residual
    (relative), height target (m), fall (0 or 1)]``. The state arrays are views of ``MjData``
    after ``mj_forward``, as in :func:`bonnie_env.tick.control_tick`.
    """
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    k = 0
    for i in range(3):  # gravity direction in the base frame: -R^T e_z
        observation[k] = -rotation[2, i]
        k += 1
    for i in range(3):
        observation[k] = qvel[3 + i]
        k += 1
    for i in range(3):
        observation[k] = rotation[0, i] * v_com[0] + rotation[1, i] * v_com[1] \
            + rotation[2, i] * v_com[2]
        k += 1
    observation[k] = p_com[2]
    k += 1
    for j in range(joint_qpos.shape[0]):
        observation[k] = qpos[joint_qpos[j]] - stand_joints[j]
        k += 1
    for j in range(joint_qvel.shape[0]):
        observation[k] = qvel[joint_qvel[j]]
        k += 1
    for side in range(2):
        dx, dy = feet[side, 0] - p_com[0], feet[side, 1] - p_com[1]
        observation[k] = c * dx + s * dy
        observation[k + 1] = -s * dx + c * dy
        observation[k + 2] = feet[side, 2] - p_com[2]
        k += 3
    for side in range(2):
        observation[k] = 1.0 if sensordata[touch[side]] > 5.0 else 0.0
        k += 1
    observation[k] = math.sin(2.0 * math.pi * phase)
    observation[k + 1] = math.cos(2.0 * math.pi * phase)
    k += 2
    for i in range(3):
        observation[k] = command[i]
        k += 1
    for i in range(action.shape[0]):
        observation[k] = action[i]
        k += 1

    vx = c * v_com[0] + s * v_com[1]
    vy = -s * v_com[0] + c * v_com[1]
    wz = rotation[2, 0] * qvel[3] + rotation[2, 1] * qvel[4] + rotation[2, 2] * qvel[5]
    velocity_heading[0], velocity_heading[1], velocity_heading[2] = vx, vy, wz
    ex, ey = step_command[0] - vx, step_command[1] - vy
    terms[0] = math.exp(-(ex * ex + ey * ey) / _LIN_SIGMA_SQ)
    terms[1] = math.exp(-((step_command[2] - wz) ** 2) / _ANG_SIGMA_SQ)
    terms[2] = 1.0
    terms[3] = rotation[2, 0] ** 2 + rotation[2, 1] ** 2
    terms[4] = (p_com[2] - scalars[2]) ** 2
    terms[5] = scalars[0]
    rate = 0.0
    for i in range(action.shape[0]):
        rate += (action[i] - previous_action[i]) ** 2
    terms[6] = rate
    slip = 0.0
    nv = qvel.shape[0]
    for side in range(2):
        if sensordata[touch[side]] > 5.0:
            jac = jacobians[side]
            _site_jacobian(feet[side], base_position, rotation, joint_anchor, joint_axis,
                           leg_joints[side], leg_dof_start[side], jac)
            for i in range(2):
                v = 0.0
                for j in range(nv):
                    v += jac[i, j] * qvel[j]
                slip += v * v
    terms[7] = slip
    terms[8] = scalars[1]
    terms[9] = scalars[3]
