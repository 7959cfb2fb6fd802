"""The state estimator (``wbc.estimation``) on synthetic sensor data: convergence, the defined
reaction to each kind of bad sample, and the compiled kernel against its own source."""

from __future__ import annotations

import numpy as np
import pytest

import wbc
from wbc.estimation import (
    ENCODER_REJECTED,
    GROUND_MISMATCH,
    IMU_HELD,
    SPIKE_REJECTED,
    TOUCHDOWN,
    EstimatorConfig,
    StateEstimator,
    new_reading,
)
from wbc.estimation.kalman import estimator_step
from wbc.estimation.records import new_estimate, new_memory
from wbc.kinematics import LegGeometry, foot_pose
from wbc.locomotion import RobotDescription

STAND_Q = np.tile([0.0, 0.0, -0.5, 1.0, -0.5], 2)
GRAVITY = 9.81


@pytest.fixture
def robot() -> RobotDescription:
    masses = np.array([0.5, 0.5, 1.0, 0.45, 0.25])
    coms = np.array([[0, 0, -0.015], [0, 0, -0.015], [0, 0, -0.07], [0, 0, -0.09],
                     [0.015, 0, -0.03]])
    return RobotDescription((LegGeometry.bonnie_right(), LegGeometry.bonnie_left()), 0.09, 0.06,
                            np.full(10, 33.5), STAND_Q, 8.5, [0, 0, 0.08], [0.1, 0.1, 0.015],
                            np.tile(masses, (2, 1)), np.tile(coms, (2, 1, 1)),
                            np.full((2, 5, 3), 1e-3), 0.015)


def _standing_reading(rng: np.random.Generator):
    """The IMU and encoders of a robot standing still (small white noise, as a real sensor)."""
    reading = new_reading()
    reading.accel_body_mps2[:] = [0.0, 0.0, GRAVITY] + 1e-3 * rng.normal(size=3)
    reading.gyro_body_radps[:] = 1e-4 * rng.normal(size=3)
    reading.q_rad[:] = STAND_Q
    return reading


def _base_height(robot: RobotDescription) -> float:
    return -foot_pose(robot.legs[0], STAND_Q[:5])[0][2]


def test_standing_still_the_estimate_holds_and_a_wrong_velocity_converges(robot) -> None:
    rng = np.random.default_rng(0)
    estimator = StateEstimator(robot)
    height = _base_height(robot)
    estimator.reset([0.2, -0.1, height], v_base_world_mps=[0.5, -0.3, 0.2])
    for tick in range(1000):
        estimate = estimator.step(_standing_reading(rng), (True, True), 0.002)
        if tick == 0:
            assert int(estimate.flags[0]) & TOUCHDOWN  # both feet anchored on the first step
        if tick == 100:  # 0.2 s: the kinematics have pulled the velocity in
            assert np.abs(estimate.v_base_world_mps).max() < 0.05
    np.testing.assert_allclose(estimate.v_base_world_mps, 0.0, atol=5e-3)
    np.testing.assert_allclose(estimate.p_base_world_m[2], height, atol=2e-3)
    np.testing.assert_allclose(estimate.p_foot_world_m[:, 2], 0.0, atol=2e-3)
    assert estimator.flags == []
    # The CoM height by hand: trunk 0.08 m above the base, each leg's links along the planar
    # chain of the stand pose (thigh pitched -0.5 rad, shank +0.5 rad relative, foot level).
    c = np.cos(0.5)
    knee, ankle = -0.11 - 0.22 * c, -0.11 - 0.44 * c
    links = [(0.5, -0.065), (0.5, -0.095), (1.0, -0.11 - 0.07 * c), (0.45, knee - 0.09 * c),
             (0.25, ankle - 0.03)]
    com_z = (8.5 * 0.08 + 2 * sum(m * z for m, z in links)) / robot.mass_kg
    assert estimate.p_com_world_m[2] == pytest.approx(estimate.p_base_world_m[2] + com_z,
                                                      abs=1e-12)


def _lowest_sole_point_z(robot: RobotDescription, R_foot: np.ndarray) -> float:
    """Height of the capsule sole's lowest point below its sole point (m, <= 0), by brute
    force: the lowest of 4001 points along its axis, less the radius."""
    t = np.linspace(-robot.heel_m, robot.toe_m, 4001)
    axis_z = R_foot[2, 0] * t + R_foot[2, 2] * robot.sole_radius_m
    return float(axis_z.min() - robot.sole_radius_m)


@pytest.mark.parametrize("ankle_rad", [0.3, -0.25, 0.0])
def test_a_foot_on_its_toe_or_heel_stands_on_that_end(robot, ankle_rad: float) -> None:
    """Both ankles pitched (feet on their heels, on their toes, or flat), the base level and
    still: the base height converges to where the soles' lowest points touch the ground, not
    to where their sole points would (2.7 cm apart at 0.3 rad)."""
    rng = np.random.default_rng(6)
    q = STAND_Q.copy()
    q[[4, 9]] += ankle_rad
    p_site, R_foot = foot_pose(robot.legs[0], q[:5])
    height = -p_site[2] - _lowest_sole_point_z(robot, R_foot)
    if ankle_rad != 0.0:
        assert abs(height + p_site[2]) > 0.015  # the flat-foot model would be this far off
    estimator = StateEstimator(robot)
    estimator.reset([0.0, 0.0, height + 0.01])
    for _ in range(1500):
        reading = _standing_reading(rng)
        reading.q_rad[:] = q
        estimate = estimator.step(reading, (True, True), 0.002)
    assert estimate.p_base_world_m[2] == pytest.approx(height, abs=1e-3)
    np.testing.assert_allclose(estimate.v_base_world_mps, 0.0, atol=5e-3)


@pytest.mark.parametrize("end", ["toe", "heel"])
def test_a_foot_rocking_on_its_end_implies_the_base_velocity_of_that_pivot(robot,
                                                                            end: str) -> None:
    """The base moving while both feet roll on their toes' (heels') rounded ends without
    slipping: the filter's velocity follows the base, because the point at rest is where that
    end touches the ground, not the sole point (which moves at 3 cm/s here)."""
    rng = np.random.default_rng(7)
    # Ankle pitch and its rate (rad/s, well below the 1 rad/s spin limit): a positive pitch
    # puts the toe down, a negative one the heel; each rolls further onto its end.
    pitch, rate, x_end = (0.2, 0.5, robot.toe_m) if end == "toe" else (-0.2, -0.5,
                                                                          -robot.heel_m)
    dt = 0.002
    q = STAND_Q.copy()
    q[[4, 9]] += pitch
    p_site, R_foot = foot_pose(robot.legs[0], q[:5])
    estimator = StateEstimator(robot)
    estimator.reset([0.0, 0.0, -p_site[2] - _lowest_sole_point_z(robot, R_foot)])
    errors = []
    for tick in range(400):
        # The base level, the foot's end rolling: its centre stays r above the ground and
        # advances by the arc rolled, r times the pitch turned; the base is where the
        # kinematics put it from that centre, its velocity the finite difference.
        q_now = q.copy()
        q_now[[4, 9]] += rate * tick * dt
        q_next = q.copy()
        q_next[[4, 9]] += rate * (tick + 1) * dt
        base = []
        for k, q_k in enumerate((q_now, q_next)):
            p, R = foot_pose(robot.legs[0], q_k[:5])
            r = robot.sole_radius_m
            centre = np.array([r * rate * (tick + k) * dt, 0.0, r])
            base.append(centre - (p + R @ np.array([x_end, 0.0, r])))
        v_true = (base[1] - base[0]) / dt
        reading = _standing_reading(rng)
        reading.q_rad[:] = q_now
        reading.qd_radps[[4, 9]] = rate
        estimate = estimator.step(reading, (True, True), dt)
        if tick > 200:
            errors.append(estimate.v_base_world_mps - v_true)
    assert np.linalg.norm(v_true) > 0.02  # the base does move
    assert np.abs(np.mean(errors, axis=0)).max() < 3e-3


def test_a_spike_in_an_encoder_is_rejected(robot) -> None:
    rng = np.random.default_rng(1)
    estimator = StateEstimator(robot)
    estimator.reset([0, 0, _base_height(robot)])
    for _ in range(200):
        estimator.step(_standing_reading(rng), (True, True), 0.002)
    before = estimator.estimate.p_base_world_m.copy()
    spiked = _standing_reading(rng)
    spiked.q_rad[3] += 0.5  # right knee
    estimate = estimator.step(spiked, (True, True), 0.002)
    assert "spike_rejected" in estimator.flags and int(estimate.flags[0]) & SPIKE_REJECTED
    # nor does the spiked leg's sole, posed by the same reading, say where the ground is
    assert not int(estimate.flags[0]) & GROUND_MISMATCH
    assert np.abs(estimate.p_base_world_m - before).max() < 1e-3


@pytest.mark.parametrize("step_m", [0.05, -0.05, 0.3])
def test_ground_off_the_model_is_taken_at_a_bounded_weight_not_locked_out(robot,
                                                                         step_m: float) -> None:
    """Standing on ground ``step_m`` above the filter's ``ground_height_m`` (a step up or
    down, started there or walked onto): the ground measurement fails the gate (5 cm against a
    standard deviation of about 6 mm). Dropped, as a spike is, it would stay dropped for
    seconds (until the feet's drift widened the gate) and the height would hold the error;
    bounded, the base
    settles at its height above the ground it stands on, at a rate no faster than a
    measurement on the gate would move it."""
    rng = np.random.default_rng(4)
    estimator = StateEstimator(robot)
    height = _base_height(robot)
    # feet anchored step_m above the model, the height known to 2 mm (as after standing)
    estimator.reset([0.0, 0.0, height + step_m], position_std_m=0.002)
    first = estimator.step(_standing_reading(rng), (True, True), 0.002)
    assert int(first.flags[0]) & GROUND_MISMATCH and "ground_mismatch" in estimator.flags
    assert not int(first.flags[0]) & SPIKE_REJECTED  # the kinematics agree with themselves
    moved = abs(first.p_base_world_m[2] - (height + step_m))
    # Less than a measurement on the gate: gate sigmas of the base's 2 mm, from each foot.
    assert 0.0 < moved < 2 * 6.0 * 0.002
    for _ in range(1500):  # 3 s
        estimate = estimator.step(_standing_reading(rng), (True, True), 0.002)
    np.testing.assert_allclose(estimate.p_base_world_m[2], height, atol=2e-3)
    np.testing.assert_allclose(estimate.p_foot_world_m[:, 2], 0.0, atol=2e-3)
    assert estimator.flags == []  # inside the gate again
    assert np.all(np.isfinite(estimate.std))


def test_non_finite_encoders_drop_that_leg_and_the_output_stays_finite(robot) -> None:
    rng = np.random.default_rng(2)
    estimator = StateEstimator(robot)
    estimator.reset([0, 0, _base_height(robot)])
    reading = _standing_reading(rng)
    reading.q_rad[7] = np.nan
    estimate = estimator.step(reading, (True, True), 0.002)
    assert int(estimate.flags[0]) & ENCODER_REJECTED
    for field in estimate:
        assert np.isfinite(field).all()


def test_a_bad_imu_is_held_then_fails(robot) -> None:
    rng = np.random.default_rng(3)
    config = EstimatorConfig(max_bad_imu_ticks=5)
    estimator = StateEstimator(robot, config)
    estimator.reset([0, 0, _base_height(robot)])
    for _ in range(50):
        estimator.step(_standing_reading(rng), (True, True), 0.002)
    dropped = _standing_reading(rng)
    dropped.gyro_body_radps[1] = np.nan
    for _ in range(5):  # NaN samples (a dropped packet): held, flagged, never NaN out
        estimate = estimator.step(dropped, (True, True), 0.002)
        assert "imu_held" in estimator.flags
        assert np.isfinite(estimate.v_base_world_mps).all()
    estimator.step(_standing_reading(rng), (True, True), 0.002)  # a good one resets the count
    assert "imu_held" not in estimator.flags
    with pytest.raises(wbc.SensorFailure, match="IMU"):
        for _ in range(6):
            estimator.step(dropped, (True, True), 0.002)


def test_a_frozen_imu_is_detected(robot) -> None:
    rng = np.random.default_rng(4)
    estimator = StateEstimator(robot, EstimatorConfig(frozen_ticks=10, max_bad_imu_ticks=20))
    estimator.reset([0, 0, _base_height(robot)])
    frozen = _standing_reading(rng)
    flags = []
    with pytest.raises(wbc.SensorFailure):
        for _ in range(100):
            flags.append(int(estimator.step(frozen, (True, True), 0.002).flags[0]) & IMU_HELD)
    assert flags[:10] == [0] * 10 and all(flags[10:])  # frozen from the 10th repeat on


def test_the_compiled_kernel_is_its_source(robot) -> None:
    """estimator_step against its py_func on the same sequence (standing, a swing, a spike)."""
    rng = np.random.default_rng(5)
    config, record = EstimatorConfig(), robot.record()
    memories, estimates = [new_memory(), new_memory()], [new_estimate(), new_estimate()]
    for memory in memories:
        memory.x[2] = _base_height(robot)
        memory.last_raw[:] = np.nan
    for tick in range(300):
        reading = _standing_reading(rng)
        contact = np.array([1.0, 0.0 if 100 <= tick < 150 else 1.0])
        if tick == 200:
            reading.q_rad[2] += 0.3
        for memory, estimate, step in zip(memories, estimates,
                                          (estimator_step, estimator_step.py_func), strict=True):
            assert step(config, record, memory, reading, contact, 0.002, estimate) == 1
    for a, b in zip(estimates[0], estimates[1], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(("field", "value"), [("gate_sigma", 0.0), ("foot_height_m", np.nan),
                                              ("max_bad_imu_ticks", 0), ("frozen_ticks", 2.5)])
def test_bad_configuration_names_the_field(robot, field: str, value: float) -> None:
    with pytest.raises(wbc.InvalidInput, match=field):
        StateEstimator(robot, EstimatorConfig()._replace(**{field: value}))


def _solvers_compiled() -> list[str]:
    from wbc.solvers import daqp_c

    return ["native"] + (["daqp"] if daqp_c.AVAILABLE else [])


@pytest.mark.parametrize("solver", _solvers_compiled())
def test_the_one_call_robot_tick_is_the_estimator_then_the_controller(robot,
                                                                      solver: str) -> None:
    """EstimatedController (one compiled call) against StateEstimator.step, write_state and
    LocomotionController.step called one after the other: the same torques and estimates,
    bit for bit, over a second of stepping in place (swings included); with either compiled
    QP solver."""
    import dataclasses

    from wbc.estimation import EstimatedController
    from wbc.locomotion import LocomotionController, command_from_action, default_wbc_config
    from wbc.locomotion.records import State

    rng = np.random.default_rng(6)
    config = dataclasses.replace(default_wbc_config(robot), solver=solver)
    pairs = []
    for _ in range(2):
        estimator, controller = StateEstimator(robot), LocomotionController(robot, config)
        estimator.reset([0, 0, _base_height(robot)])
        pairs.append((estimator, controller))
    one_call = EstimatedController(*pairs[0])
    estimator, controller = pairs[1]
    state = State(*(np.array(field) for field in one_call.state))
    state.foot_contact[:] = 1.0  # the contact both estimators get (the one call copies it)
    command = command_from_action(np.zeros(11), np.zeros(3))  # stepping in place
    reading = _standing_reading(rng)
    swings = 0
    for _ in range(500):
        fresh = _standing_reading(rng)
        for mine, new in zip(reading, fresh, strict=True):
            mine[...] = new
        torque = one_call.step(reading, (True, True), command, 0.002).copy()
        estimator.step(reading, (True, True), 0.002)
        estimator.write_state(reading, state)
        expected = controller.step(state, command, 0.002)
        np.testing.assert_array_equal(torque, expected)
        np.testing.assert_array_equal(one_call.estimator.estimate.v_com_world_mps,
                                      estimator.estimate.v_com_world_mps)
        swings += not all(controller.contact)
    assert swings > 100


def test_the_one_call_robot_tick_refuses_a_solver_run_from_python(robot) -> None:
    import dataclasses

    from wbc.estimation import EstimatedController
    from wbc.locomotion import LocomotionController, default_wbc_config

    config = dataclasses.replace(default_wbc_config(robot), solver="daqp",
                                 solver_options={"iter_limit": 100})
    controller = LocomotionController(robot, config)
    assert not controller.compiled
    with pytest.raises(wbc.InvalidInput, match="compiled solver"):
        EstimatedController(StateEstimator(robot), controller)


def test_the_sole_radius_may_be_zero_but_not_negative(robot) -> None:
    """A sharp line foot (radius 0) stands on its toe's or heel's edge; a negative radius is
    a mistake."""
    import dataclasses

    sharp = dataclasses.replace(robot, sole_radius_m=0.0)
    q = STAND_Q.copy()
    q[[4, 9]] += 0.3
    p_site, R_foot = foot_pose(sharp.legs[0], q[:5])
    estimator = StateEstimator(sharp)
    height = -p_site[2] - _lowest_sole_point_z(sharp, R_foot)
    estimator.reset([0.0, 0.0, height + 0.01])
    rng = np.random.default_rng(8)
    for _ in range(1500):
        reading = _standing_reading(rng)
        reading.q_rad[:] = q
        estimate = estimator.step(reading, (True, True), 0.002)
    assert estimate.p_base_world_m[2] == pytest.approx(height, abs=1e-3)
    with pytest.raises(wbc.InvalidInput, match="sole_radius_m"):
        dataclasses.replace(robot, sole_radius_m=-0.01)
