"""``StateEstimator``: base and CoM position and velocity from what the robot measures."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array, as_scalar, check_record_array
from wbc.estimation.kalman import (
    IMU_FAILED,
    estimator_step_from_tuples,
    write_state_from_tuples,
)
from wbc.estimation.records import (
    FLAG_NAMES,
    STATE_SIZE,
    Estimate,
    EstimatorConfig,
    EstimatorMemory,
    SensorReading,
    new_estimate,
    new_memory,
)
from wbc.exceptions import InvalidInput, SensorFailure
from wbc.locomotion.controller import check_state_record
from wbc.locomotion.records import State
from wbc.locomotion.robot import RobotDescription


class StateEstimator:
    """The linear Kalman filter of :mod:`wbc.estimation.kalman`, with its state and output.

    Parameters
    ----------
    robot
        The robot's dimensions and mass distribution.
    config
        Noise model and limits.

    Notes
    -----
    :meth:`step` never returns NaN: bad samples are rejected or held, and said so in
    :attr:`Estimate.flags`. An IMU that stays bad raises :class:`wbc.SensorFailure`.
    """

    def __init__(self, robot: RobotDescription, config: EstimatorConfig | None = None) -> None:
        if not isinstance(robot, RobotDescription):
            raise InvalidInput(f"robot: expected a RobotDescription, got {type(robot).__name__}")
        self.robot = robot
        self.config = check_config(EstimatorConfig() if config is None else config)
        self._robot = robot.record()
        self.memory: EstimatorMemory = new_memory()
        self.estimate: Estimate = new_estimate()
        self._contact = np.ones(2)
        # The records as plain tuples for the compiled step (estimator_step_from_tuples), and
        # the last reading seen, kept while it is the same object.
        self._flat = (tuple(self.config), tuple(self._robot), tuple(self.memory),
                      tuple(self.estimate))
        self._last_reading: tuple[object, tuple] = (None, ())
        self._last_state: tuple[object, tuple] = (None, ())
        self.reset(np.zeros(3))

    def reset(self, p_base_world_m: ArrayLike, v_base_world_mps: ArrayLike = (0.0, 0.0, 0.0),
              position_std_m: float = 0.01, velocity_std_mps: float = 0.1) -> None:
        """Start from a known base position and velocity (world); the feet are anchored by
        the first step's kinematics (both feet count as touching down)."""
        m = self.memory
        m.x[:] = 0.0
        m.x[0:3] = as_array("p_base_world_m", p_base_world_m, (3,))
        m.x[3:6] = as_array("v_base_world_mps", v_base_world_mps, (3,))
        m.covariance[:, :] = 0.0
        position = as_scalar("position_std_m", position_std_m, minimum=0.0) ** 2
        velocity = as_scalar("velocity_std_mps", velocity_std_mps, minimum=0.0) ** 2
        for i in range(3):
            m.covariance[i, i] = position
            m.covariance[3 + i, 3 + i] = velocity
        for i in range(6, STATE_SIZE):
            m.covariance[i, i] = 1.0
        m.last_good[0:3] = np.eye(3)
        m.last_good[3:5] = 0.0
        m.last_raw[:] = np.nan  # no sample repeats "nothing"
        m.counters[:] = 0.0  # no foot in contact before: the first step anchors both

    def step(self, reading: SensorReading, contact: tuple[bool, bool] | NDArray[np.float64],
             dt_s: float) -> Estimate:
        """Fuse one sample; ``contact`` says which feet are on the ground (schedule or sensors).

        ``reading`` is checked (shapes, dtypes) the first time each object is seen; keep filling
        the same :class:`SensorReading` in place, as a robot loop does.

        Raises
        ------
        wbc.SensorFailure
            If the IMU has been bad (non-finite, dropped or frozen) for more than
            ``max_bad_imu_ticks`` samples.
        """
        self._contact[0] = 1.0 if contact[0] else 0.0
        self._contact[1] = 1.0 if contact[1] else 0.0
        last, reading_tuple = self._last_reading
        if reading is not last:
            reading_tuple = tuple(check_reading(reading))
            self._last_reading = (reading, reading_tuple)
        config, robot, memory, estimate = self._flat
        code = estimator_step_from_tuples(config, robot, memory, reading_tuple, self._contact,
                                          dt_s, estimate)
        if code == IMU_FAILED:
            raise SensorFailure(f"IMU bad for {int(self.memory.counters[0])} samples in a row "
                                "(non-finite, dropped or frozen)")
        return self.estimate

    @property
    def flags(self) -> list[str]:
        """Names of the flags the last step raised."""
        bits = int(self.estimate.flags[0])
        return [name for bit, name in FLAG_NAMES.items() if bits & bit]

    def write_state(self, reading: SensorReading, state: State) -> None:
        """Fill the action layer's :class:`wbc.locomotion.State` in place from the reading and
        the last estimate (:func:`wbc.estimation.kalman.write_state`)."""
        last, reading_tuple = self._last_reading
        if reading is not last:
            reading_tuple = tuple(check_reading(reading))
            self._last_reading = (reading, reading_tuple)
        last_state, state_tuple = self._last_state
        if state is not last_state:
            state_tuple = tuple(check_state_record(state))
            self._last_state = (state, state_tuple)
        _, _, memory, estimate = self._flat
        write_state_from_tuples(memory, reading_tuple, estimate, state_tuple)


def check_config(config: EstimatorConfig) -> EstimatorConfig:
    """``config`` with every noise a positive finite float and the counts positive integers,
    or :class:`wbc.InvalidInput` naming the field."""
    if not isinstance(config, EstimatorConfig):
        raise InvalidInput(f"config: expected EstimatorConfig, got {type(config).__name__}")
    values: dict[str, float | int] = {}
    for name in EstimatorConfig._fields:
        value = getattr(config, name)
        if name in ("frozen_ticks", "max_bad_imu_ticks"):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InvalidInput(f"{name}: expected a positive integer, got {value!r}")
            values[name] = int(value)
        elif name == "ground_height_m":
            values[name] = as_scalar(name, value)
        else:
            values[name] = as_scalar(name, value, minimum=0.0, strict=True)
    return EstimatorConfig(**values)  # type: ignore[arg-type]


_READING_SHAPES = {"R_body_to_world": (3, 3), "gyro_body_radps": (3,), "accel_body_mps2": (3,),
                   "q_rad": (10,), "qd_radps": (10,)}


def check_reading(reading: SensorReading) -> SensorReading:
    """``reading`` if it is a :class:`SensorReading` of C-contiguous float64 arrays of the right
    shapes (the compiled filter does not check bounds), else :class:`wbc.InvalidInput`."""
    if not isinstance(reading, SensorReading):
        raise InvalidInput(f"reading: expected a SensorReading, got {type(reading).__name__}")
    for name, shape in _READING_SHAPES.items():
        check_record_array(f"reading.{name}", getattr(reading, name), shape)
    return reading
