"""What the policy sees: the observation table and its compiled builder.

The policy runs on the robot, so its observation is built here from the action layer's own
inputs (the measured :class:`~wbc.locomotion.State`, the foot contact flags, the clock, the
command and the last action), in the simulator and on hardware alike.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.locomotion.records import RobotRecord, State
from wbc.locomotion.tick import legs_in_world


class ObservationEntry(NamedTuple):
    """One group of the observation: name, size, and its Gaussian noise scale (a base, times
    the environment's ``observation_noise``), in the group's units."""

    name: str
    size: int
    noise: float


#: The observation, in order. Everything else (sizes, slices, noise) is derived from it.
OBSERVATION_TABLE: tuple[ObservationEntry, ...] = (
    ObservationEntry("gravity_body", 3, 0.02),  # unit gravity direction, base frame
    ObservationEntry("angular_velocity_body", 3, 0.1),  # rad/s, base frame (gyro)
    ObservationEntry("com_velocity_body", 3, 0.05),  # m/s, base frame
    ObservationEntry("com_height", 1, 0.005),  # m, above the ground the feet last touched
    ObservationEntry("joint_positions", 10, 0.01),  # rad, from the standing pose
    ObservationEntry("joint_velocities", 10, 0.3),  # rad/s
    ObservationEntry("feet_relative_com", 6, 0.005),  # m, heading frame, right then left
    ObservationEntry("foot_contact", 2, 0.0),  # 1.0 where a foot touches the ground
    ObservationEntry("gait_phase", 2, 0.0),  # sin, cos of 2 pi phase
    ObservationEntry("command", 3, 0.0),  # vx, vy (m/s, heading frame), wz (rad/s)
    ObservationEntry("last_action", 11, 0.0),  # the policy's last (clipped) action
)
#: Number of entries of the observation.
OBSERVATION_SIZE = sum(entry.size for entry in OBSERVATION_TABLE)


def observation_structure() -> dict[str, int]:
    """``{name: size}`` in order (Gymnasium's ``observation_structure``)."""
    return {entry.name: entry.size for entry in OBSERVATION_TABLE}


def noise_scales() -> NDArray[np.float64]:
    """Per-entry noise scale (OBSERVATION_SIZE,) from the table."""
    return np.concatenate([np.full(entry.size, entry.noise) for entry in OBSERVATION_TABLE])


@njit
def observe(robot: RobotRecord, state: State, q_stand_rad: NDArray[np.float64],
            foot_contact: NDArray[np.float64], heading_rad: float, phase: float,
            ground_height_m: float, command: NDArray[np.float64],
            last_action: NDArray[np.float64], p_foot_world_m: NDArray[np.float64],
            jacobian_world: NDArray[np.float64], out: NDArray[np.float64]) -> int:
    """Fill ``out`` (OBSERVATION_SIZE,) in the order of :data:`OBSERVATION_TABLE`; returns the
    number of entries written, which callers check once against the table
    (:func:`check_observe`).

    ``ground_height_m`` is the action layer's ground under the robot (m, world z,
    :attr:`wbc.locomotion.LocomotionController.ground_height_m`): the CoM height is above it.

    ``p_foot_world_m`` (2, 3) and ``jacobian_world`` (2, 6, 5) are work arrays: the legs'
    kinematics at ``state``, left there for the caller.
    """
    legs_in_world(robot, state, p_foot_world_m, jacobian_world)
    R, p_com, v_com = state.R_body_to_world, state.p_com_world_m, state.v_com_world_mps
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    k = 0
    for i in range(3):  # gravity direction in the base frame: -R^T e_z
        out[k] = -R[2, i]
        k += 1
    for i in range(3):
        out[k] = state.gyro_body_radps[i]
        k += 1
    for i in range(3):
        out[k] = R[0, i] * v_com[0] + R[1, i] * v_com[1] + R[2, i] * v_com[2]
        k += 1
    out[k] = p_com[2] - ground_height_m
    k += 1
    for j in range(q_stand_rad.shape[0]):
        out[k] = state.q_rad[j] - q_stand_rad[j]
        k += 1
    for j in range(q_stand_rad.shape[0]):
        out[k] = state.qd_radps[j]
        k += 1
    for side in range(2):
        dx, dy = p_foot_world_m[side, 0] - p_com[0], p_foot_world_m[side, 1] - p_com[1]
        out[k] = c * dx + s * dy
        out[k + 1] = -s * dx + c * dy
        out[k + 2] = p_foot_world_m[side, 2] - p_com[2]
        k += 3
    for side in range(2):
        out[k] = foot_contact[side]
        k += 1
    out[k] = math.sin(2.0 * math.pi * phase)
    out[k + 1] = math.cos(2.0 * math.pi * phase)
    k += 2
    for i in range(3):
        out[k] = command[i]
        k += 1
    for i in range(last_action.shape[0]):
        out[k] = last_action[i]
        k += 1
    return k


@njit
def observe_from_tuples(robot: tuple, state: tuple, q_stand_rad: NDArray[np.float64],
                        foot_contact: NDArray[np.float64], heading_rad: float, phase: float,
                        ground_height_m: float, command: NDArray[np.float64],
                        last_action: NDArray[np.float64], p_foot_world_m: NDArray[np.float64],
                        jacobian_world: NDArray[np.float64], out: NDArray[np.float64]) -> int:
    """:func:`observe` with the robot and the state as plain tuples of their fields, for calls
    from Python (see :func:`wbc.locomotion.tick.records` for why)."""
    return observe(RobotRecord(*robot), State(*state), q_stand_rad, foot_contact, heading_rad,
                   phase, ground_height_m, command, last_action, p_foot_world_m,
                   jacobian_world, out)


def check_observe(written: int) -> None:
    """Raise unless :func:`observe` wrote exactly the table's :data:`OBSERVATION_SIZE` entries:
    the table and the builder are read in one place each, and this keeps them in step."""
    if written != OBSERVATION_SIZE:
        raise RuntimeError(f"wbc.locomotion.observation: observe wrote {written} entries, the "
                           f"table has {OBSERVATION_SIZE}")
