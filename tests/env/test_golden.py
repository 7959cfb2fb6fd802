"""The default path against its golden recordings (``tests/env/golden.py``).

Two checks of different strength:

- every recorded tick, replayed from the recorded state (``qpos``, ``qvel``, the action layer's
  memory and command), sends the recorded torques to within 1e-9 N m: this holds whatever the
  code's layout, and whatever round-off a rewrite changes, because no trajectory is integrated;
- whole scenarios (stand, stepping in place, the shipped policy walking, a walk with frequent
  pushes, a rough-ground walk on estimated state) reproduce the recorded observations, rewards
  and ``qpos`` to round-off (:data:`TOLERANCE`), wherever MuJoCo's physics reproduce the
  recording's (the scenario's physics probe, ``golden.physics_probe``).
"""

from __future__ import annotations

import golden
import mujoco
import numpy as np
import pytest

from wbc.locomotion import Command, State

pytestmark = pytest.mark.skipif(not golden.GOLDEN.is_file(), reason="no golden recording")


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    with np.load(golden.GOLDEN) as data:
        return {key: data[key] for key in data.files}


def _load_tick(env, recorded: dict[str, np.ndarray], name: str, i: int) -> Command:
    """Put the environment's simulator and action layer into recorded tick ``i``'s state and
    return the command to run it with."""
    d = env.data
    d.qpos[:] = recorded[f"{name}/tick_qpos"][i]
    d.qvel[:] = recorded[f"{name}/tick_qvel"][i]
    mujoco.mj_forward(env.model, d)
    memory = env.controller.memory
    memory.heading_rad[0] = recorded[f"{name}/tick_heading"][i]
    memory.phase[0] = recorded[f"{name}/tick_phase"][i]
    memory.was_stance[:] = recorded[f"{name}/tick_was_stance"][i]
    memory.liftoff_world_m[:] = recorded[f"{name}/tick_liftoff"][i]
    memory.u_prev[:] = recorded[f"{name}/tick_u_prev"][i]
    memory.ground_z_m[:] = recorded[f"{name}/tick_ground"][i]
    env.state.foot_contact[:] = recorded[f"{name}/tick_foot_contact"][i]
    if env.state_source == "estimated":  # the estimate the tick ran on, as recorded
        for field in State._fields:
            getattr(env.state, field)[...] = recorded[f"{name}/tick_state_{field}"][i]
    c = recorded[f"{name}/tick_command"][i]
    return Command(a_com_feedforward_mps2=c[0:3].copy(), roll_rad=c[3], pitch_rad=c[4],
                   yaw_offset_rad=c[5], period_s=c[6], duty=c[7],
                   foothold_offset_m=c[8:10].copy(), swing_height_m=c[10],
                   velocity_command=c[11:14].copy())


@pytest.mark.parametrize("name", list(golden.SCENARIOS))
def test_every_recorded_tick_replays_to_its_torques(recorded, name: str) -> None:
    kwargs, _, seed, _ = golden.SCENARIOS[name]
    env = golden.make_env(kwargs)
    env.reset(seed=seed)  # the episode's randomized model (mass, friction, motors)
    expected = recorded[f"{name}/tick_torque"]
    worst = 0.0
    swing_ticks = 0
    for i in range(expected.shape[0]):
        command = _load_tick(env, recorded, name, i)
        torque = env.controller.step(env.state, command, env.control_dt)
        worst = max(worst, float(np.abs(torque - expected[i]).max()))
        swing_ticks += not all(env.controller.contact)
    env.close()
    assert worst <= 1e-9, f"{name}: largest torque difference {worst:.3g} N m"
    if name != "stand":
        assert swing_ticks > 100  # the replay covers swing phases, not only double support


#: How far a scenario may drift from its recording. The recordings were made with the soles'
#: positions and Jacobians from MuJoCo (``site_xpos``, ``xanchor``, ``xaxis``); the action layer
#: now computes them from the encoders with ``wbc.kinematics``, which changes their round-off
#: (1e-16 m), and a walk integrates it: measured 6e-14 to 1e-13 in ``qpos`` and rewards after
#: 3-4 s. A change of behaviour moves them by orders of magnitude more.
TOLERANCE = {"qpos": 1e-10, "observation": 1e-6, "reward": 1e-10}


def _skip_unless_the_physics_reproduce(recorded: dict[str, np.ndarray], name: str) -> None:
    """Fail if the scenario's reset differs from its recording (the project's own code);
    skip if MuJoCo's physics from it differ on another MuJoCo or CPU; fail if they differ on
    the recording's own."""
    made, probe = golden.physics_probe(name)
    # 1e-6: a float32 height-field sample's last bit (6e-8) may go either way on another
    # CPU's numpy; a changed terrain, randomization or pose moves these by orders more.
    np.testing.assert_allclose(made, recorded[f"{name}/reset"], rtol=0.0, atol=1e-6,
                               err_msg=f"{name}: the reset (pose, randomization, terrain)")
    difference = float(np.abs(probe - recorded[f"{name}/physics_probe"]).max())
    if difference <= golden.probe_tolerance(name):
        return
    here, there = golden.machine(), str(recorded[f"{name}/machine"])
    assert here != there, (f"{name}: the physics probe differs by {difference:.2g} on the "
                           f"recording's own machine ({here})")
    pytest.skip(f"{name}: {here} integrates the scenario's ground differently from the "
                f"recording's {there} (the physics probe differs by {difference:.2g} in qpos): "
                "its trajectory cannot be compared here; the tick replays still run")


@pytest.mark.parametrize("name", list(golden.SCENARIOS))
def test_scenarios_reproduce_their_recorded_trajectories(recorded, name: str) -> None:
    if f"{name}/physics_probe" in recorded:
        _skip_unless_the_physics_reproduce(recorded, name)
    result = golden.run(name)
    for key, tolerance in TOLERANCE.items():
        np.testing.assert_allclose(result[key], recorded[f"{name}/{key}"], rtol=0.0,
                                   atol=tolerance, err_msg=key)
