"""The state estimator in the simulator: the IMU and encoders of the MJCF, a pushed scripted
walk, against the simulator's own base and CoM."""

from __future__ import annotations

import numpy as np

from bonnie_env.env import V1_GAINS, BonnieEnv
from bonnie_env.scripted import ScriptedController
from wbc.estimation import StateEstimator, new_reading


def test_the_estimator_tracks_a_pushed_walk_from_exact_sensors() -> None:
    """Exact IMU and encoders, contact from the soles' touch sensors: the filter alone. Measured
    (seed 1, 10 s, 2 N s pushes every 1-2 s): CoM velocity RMSE 0.014, 0.013, 0.019 m/s (x, y,
    z), CoM height RMSE 3 mm."""
    # The v1 scenario the figures were measured on (privileged state for the controller, its
    # gains): the filter under test runs beside it.
    env = BonnieEnv(push_interval_s=(1.0, 2.0), push_impulse_ns=2.0, compiled_loop=False,
                    state_source="true", gains=V1_GAINS)
    obs, _ = env.reset(seed=1)
    m, d, robot = env.model, env.data, env.robot
    estimator = StateEstimator(env.description)
    estimator.reset(d.qpos[0:3].copy())
    reading = new_reading()
    accel = slice(m.sensor("imu_acc").adr[0], m.sensor("imu_acc").adr[0] + 3)
    errors, step = [], env.controller.step

    def estimate_then_control(state, command, dt_s):
        reading.R_body_to_world[:] = d.xmat[robot.base_body].reshape(3, 3)
        reading.gyro_body_radps[:] = d.qvel[3:6]
        reading.accel_body_mps2[:] = d.sensordata[accel]
        reading.q_rad[:] = d.qpos[7:17]
        reading.qd_radps[:] = d.qvel[6:16]
        estimate = estimator.step(reading, robot.foot_contact_forces() > 20.0, dt_s)
        errors.append(np.concatenate([estimate.v_com_world_mps - robot.com_velocity(),
                                      estimate.p_com_world_m - robot.com_position()]))
        return step(state, command, dt_s)

    env.controller.step = estimate_then_control
    policy = ScriptedController("walk")
    for _ in range(500):
        obs, _, terminated, _, _ = env.step(policy.predict(obs)[0])
        assert not terminated
    errors = np.array(errors)
    assert np.isfinite(errors).all()
    rmse = np.sqrt((errors ** 2).mean(axis=0))
    assert (rmse[:3] < 0.03).all(), rmse[:3]  # m/s
    assert rmse[5] < 0.006, rmse[5]  # CoM height, m
