"""What Bonnie's sensors report: the MJCF's IMU and encoders, with a hardware noise model.

The model declares the sensors (``bonnie.xml``: ``imu_quat``, ``imu_gyro``, ``imu_acc`` at the
``imu`` site; ``jointpos``/``jointvel`` on every joint; ``touch`` under each sole). Each control
tick :func:`sample_sensors` turns their exact values into what a robot would read
(:class:`wbc.estimation.SensorReading`): white noise, a slowly drifting bias, quantised
encoders, and a latency of whole ticks. The defaults (:class:`SensorNoise`) are those of common
hardware; :data:`NO_NOISE` turns everything off.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wbc.estimation.records import SensorReading
from wbc.jit import njit
from wbc.so3 import _exp, _quat_to_matrix

#: Gaussian draws one tick of :func:`sample_sensors` consumes: attitude (3), gyro (3), accel
#: (3), joint velocities (10), gyro and accelerometer bias walks (6).
DRAWS_PER_TICK = 25
#: Entries of one stored sample: R (9), gyro (3), accel (3), q (10), qd (10).
_SAMPLE_SIZE = 35


class SensorNoise(NamedTuple):
    """Noise of the simulated sensors (defaults: common hardware).

    Attributes
    ----------
    gyro_noise_radps_rthz
        Gyro white-noise density (rad/s/sqrt(Hz)). 2.4e-4 is a Bosch BMI088's 0.014 deg/s/sqrt(Hz).
    gyro_bias_std_radps, gyro_bias_walk_radps_rthz
        Gyro bias at the start of an episode (after calibration, rad/s) and its random walk
        (rad/s/sqrt(s)).
    accel_noise_mps2_rthz
        Accelerometer white-noise density (m/s^2/sqrt(Hz)): the BMI088's 175 ug/sqrt(Hz).
    accel_bias_std_mps2, accel_bias_walk_mps2_rthz
        Accelerometer bias at the start (m/s^2) and its random walk (m/s^2/sqrt(s)).
    attitude_noise_rad
        Standard deviation of the IMU attitude filter's orientation error about each axis
        (rad): 0.003 rad (0.17 deg), an industrial AHRS's static accuracy.
    encoder_bits
        Joint encoder resolution over one turn: 14 bits is 0.022 deg (0 leaves them exact).
    joint_velocity_noise_radps
        White noise on the joint velocities (rad/s), as from a filtered difference of a
        high-resolution motor-side encoder.
    latency_ticks
        Whole control ticks between measuring and reading (0 or more): 1 tick is 2 ms at
        500 Hz, a typical bus round trip.
    """

    gyro_noise_radps_rthz: float = 2.4e-4
    gyro_bias_std_radps: float = 0.005
    gyro_bias_walk_radps_rthz: float = 1e-4
    accel_noise_mps2_rthz: float = 1.7e-3
    accel_bias_std_mps2: float = 0.05
    accel_bias_walk_mps2_rthz: float = 1e-3
    attitude_noise_rad: float = 0.003
    encoder_bits: int = 14
    joint_velocity_noise_radps: float = 0.02
    latency_ticks: int = 1


#: Exact sensors, no latency.
NO_NOISE = SensorNoise(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0)


class SensorViews(NamedTuple):
    """Views of ``MjData.sensordata``: the exact values the model's sensors computed."""

    quaternion: NDArray[np.float64]
    gyro: NDArray[np.float64]
    accel: NDArray[np.float64]
    joint_position: NDArray[np.float64]
    joint_velocity: NDArray[np.float64]


class SensorMemory(NamedTuple):
    """The sensor model's state: biases (6,: gyro, accel) and the latency line
    (latency + 1, 35) with its write position (1,)."""

    bias: NDArray[np.float64]
    line: NDArray[np.float64]
    head: NDArray[np.float64]


def new_sensor_memory(noise: SensorNoise) -> SensorMemory:
    """Zeroed memory for ``noise``'s latency."""
    return SensorMemory(np.zeros(6), np.zeros((noise.latency_ticks + 1, _SAMPLE_SIZE)),
                        np.zeros(1))


def reset_sensor_memory(noise: SensorNoise, memory: SensorMemory,
                        rng: np.random.Generator) -> None:
    """A new episode: draw the turn-on biases; the latency line fills on the first ticks."""
    memory.bias[0:3] = noise.gyro_bias_std_radps * rng.normal(size=3)
    memory.bias[3:6] = noise.accel_bias_std_mps2 * rng.normal(size=3)
    memory.line[:] = np.nan  # "not measured yet": replaced by the first sample, see below
    memory.head[0] = 0.0


@njit
def sample_sensors(noise: SensorNoise, views: SensorViews, memory: SensorMemory,
                   draws: NDArray[np.float64], dt_s: float, reading: SensorReading) -> None:
    """One tick of the sensors into ``reading``: noisy, biased, quantised, delayed.

    ``draws`` are :data:`DRAWS_PER_TICK` standard normal numbers (the environment draws them
    from its seeded generator, so an episode is reproducible). White noise of density ``d``
    sampled at ``1/dt`` has standard deviation ``d / sqrt(dt)``; a bias walk of density ``w``
    moves ``w sqrt(dt)`` per tick.
    """
    root = math.sqrt(dt_s)
    for i in range(3):
        memory.bias[i] += noise.gyro_bias_walk_radps_rthz * root * draws[19 + i]
        memory.bias[3 + i] += noise.accel_bias_walk_mps2_rthz * root * draws[22 + i]
    sample = memory.line[int(memory.head[0])]
    rotation = _quat_to_matrix(views.quaternion)
    tilt = np.empty(3)
    for i in range(3):
        tilt[i] = noise.attitude_noise_rad * draws[i]
    rotation = rotation @ _exp(tilt)
    for i in range(3):
        for j in range(3):
            sample[3 * i + j] = rotation[i, j]
        sample[9 + i] = (views.gyro[i] + memory.bias[i]
                         + noise.gyro_noise_radps_rthz / root * draws[3 + i])
        sample[12 + i] = (views.accel[i] + memory.bias[3 + i]
                          + noise.accel_noise_mps2_rthz / root * draws[6 + i])
    step = 2.0 * math.pi / 2.0 ** noise.encoder_bits if noise.encoder_bits > 0 else 0.0
    for j in range(10):
        q = views.joint_position[j]
        sample[15 + j] = q if step == 0.0 else step * math.floor(q / step + 0.5)
        sample[25 + j] = views.joint_velocity[j] + noise.joint_velocity_noise_radps * draws[9 + j]
    size = memory.line.shape[0]
    head = int(memory.head[0])
    out = memory.line[(head + 1) % size]  # the oldest: latency_ticks ticks ago
    if out[0] != out[0]:  # the first ticks of an episode: no sample that old yet
        out[:] = sample
    for i in range(3):
        for j in range(3):
            reading.R_body_to_world[i, j] = out[3 * i + j]
        reading.gyro_body_radps[i] = out[9 + i]
        reading.accel_body_mps2[i] = out[12 + i]
    for j in range(10):
        reading.q_rad[j] = out[15 + j]
        reading.qd_radps[j] = out[25 + j]
    memory.head[0] = (head + 1) % size


def sensor_views(model: object, data: object) -> SensorViews:
    """The MJCF's IMU and encoder readings as views of ``data.sensordata``."""
    def block(*names: str) -> NDArray[np.float64]:
        first = model.sensor(names[0])  # type: ignore[attr-defined]
        start = int(first.adr[0])
        size = sum(int(model.sensor(name).dim[0]) for name in names)  # type: ignore[attr-defined]
        for name in names:  # the sensors of a block must be contiguous, in this order
            if int(model.sensor(name).adr[0]) != start:  # type: ignore[attr-defined]
                raise ValueError(f"model: sensor {name} is not where its block expects it")
            start += int(model.sensor(name).dim[0])  # type: ignore[attr-defined]
        first_adr = int(first.adr[0])
        return data.sensordata[first_adr:first_adr + size]  # type: ignore[attr-defined]

    from wbc.locomotion import JOINT_NAMES

    return SensorViews(block("imu_quat"), block("imu_gyro"), block("imu_acc"),
                       block(*(f"{name}_pos" for name in JOINT_NAMES)),
                       block(*(f"{name}_vel" for name in JOINT_NAMES)))


def check_noise(noise: SensorNoise) -> SensorNoise:
    """``noise`` with every field checked (non-negative finite floats; ``encoder_bits`` an
    integer 0..32, ``latency_ticks`` 0..100), or ``ValueError`` naming the field."""
    if not isinstance(noise, SensorNoise):
        raise ValueError(f"sensor_noise: expected a SensorNoise, got {type(noise).__name__}")
    values: dict[str, float | int] = {}
    for name in SensorNoise._fields:
        value = getattr(noise, name)
        if name in ("encoder_bits", "latency_ticks"):
            high = 32 if name == "encoder_bits" else 100
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or not 0 <= value <= high:
                raise ValueError(f"sensor_noise.{name}: expected an integer 0..{high}, got "
                                 f"{value!r}")
            values[name] = int(value)
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
                    or not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"sensor_noise.{name}: expected a finite number >= 0, got "
                                 f"{value!r}")
            values[name] = float(value)
    return SensorNoise(**values)  # type: ignore[arg-type]
