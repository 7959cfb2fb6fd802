"""The robot-side runner (``wbc.deploy.PolicyRunner``) against the environment it stands in for:
fed the environment's own sensor samples, it sends the same torques and sees the same
observations, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from bonnie_env import loop
from bonnie_env.env import BonnieEnv
from bonnie_env.robot import model_dir
from bonnie_env.scripted import ScriptedController
from wbc.deploy import PolicyRunner, RobotSample
from wbc.locomotion import State


def _recording_env(**kwargs):
    """An estimated-state env on its Python loop that records, per tick, the sensor reading
    and contact its estimator saw and the torques it sent."""
    env = BonnieEnv(state_source="estimated", compiled_loop=False, **kwargs)
    ticks: list[tuple] = []
    original_estimate, original_step = loop.estimate_state, env.controller.step

    def estimate_state(estimation, draws, robot, dt_s, state):
        code = original_estimate(estimation, draws, robot, dt_s, state)
        fields = loop.Estimation(*estimation)
        reading, contact = fields.reading, fields.contact
        ticks.append(([np.array(a) for a in reading], contact.copy()))
        return code

    def step(state, command, dt_s):
        torque = original_step(state, command, dt_s)
        ticks[-1] = (*ticks[-1], torque.copy())
        return torque

    env.controller.step = step  # type: ignore[method-assign]
    return env, ticks, estimate_state


class _ObservationDriven:
    """A deterministic policy: ``base`` moved by up to 0.2 by the observation's first entries
    (both sides see the same observations, so both get the same actions)."""

    def __init__(self, base: np.ndarray) -> None:
        self.base = np.asarray(base, dtype=np.float32)

    def predict(self, observation: np.ndarray, **kwargs: object) -> tuple[np.ndarray, None]:
        moved = self.base + 0.2 * np.tanh(3.0 * observation[: self.base.size])
        return np.clip(moved, -1.0, 1.0).astype(np.float32), None


def _shipped_policy(layer: str):
    """The shipped policy (``models/policies/*/policy.onnx``) trained on ``layer``, the newest
    current one first (``walk`` sorts before the older ``walk_v*``), or None where none was."""
    from wbc.locomotion.onnx_policy import OnnxPolicy

    for onnx in sorted((model_dir() / "policies").glob("*/policy.onnx")):
        policy = OnnxPolicy(onnx)
        if policy.action_layer == layer:
            return policy
    return None


@pytest.mark.parametrize(("ramp", "layer"), [(False, "v2"), (True, "v2"), (True, "v3"),
                                             (True, "v4"), (True, "v5")])
def test_the_runner_sends_the_envs_torques_and_sees_its_observations(monkeypatch, ramp: bool,
                                                                     layer: str) -> None:
    """For each action layer a shipped policy was trained on (v3 and v4 share another action space,
    which both sides build from its name); where none was, the scripted walker's action moved
    by the observation drives it."""
    pytest.importorskip("onnxruntime")

    policy = _shipped_policy(layer) or _ObservationDriven(ScriptedController("walk", layer).action)
    if layer in ("v2", "v3", "v4"):  # shipped: walk_v2, walk_v3, walk_v4 and walk
        assert policy.__class__.__name__ == "OnnxPolicy"
    env, ticks, estimate_state = _recording_env(friction_range=(0.7, 1.2),
                                                mass_scale_range=(0.9, 1.1),
                                                action_layer=layer)
    monkeypatch.setattr(loop, "estimate_state", estimate_state)
    runner = PolicyRunner(env.description, policy, action_layer=layer)
    first, later = np.array([0.4, 0.0, 0.0]), np.array([0.3, 0.1, 0.4])
    observation, _ = env.reset(seed=3, options={"command": first})
    runner.reset(env.data.qpos[0:3].copy(),
                 start=State(*(np.array(field) for field in env.state)),
                 velocity_command=first)
    if ramp:
        env.set_command(later, ramp=True)
        runner.set_velocity_command(later, ramp=True)
    sample = RobotSample()
    worst_torque = worst_observation = 0.0
    swing = 0
    for step in range(30):  # 300 ticks
        env_observation = observation
        ticks.clear()
        observation, _, terminated, _, _ = env.step(policy.predict(observation)[0])
        assert not terminated and len(ticks) == env.n_control
        for k, (reading, contact, torque) in enumerate(ticks):
            for mine, theirs in zip(sample.reading, reading, strict=True):
                mine[...] = theirs
            sample.contact = (bool(contact[0]), bool(contact[1]))
            sample.time_s = (step * env.n_control + k) * env.control_dt
            mine = runner.step(sample)
            worst_torque = max(worst_torque, float(np.abs(mine - torque).max()))
            swing += not all(sample.contact)
            if k == 0:
                worst_observation = max(worst_observation, float(np.abs(
                    runner.observation.astype(np.float32) - env_observation).max()))
    assert worst_torque == 0.0, worst_torque
    assert worst_observation == 0.0, worst_observation
    assert swing > 20  # the feet stepped: swing phases, not only double support
    if ramp:  # the command ramped as the env's did, and both reached the new one
        np.testing.assert_array_equal(runner.velocity.current, env.commands.current)
        assert not np.array_equal(runner.velocity.current, first)


def test_a_runner_that_diverges_is_seen() -> None:
    """The comparison above can fail: a runner started with another heading sends other
    torques on the same samples."""
    pytest.importorskip("onnxruntime")
    from wbc.locomotion.onnx_policy import OnnxPolicy

    policy = OnnxPolicy(model_dir() / "policies" / "walk_v1" / "policy.onnx")
    env = BonnieEnv(state_source="estimated")
    env.reset(seed=0)
    a, b = PolicyRunner(env.description, policy), PolicyRunner(env.description, policy)
    sample = RobotSample()
    sample.reading.q_rad[:] = env.description.q_stand_rad
    for runner, command in ((a, (0.0, 0.0, 0.0)), (b, (0.5, 0.0, 0.0))):
        runner.reset(env.data.qpos[0:3].copy(), velocity_command=command)
    diff = max(float(np.abs(a.step(sample).copy() - b.step(sample)).max()) for _ in range(20))
    assert diff > 1e-3
