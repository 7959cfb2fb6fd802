"""State estimation for the robot, free of any simulator: where the base and the CoM are and how
fast they move, from the IMU and the legs' kinematics (a linear Kalman filter, compiled).

:class:`StateEstimator` takes a :class:`SensorReading` (IMU orientation, gyro, accelerometer;
encoders) and the feet's contact each tick, and fills the action layer's
:class:`wbc.locomotion.State` (:meth:`StateEstimator.write_state`).
"""

from wbc.estimation.estimator import StateEstimator, check_config, check_reading
from wbc.estimation.records import (
    ENCODER_REJECTED,
    GROUND_MISMATCH,
    IMU_HELD,
    SPIKE_REJECTED,
    TOUCHDOWN,
    Estimate,
    EstimatorConfig,
    SensorReading,
    new_reading,
)

__all__ = [
    "ENCODER_REJECTED",
    "GROUND_MISMATCH",
    "IMU_HELD",
    "SPIKE_REJECTED",
    "TOUCHDOWN",
    "Estimate",
    "EstimatedController",
    "EstimatorConfig",
    "SensorReading",
    "StateEstimator",
    "check_config",
    "check_reading",
    "new_reading",
]

from wbc.estimation.robot_tick import EstimatedController
