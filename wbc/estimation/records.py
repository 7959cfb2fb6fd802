"""The named records of the state estimator's compiled boundary."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

#: Bits of :attr:`Estimate.flags`: what the last step had to reject or hold.
IMU_HELD = 1  # the IMU sample was bad (non-finite, dropped or frozen): the last good one was used
ENCODER_REJECTED = 2  # a leg's encoders were not finite: its kinematics were not used
SPIKE_REJECTED = 4  # a kinematic measurement failed the innovation gate
TOUCHDOWN = 8  # a foot touched down: its position was re-anchored on the ground
#: a standing foot's height was beyond the gate from ``ground_height_m`` (a step, a slope, a
#: foot sunk in at an impact): taken at a bounded weight, not rejected
GROUND_MISMATCH = 16
#: Names of the flag bits, for messages.
FLAG_NAMES = {IMU_HELD: "imu_held", ENCODER_REJECTED: "encoder_rejected",
              SPIKE_REJECTED: "spike_rejected", TOUCHDOWN: "touchdown",
              GROUND_MISMATCH: "ground_mismatch"}

#: Length of the filter's state: base position and velocity, then each foot's position (world).
STATE_SIZE = 12


class EstimatorConfig(NamedTuple):
    """Noise model and limits of the linear Kalman filter (documented choices).

    Attributes
    ----------
    accel_noise_mps2_rthz
        Acceleration process noise (m/s^2/sqrt(Hz)): the accelerometer's noise density plus what
        the model leaves out. Tuned with the shipped policy walking (estimator watching, 12 s,
        hardware sensor noise): 0.05 gave a CoM velocity RMSE of 0.012, 0.012 and 0.029 m/s
        (x, y, z) against 0.049, 0.040 and 0.094 with 0.5.
    foot_drift_mps_rthz
        Random walk of a stance foot (m/s/sqrt(Hz)): slip the model allows.
    kinematic_position_m, kinematic_velocity_mps
        Standard deviation of the leg-kinematics measurements of a stance foot relative to the
        base (m) and of the base velocity they imply (m/s): encoder noise, link flex, and a
        standing foot that is not quite still (0.2 m/s, tuned with the velocity noise above).
    foot_height_m
        Standard deviation of a stance foot's height above the ground (m).
    ground_height_m
        Height of the ground a foot touches (m, world z): flat ground.
    max_foot_spin_radps
        A foot in contact counts as standing (its kinematics used, its touch-down anchored)
        only while it turns slower than this (rad/s): a foot that slaps down or rolls over its
        toe or heel is not still. Measured on scripted stepping: with 0.5, the base velocity a
        standing foot implies is within 0.09 m/s of the truth in 90 % of ticks (0.66 m/s
        without the test); with the policy walking, 1.0 did better than 0.5 and 2.0.
    gate_sigma
        A measurement whose innovation exceeds this many of its standard deviations is
        rejected as a spike (the kinematic ones); the ground-height one, a model and not a
        sensor, is then taken at a bounded weight (:data:`GROUND_MISMATCH`).
    frozen_ticks
        An IMU whose gyro and accelerometer repeat bit for bit this many times is frozen
        (a real MEMS sensor's noise never repeats).
    max_bad_imu_ticks
        After this many consecutive bad IMU samples the estimator gives up
        (:class:`wbc.SensorFailure`), so the controller can go to its safe state.
    """

    accel_noise_mps2_rthz: float = 0.05
    foot_drift_mps_rthz: float = 0.002
    kinematic_position_m: float = 0.003
    kinematic_velocity_mps: float = 0.2
    foot_height_m: float = 0.005
    ground_height_m: float = 0.0
    max_foot_spin_radps: float = 1.0
    gate_sigma: float = 6.0
    frozen_ticks: int = 10
    max_bad_imu_ticks: int = 25


class SensorReading(NamedTuple):
    """One sample of what the robot measures (arrays, filled in place by the caller).

    Attributes
    ----------
    R_body_to_world
        (3, 3) base orientation from the IMU's attitude filter.
    gyro_body_radps
        (3,) base angular velocity, base frame.
    accel_body_mps2
        (3,) specific force (what an accelerometer reads: acceleration minus gravity), base
        frame.
    q_rad, qd_radps
        (10,) joint positions and velocities (encoders), right leg then left.
    """

    R_body_to_world: NDArray[np.float64]
    gyro_body_radps: NDArray[np.float64]
    accel_body_mps2: NDArray[np.float64]
    q_rad: NDArray[np.float64]
    qd_radps: NDArray[np.float64]


def new_reading() -> SensorReading:
    """A reading of zeros with an identity orientation, to be filled in place."""
    return SensorReading(np.eye(3), np.zeros(3), np.zeros(3), np.zeros(10), np.zeros(10))


class EstimatorMemory(NamedTuple):
    """The filter's state between ticks (arrays, updated in place).

    Attributes
    ----------
    x
        (12,) base position, base velocity, right and left foot positions (m, m/s, world).
    covariance
        (12, 12) its covariance.
    last_good
        (3, 3) + (3,) + (3,) stacked as (5, 3): the last good orientation, gyro and specific
        force, used while the IMU is bad.
    last_raw
        (6,) the last raw gyro and accelerometer sample, to detect a frozen IMU.
    counters
        (3,) consecutive bad IMU samples, consecutive identical samples, and whether each
        foot (bits 1, 2) was standing still on the ground at the last tick.
    """

    x: NDArray[np.float64]
    covariance: NDArray[np.float64]
    last_good: NDArray[np.float64]
    last_raw: NDArray[np.float64]
    counters: NDArray[np.float64]


def new_memory() -> EstimatorMemory:
    """Zeroed memory (reset the estimator before use)."""
    last_good = np.zeros((5, 3))
    last_good[0:3] = np.eye(3)
    return EstimatorMemory(np.zeros(STATE_SIZE), np.eye(STATE_SIZE), last_good, np.zeros(6),
                           np.zeros(3))


class Estimate(NamedTuple):
    """What the estimator gives the action layer and the observation (arrays, overwritten).

    Attributes
    ----------
    p_base_world_m, v_base_world_mps
        (3,) base origin and its velocity (world).
    p_com_world_m, v_com_world_mps
        (3,) whole-robot CoM and its velocity (world), from the base and the legs' masses.
    p_foot_world_m
        (2, 3) the filter's foot positions (world).
    flags
        (1,) the bits above, for the last step.
    std
        (12,) standard deviation of each state entry.
    """

    p_base_world_m: NDArray[np.float64]
    v_base_world_mps: NDArray[np.float64]
    p_com_world_m: NDArray[np.float64]
    v_com_world_mps: NDArray[np.float64]
    p_foot_world_m: NDArray[np.float64]
    flags: NDArray[np.float64]
    std: NDArray[np.float64]


def new_estimate() -> Estimate:
    """Zeroed :class:`Estimate`."""
    return Estimate(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros((2, 3)),
                    np.zeros(1), np.zeros(STATE_SIZE))
