"""The compiled readout (``bonnie_env.readout``) against the functions it wraps, called apart.

The environment reads its observation and the reward's measurements through one StructRef;
here the same quantities come from :func:`wbc.locomotion.observation.observe_from_tuples` (the
robot-side runner's call, compiled) and from :func:`bonnie_env.rewards.measure`'s uncompiled
``py_func``, on states of a walk on rough ground with estimated state (where the action layer's
state and the simulator's differ).
"""

from __future__ import annotations

import numpy as np

from bonnie_env import readout, rewards
from bonnie_env.env import BonnieEnv
from bonnie_env.scripted import ScriptedController
from wbc.locomotion.observation import OBSERVATION_SIZE, observe_from_tuples
from wbc.locomotion.records import RobotRecord, State


def test_the_readout_matches_the_observation_and_the_measurement_called_apart() -> None:
    env = BonnieEnv(terrain="rough", observation_noise=0.0)
    observation, _ = env.reset(seed=4)
    policy = ScriptedController("walk")
    compared = 0
    for step in range(60):
        observation, _, terminated, _, _ = env.step(policy.predict(observation)[0])
        assert not terminated
        if step % 10:
            continue
        memory = env.controller.memory
        heading, phase = float(memory.heading_rad[0]), float(memory.phase[0])
        ground = env.controller.ground_height_m
        mine = np.full(OBSERVATION_SIZE, np.nan)
        assert env._read_observation(heading, phase, ground, mine) == OBSERVATION_SIZE
        contact = (env.robot.foot_contact_forces() > rewards.CONTACT_THRESHOLD_N).astype(float)
        np.testing.assert_array_equal(env._foot_contact, contact)
        theirs = np.full(OBSERVATION_SIZE, np.nan)
        observe_from_tuples(env._robot_tuple, env._state_tuple, env.description.q_stand_rad,
                            contact, heading, phase, ground, env.commands.current,
                            env._last_action, np.zeros((2, 3)), np.zeros((2, 6, 5)), theirs)
        np.testing.assert_array_equal(mine, theirs)
        np.testing.assert_array_equal(mine.astype(np.float32), observation)  # no noise here

        slip = readout.measure_in(env._readout, heading)
        velocity, gravity = np.zeros(3), np.zeros(3)
        reference = rewards.measure.py_func(
            RobotRecord(*env._robot_tuple), State(*env._true_state_tuple), heading, contact,
            np.zeros((2, 3)), np.zeros((2, 6, 5)), velocity, gravity)
        np.testing.assert_allclose(env._velocity_heading, velocity, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(env._gravity_body, gravity, rtol=0.0, atol=1e-12)
        assert abs(slip - reference) <= 1e-12
        # Estimated state: the observation is not the simulator's truth.
        assert not np.array_equal(env.state.v_com_world_mps, env._true_state.v_com_world_mps)
        compared += 1
    assert compared == 6
