"""The linear Kalman filter of the legged-robot literature, compiled: base position and velocity
from the IMU and the stance legs' kinematics.

State ``x = [p_base, v_base, p_foot_right, p_foot_left]`` (12, world frame), as in Bloesch et
al. (2013) with the orientation taken from the IMU's attitude filter, which makes the filter
linear (Flayols et al. 2017; the MIT Cheetah 3 and HECTOR estimators).

- **Predict** with the accelerometer: ``a = R f + g``; ``p += v dt + a dt^2 / 2``, ``v += a dt``;
  feet stay where they are, a stance foot with a small random walk (slip), a swing foot free.
- **Update**, for each stance foot, with three kinds of scalar measurement (sequential updates:
  the noise is diagonal, so this is the batch update, without a matrix inverse):
  its position relative to the base, ``p_foot - p_base = R fk(q)``; the base velocity that a
  still foot implies, ``v_base = -(omega x R fk(q) + R J(q) qd + omega_foot x d)``; and its
  height on the ground, ``p_foot_z = ground - d_z``. ``p_foot`` is the sole point; ``d`` is the
  offset from it to where the rounded sole touches flat ground (the lower of its toe and heel
  ends): a foot rocking on its toe or heel turns about that point, so the sole point rises
  (3 cm at 20 degrees) and moves, and the state follows it (``p_foot -= omega_foot x d dt``).
  Measured with the shipped policy walking on flat ground with pushes: the sole point of a
  foot in contact stood up to 14 mm above the ground (95th percentile), which a flat-foot
  model put into the base height.
  A foot counts as standing only while it is in contact and turns slower than
  ``max_foot_spin_radps`` (a foot slapping down or rolling over an edge is not still).
- **Touch-down**: a foot that comes into contact is re-anchored where the kinematics put it,
  with its correlations cleared, so a swing never drags the base estimate.
- **Bad data**: a non-finite, dropped or frozen IMU sample is replaced by the last good one and
  flagged; too many in a row is a failure. A non-finite encoder reading drops that leg's
  measurements. A kinematic measurement whose innovation exceeds ``gate_sigma`` standard
  deviations is rejected as a spike; the ground-height one, a model of flat ground and not a
  sensor, is then taken at a bounded weight (uneven ground: the foot stands elsewhere).
  The output is never NaN.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.estimation.records import (
    ENCODER_REJECTED,
    GROUND_MISMATCH,
    IMU_HELD,
    SPIKE_REJECTED,
    STATE_SIZE,
    TOUCHDOWN,
    Estimate,
    EstimatorConfig,
    EstimatorMemory,
    SensorReading,
)
from wbc.jit import njit
from wbc.kernels import all_finite
from wbc.kinematics import leg_kinematics
from wbc.locomotion.records import RobotRecord, State
from wbc.mass_properties import com_in_base, com_rate_in_base

#: Return code of :func:`estimator_step` when the IMU has been bad for too long.
IMU_FAILED = -30
#: A swing foot's position random walk (m/s/sqrt(Hz)): effectively unconstrained.
_SWING_DRIFT_MPS_RTHZ = 10.0
_GRAVITY = np.array([0.0, 0.0, -9.81])


@njit
def _check_imu(config: EstimatorConfig, memory: EstimatorMemory,
               reading: SensorReading) -> bool:
    """Whether the IMU sample is usable; keeps the last good one and the frozen counter."""
    counters = memory.counters
    finite = (all_finite(reading.R_body_to_world) and all_finite(reading.gyro_body_radps)
              and all_finite(reading.accel_body_mps2))
    same = True
    for i in range(3):
        if (reading.gyro_body_radps[i] != memory.last_raw[i]
                or reading.accel_body_mps2[i] != memory.last_raw[3 + i]):
            same = False
    counters[1] = counters[1] + 1.0 if same else 0.0
    for i in range(3):
        memory.last_raw[i] = reading.gyro_body_radps[i]
        memory.last_raw[3 + i] = reading.accel_body_mps2[i]
    good = finite and counters[1] < config.frozen_ticks
    if good:
        memory.last_good[0:3] = reading.R_body_to_world
        memory.last_good[3] = reading.gyro_body_radps
        memory.last_good[4] = reading.accel_body_mps2
        counters[0] = 0.0
    else:
        counters[0] += 1.0
    return good


@njit
def _scalar_update(x: NDArray[np.float64], covariance: NDArray[np.float64],
                   indices: NDArray[np.int64], signs: NDArray[np.float64], count: int,
                   measurement: float, variance: float, gate_sigma: float,
                   bounded: bool = False) -> bool:
    """Update with ``z = sum_k signs[k] x[indices[k]] + noise``; False if it failed the gate.

    A failed measurement is dropped, or, with ``bounded``, taken with its innovation variance
    inflated to ``innovation^2 / gate^2``, so that it sits on the gate (a redescending weight,
    ``(gate sigma / innovation)^2``, not Huber's ``gate sigma / |innovation|``: the further
    off, the smaller the step): a persistent mismatch is then corrected over some ticks
    instead of being locked out, and one wild sample moves the state less than a sample on
    the gate would. The inflated variance exceeds the measurement's own, so this is the
    standard update for a noisier measurement and keeps the covariance positive
    semidefinite. A non-finite innovation or variance is dropped either way."""
    n = x.shape[0]
    predicted = 0.0
    for k in range(count):
        predicted += signs[k] * x[indices[k]]
    ph = np.zeros(n)  # P h^T
    for i in range(n):
        for k in range(count):
            ph[i] += covariance[i, indices[k]] * signs[k]
    s = variance
    for k in range(count):
        s += signs[k] * ph[indices[k]]
    innovation = measurement - predicted
    passed = innovation * innovation <= gate_sigma * gate_sigma * s  # NaN fails too
    if not passed:
        if not (bounded and np.isfinite(innovation) and np.isfinite(s)):
            return False
        s = innovation * innovation / (gate_sigma * gate_sigma)  # > s: the variance inflated
    for i in range(n):
        gain = ph[i] / s
        x[i] += gain * innovation
        for j in range(n):
            covariance[i, j] -= gain * ph[j]
    return passed


@njit
def _still_point(R: NDArray[np.float64], R_foot: NDArray[np.float64], robot: RobotRecord,
                 out: NDArray[np.float64]) -> None:
    """Where a standing foot touches flat ground, from its sole point (m, world, into
    ``out``): the lowest point of the capsule sole, at the toe's or the heel's rounded end.

    ``R`` is the base's orientation, ``R_foot`` the foot's in the base frame. In the foot frame
    the sole's axis runs at height ``sole_radius_m`` above the sole point from ``-heel_m`` to
    ``toe_m`` along x; its lowest end's centre is ``R_w (x_end, 0, r)`` from the sole point,
    and the ground is ``r`` below that centre. Flat on the ground, the offset is horizontal
    (zero height); tilted 20 degrees on the toe, the sole point stands 3 cm above the ground.
    """
    r = robot.sole_radius_m
    # The foot's x axis in the world (column 0 of R R_foot): the toe is lower when it points
    # down; flat, either end will do (the height is the same, zero).
    x_down = R[2, 0] * R_foot[0, 0] + R[2, 1] * R_foot[1, 0] + R[2, 2] * R_foot[2, 0]
    end = robot.toe_m if x_down <= 0.0 else -robot.heel_m
    for i in range(3):  # end times the x axis plus r times the z axis, both in the world
        out[i] = (end * (R[i, 0] * R_foot[0, 0] + R[i, 1] * R_foot[1, 0] + R[i, 2] * R_foot[2, 0])
                  + r * (R[i, 0] * R_foot[0, 2] + R[i, 1] * R_foot[1, 2]
                         + R[i, 2] * R_foot[2, 2]))
    out[2] -= r


@njit
def estimator_step(config: EstimatorConfig, robot: RobotRecord, memory: EstimatorMemory,
                   reading: SensorReading, contact: NDArray[np.float64], dt_s: float,
                   estimate: Estimate) -> int:
    """One filter step of ``dt_s`` seconds; ``contact`` (2,) is 1.0 for a foot on the ground
    (the gait schedule, or foot sensors). Returns 1, or :data:`IMU_FAILED` (``estimate`` then
    holds the last output)."""
    flags = 0
    if not _check_imu(config, memory, reading):
        flags |= IMU_HELD
        if memory.counters[0] > config.max_bad_imu_ticks:
            estimate.flags[0] = flags
            return IMU_FAILED
    R = memory.last_good[0:3]
    gyro, accel = memory.last_good[3], memory.last_good[4]
    x, P = memory.x, memory.covariance
    n = STATE_SIZE

    # Predict. F = I + [[0, I dt, 0], [0, 0, 0], [0, 0, 0]]: P <- F P F^T + Q.
    a = np.empty(3)
    for i in range(3):
        a[i] = R[i, 0] * accel[0] + R[i, 1] * accel[1] + R[i, 2] * accel[2] + _GRAVITY[i]
        x[i] += x[3 + i] * dt_s + 0.5 * a[i] * dt_s * dt_s
        x[3 + i] += a[i] * dt_s
    for i in range(3):  # rows p += dt * rows v, then columns likewise
        for j in range(n):
            P[i, j] += dt_s * P[3 + i, j]
    for j in range(3):
        for i in range(n):
            P[i, j] += dt_s * P[i, 3 + j]
    q_v = config.accel_noise_mps2_rthz ** 2 * dt_s
    for i in range(3):
        P[i, i] += 0.25 * q_v * dt_s * dt_s
        P[3 + i, 3 + i] += q_v
        P[i, 3 + i] += 0.5 * q_v * dt_s
        P[3 + i, i] += 0.5 * q_v * dt_s
    for side in range(2):
        drift = config.foot_drift_mps_rthz if contact[side] != 0.0 else _SWING_DRIFT_MPS_RTHZ
        for i in range(3):
            P[6 + 3 * side + i, 6 + 3 * side + i] += drift * drift * dt_s

    # Update with each stance leg's kinematics.
    omega = np.empty(3)
    for i in range(3):
        omega[i] = R[i, 0] * gyro[0] + R[i, 1] * gyro[1] + R[i, 2] * gyro[2]
    p_local, R_foot, J = np.empty(3), np.empty((3, 3)), np.empty((6, 5))
    relative, velocity = np.empty(3), np.empty(3)
    spin, still, circling = np.empty(3), np.empty(3), np.empty(3)
    indices = np.zeros(2, dtype=np.int64)
    signs = np.zeros(2)
    previous_contact = int(memory.counters[2])
    standing = 0
    for side in range(2):
        spiked = False  # this leg's position relative to the base failed the gate this tick
        q_leg = reading.q_rad[5 * side:5 * side + 5]
        qd_leg = reading.qd_radps[5 * side:5 * side + 5]
        foot = 6 + 3 * side
        if contact[side] == 0.0:
            continue
        if not (all_finite(q_leg) and all_finite(qd_leg)):
            flags |= ENCODER_REJECTED
            continue
        leg_kinematics(robot.leg_offsets[side], q_leg, p_local, R_foot, J)
        spin_sq = 0.0
        for i in range(3):  # the foot's angular velocity, omega + R J_omega qd
            w = omega[i]
            for k in range(5):
                w += (R[i, 0] * J[3, k] + R[i, 1] * J[4, k] + R[i, 2] * J[5, k]) * qd_leg[k]
            spin[i] = w
            spin_sq += w * w
        if not spin_sq <= config.max_foot_spin_radps ** 2:
            continue  # not (yet) standing still: neither measured nor anchored
        standing |= 1 << side
        for i in range(3):
            relative[i] = R[i, 0] * p_local[0] + R[i, 1] * p_local[1] + R[i, 2] * p_local[2]
        _still_point(R, R_foot, robot, still)
        # The foot turns about its still point, which the sole point circles: the sole
        # point's velocity is -(spin x still), used by the state and the measurement below.
        for i in range(3):
            circling[i] = (spin[(i + 1) % 3] * still[(i + 2) % 3]
                           - spin[(i + 2) % 3] * still[(i + 1) % 3])
            x[foot + i] -= circling[i] * dt_s
        for i in range(3):  # R J qd, then omega x r
            joint = 0.0
            for k in range(5):
                joint += (R[i, 0] * J[0, k] + R[i, 1] * J[1, k] + R[i, 2] * J[2, k]) * qd_leg[k]
            velocity[i] = joint
        velocity[0] += omega[1] * relative[2] - omega[2] * relative[1]
        velocity[1] += omega[2] * relative[0] - omega[0] * relative[2]
        velocity[2] += omega[0] * relative[1] - omega[1] * relative[0]
        for i in range(3):  # the still point's velocity, not the sole point's
            velocity[i] += circling[i]
        if not previous_contact & (1 << side):
            # Touch-down: the foot is where the kinematics put it; forget its correlations.
            flags |= TOUCHDOWN
            for i in range(3):
                x[foot + i] = x[i] + relative[i]
                for j in range(n):
                    P[foot + i, j] = 0.0
                    P[j, foot + i] = 0.0
                P[foot + i, foot + i] = P[i, i] + config.kinematic_position_m ** 2
        gate = config.gate_sigma
        for i in range(3):
            indices[0], indices[1], signs[0], signs[1] = foot + i, i, 1.0, -1.0
            if not _scalar_update(x, P, indices, signs, 2, relative[i],
                                  config.kinematic_position_m ** 2, gate):
                flags |= SPIKE_REJECTED
                spiked = True
        for i in range(3):
            indices[0], signs[0] = 3 + i, 1.0
            if not _scalar_update(x, P, indices, signs, 1, -velocity[i],
                                  config.kinematic_velocity_mps ** 2, gate):
                flags |= SPIKE_REJECTED  # a slipping foot, as likely as a bad encoder rate
        # The ground's height is the model's, not a sensor's: a foot on a step or a slope
        # stands elsewhere, which a hard gate would lock out (until the foot's drift reopened
        # it, seconds later) while the height drifted with nothing to hold it (over 40 cm in
        # 6 s down steps, the v3 policy on BonnieWalk-v3). Bounded, a mismatch pulls the
        # foot to the ground over some ticks: the estimate is the height above the ground
        # stood on. Not from a leg whose kinematic position just failed the gate (an encoder
        # spike): its sole's pose, and so ``still``, comes from the same suspect reading.
        if spiked:
            continue
        indices[0], signs[0] = foot + 2, 1.0
        if not _scalar_update(x, P, indices, signs, 1, config.ground_height_m - still[2],
                              config.foot_height_m ** 2, gate, True):
            flags |= GROUND_MISMATCH
    memory.counters[2] = standing
    for i in range(n):  # keep P symmetric against round-off
        for j in range(i + 1, n):
            mean = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = mean
            P[j, i] = mean

    # Output: base, feet, and the CoM from the legs' masses.
    com, com_rate = np.empty(3), np.empty(3)
    q_ok = all_finite(reading.q_rad) and all_finite(reading.qd_radps)
    if q_ok:
        com_in_base(robot, reading.q_rad, com)
        com_rate_in_base(robot, reading.q_rad, reading.qd_radps, com_rate)
    else:
        for i in range(3):  # encoders out: the CoM moves with the base, at the trunk's offset
            com[i] = robot.trunk_com_base_m[i]
            com_rate[i] = 0.0
    for i in range(3):
        estimate.p_base_world_m[i] = x[i]
        estimate.v_base_world_mps[i] = x[3 + i]
        estimate.p_foot_world_m[0, i] = x[6 + i]
        estimate.p_foot_world_m[1, i] = x[9 + i]
    c_world = np.empty(3)
    for i in range(3):
        c_world[i] = R[i, 0] * com[0] + R[i, 1] * com[1] + R[i, 2] * com[2]
    for i in range(3):
        estimate.p_com_world_m[i] = x[i] + c_world[i]
        estimate.v_com_world_mps[i] = (
            x[3 + i] + (R[i, 0] * com_rate[0] + R[i, 1] * com_rate[1] + R[i, 2] * com_rate[2]))
    estimate.v_com_world_mps[0] += omega[1] * c_world[2] - omega[2] * c_world[1]
    estimate.v_com_world_mps[1] += omega[2] * c_world[0] - omega[0] * c_world[2]
    estimate.v_com_world_mps[2] += omega[0] * c_world[1] - omega[1] * c_world[0]
    for i in range(n):
        estimate.std[i] = np.sqrt(max(P[i, i], 0.0))
    estimate.flags[0] = flags
    return 1


@njit
def write_state(memory: EstimatorMemory, reading: SensorReading, estimate: Estimate,
                state: State) -> None:
    """Fill the action layer's :class:`wbc.locomotion.State` from the estimate: the IMU's
    orientation and gyro as the filter last accepted them (held while the IMU is bad), the
    encoders as read, the base and CoM as estimated."""
    state.R_body_to_world[:, :] = memory.last_good[0:3]
    state.gyro_body_radps[:] = memory.last_good[3]
    state.q_rad[:] = reading.q_rad
    state.qd_radps[:] = reading.qd_radps
    state.p_base_world_m[:] = estimate.p_base_world_m
    state.v_base_world_mps[:] = estimate.v_base_world_mps
    state.p_com_world_m[:] = estimate.p_com_world_m
    state.v_com_world_mps[:] = estimate.v_com_world_mps


@njit
def estimator_step_from_tuples(config: tuple, robot: tuple, memory: tuple, reading: tuple,
                               contact: NDArray[np.float64], dt_s: float,
                               estimate: tuple) -> int:
    """:func:`estimator_step` with each record as a plain tuple of its fields, for calls from
    Python (numba types NamedTuples in Python: several us per call;
    :func:`wbc.locomotion.tick.records`)."""
    return estimator_step(EstimatorConfig(*config), RobotRecord(*robot),
                          EstimatorMemory(*memory), SensorReading(*reading), contact, dt_s,
                          Estimate(*estimate))


@njit
def write_state_from_tuples(memory: tuple, reading: tuple, estimate: tuple,
                            state: tuple) -> None:
    """:func:`write_state` with each record as a plain tuple (see
    :func:`estimator_step_from_tuples`)."""
    write_state(EstimatorMemory(*memory), SensorReading(*reading), Estimate(*estimate),
                State(*state))
