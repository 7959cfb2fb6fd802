"""Golden trajectories of the default (compiled, ``native``) path: the scenarios and a recorder.

The action layer is being rewritten (one source, in ``wbc.locomotion``). These recordings pin what
the environment did before: ``python tests/env/golden.py`` writes ``tests/env/golden.npz``
(commit it only when a change of behaviour is intended), and ``tests/env/test_golden.py`` holds
the code of the day to it:

- per policy step: observation, reward and ``qpos``;
- per control tick (the first :data:`TICKS_RECORDED`): the controller's inputs (``qpos``,
  ``qvel``, its memory by name, the command by name) and the torque it sent, so a tick can be
  replayed from the same state whatever the code's internal layout. (A lift-off point is
  recorded as it stands in memory; before a leg's first swing it is never read.)

Scenarios are built from :class:`bonnie_env.BonnieEnv` and explicit keyword arguments (not
registered ids), so a renamed or re-versioned id does not change them.

A whole trajectory integrates MuJoCo, whose round-off is its own build's and CPU's (4.1 added
SIMD kernels, AVX/FMA and scalar): a rough-ground walk recorded on one machine parted from its
replay on another (an AMD EPYC VM) by 6e-6 in ``qpos`` after one policy step, with the same
code, while the flat-ground scenarios reproduced to 1e-13. So each scenario also records a
physics probe (:func:`physics_probe`: the robot collapsing under zero torque, no controller at
all), and the trajectory test compares a scenario only where the probe reproduces
(:func:`probe_tolerance`). The tick replays do not integrate and run everywhere.

``python tests/env/golden.py [name ...]`` records the named scenarios (all without names), each
with its probe and the machine it was recorded on, keeping the other scenarios' recordings.
(The v1 scenarios were recorded before probes existed: they are compared everywhere, and have
reproduced to 1e-13 on every machine tried.)
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

GOLDEN = Path(__file__).with_name("golden.npz")
#: Ticks (of 2 ms) of each scenario whose inputs and torques are recorded.
TICKS_RECORDED = 600
#: Memory fields of the action layer recorded before each tick (the tick's inputs), by name.
MEMORY_FIELDS = ("heading", "phase", "was_stance", "liftoff", "u_prev", "ground")
#: The command fields, by name, in the order they are stored.
COMMAND_FIELDS = ("a_com_feedforward_mps2", "roll_rad", "pitch_rad", "yaw_offset_rad",
                  "period_s", "duty", "foothold_offset_m", "swing_height_m", "velocity_command")

_WALK = {"push_interval_s": (4.0, 8.0), "push_impulse_ns": 2.0, "friction_range": (0.7, 1.2),
         "mass_scale_range": (0.9, 1.1), "motor_strength_range": (0.9, 1.1),
         "observation_noise": 1.0}


def _v1(kwargs: dict[str, Any]) -> dict[str, Any]:
    """A scenario of the v1 environments (their action layer's gains)."""
    from bonnie_env.env import V1_GAINS

    return {**kwargs, "gains": V1_GAINS, "state_source": "true"}

#: name -> (env keyword arguments, policy, seed, policy steps).
SCENARIOS: dict[str, tuple[dict[str, Any], str, int, int]] = {
    "stand": (_v1({"stand_only": True}), "stand", 0, 150),
    "step": (_v1({"stand_only": True}), "step", 1, 150),
    "policy_walk": (_v1(_WALK), "shipped", 2, 200),
    "pushed_walk": (_v1({**_WALK, "push_interval_s": (0.5, 1.0)}), "walk", 3, 150),
    # v2: estimated state, rough ground, the ground features of the action layer.
    "rough_walk": ({"terrain": "rough", "push_interval_s": (1.0, 2.0), "push_impulse_ns": 2.0},
                   "walk", 8, 150),
}


def make_policy(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """``observation -> action`` for a scenario's policy: a scripted gait or the shipped one."""
    if name == "shipped":
        from bonnie_env.robot import model_dir
        from wbc.locomotion.onnx_policy import OnnxPolicy

        onnx = OnnxPolicy(str(model_dir() / "policies" / "walk_v1" / "policy.onnx"))
        return lambda observation: onnx.predict(observation)[0]
    from bonnie_env.scripted import ScriptedController

    scripted = ScriptedController(name)  # type: ignore[arg-type]
    return lambda observation: scripted.predict(observation)[0]


def make_env(kwargs: dict[str, Any]) -> Any:
    """The scenario's environment (unwrapped: no time limit is reached in a scenario)."""
    from bonnie_env.env import BonnieEnv

    return BonnieEnv(**kwargs)


def run(name: str, on_env: Callable[[Any], None] | None = None) -> dict[str, np.ndarray]:
    """Run scenario ``name``; ``on_env(env)`` is called once the environment is built."""
    kwargs, policy_name, seed, steps = SCENARIOS[name]
    env = make_env(kwargs)
    if on_env is not None:
        on_env(env)
    policy = make_policy(policy_name)
    observation, _ = env.reset(seed=seed)
    observations, rewards, qpos = [observation], [], [env.data.qpos.copy()]
    for _ in range(steps):
        observation, reward, terminated, _, _ = env.step(policy(observation))
        observations.append(observation)
        rewards.append(reward)
        qpos.append(env.data.qpos.copy())
        if terminated:
            raise RuntimeError(f"golden scenario {name} fell")
    env.close()
    return {"observation": np.array(observations), "reward": np.array(rewards),
            "qpos": np.array(qpos)}


#: Physics steps of :func:`physics_probe`.
PROBE_STEPS = 300


def probe_tolerance(name: str) -> float:
    """How far scenario ``name``'s physics probe may differ from its recording (m and rad of
    ``qpos``) for its trajectory to be comparable: round-off for the simulator's own state, but
    nothing on estimated state, whose 14-bit encoders turn any difference that crosses one of
    their steps into a 4e-4 rad reading."""
    kwargs = SCENARIOS[name][0]
    return 0.0 if kwargs.get("state_source", "estimated") == "estimated" else 1e-10


def physics_probe(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Scenario ``name``'s reset and MuJoCo's physics from it, apart.

    Returns what the reset made, which is the project's own arithmetic and must reproduce
    everywhere (the reset ``qpos``, the randomized masses, foot frictions and motor gears, and
    every 16th sample of the height field in each direction), and ``qpos`` after
    :data:`PROBE_STEPS` bare ``mj_step`` calls from there with zero torques: the robot
    collapsing onto the scenario's ground (feet, knees and trunk in contact), MuJoCo alone.
    """
    import mujoco

    kwargs, _, seed, _ = SCENARIOS[name]
    env = make_env(kwargs)
    env.reset(seed=seed)
    m = env.model
    field = np.zeros(0)
    if env.terrain.hfield_id is not None:
        h = env.terrain.hfield_id
        n = int(m.hfield_nrow[h])
        start = int(m.hfield_adr[h])
        field = m.hfield_data[start:start + n * n].reshape(n, n)[::16, ::16].ravel()
    made = np.concatenate([env.data.qpos, m.body_mass, m.geom_friction[:, 0],
                           m.actuator_gear[:, 0], field])
    env.data.ctrl[:] = 0.0
    for _ in range(PROBE_STEPS):
        mujoco.mj_step(m, env.data)
    qpos = env.data.qpos.copy()
    env.close()
    return made, qpos


def machine() -> str:
    """The MuJoCo version and the CPU model this runs on: where both are a recording's, its
    physics probe must reproduce bit for bit."""
    import platform

    import mujoco

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as info:
            cpu = next(line.split(":", 1)[1].strip() for line in info
                       if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"mujoco {mujoco.__version__} on {cpu}"


def record(names: tuple[str, ...] = tuple(SCENARIOS)) -> dict[str, np.ndarray]:
    """The scenarios ``names`` on today's code, with the first ticks' inputs and torques."""
    from wbc.locomotion import State

    out: dict[str, np.ndarray] = {}
    for name in names:
        ticks: list[dict[str, np.ndarray]] = []

        def one_tick_at_a_time(env: Any, _ticks: list = ticks) -> None:
            # The same compiled loop, one tick per call: identical arithmetic, and the state
            # before each tick (after mj_step1, which leaves qpos and qvel as they are) is
            # observable. (A test tool may reach into the environment; nothing else does.)
            original = env._compiled_loop

            def loop(context, tick, count, command, estimation, draws):
                done = 0
                for _ in range(count):
                    memory = env.controller.memory
                    keep = len(_ticks) < TICKS_RECORDED
                    if keep:
                        entry = {"qpos": env.data.qpos.copy(), "qvel": env.data.qvel.copy(),
                                 "command": np.concatenate([np.ravel(field) for field in
                                                            command]),
                                 **{f: np.array(getattr(memory, m)) for f, m in _MEMORY.items()}}
                    code, ran = original(context, tick, 1, command, estimation,
                                         None if draws is None else draws[done:])
                    if keep:
                        entry["torque"] = env.data.ctrl.copy()
                        # As the loop sensed it at the start of the tick.
                        entry["foot_contact"] = env.state.foot_contact.copy()
                        if env.state_source == "estimated":
                            # The estimate the tick ran on (its own buffers, not views of the
                            # simulation, which has stepped on since).
                            for field in State._fields:
                                entry[f"state_{field}"] = getattr(env.state, field).copy()
                        _ticks.append(entry)
                    done += ran
                    if code != 1:
                        return code, done
                return 1, done

            env._compiled_loop = loop

        result = run(name, one_tick_at_a_time)
        for key, value in result.items():
            out[f"{name}/{key}"] = value
        state_keys = [key for key in ticks[0] if key.startswith("state_")]
        for key in ("qpos", "qvel", "command", "torque", "foot_contact", *_MEMORY, *state_keys):
            values = np.array([t[key] for t in ticks])
            out[f"{name}/tick_{key}"] = values[:, 0] if key in ("heading", "phase") else values
    return out


#: Recorded memory field -> the field of ``wbc.locomotion.Memory`` it is.
_MEMORY = {"heading": "heading_rad", "phase": "phase", "was_stance": "was_stance",
           "liftoff": "liftoff_world_m", "u_prev": "u_prev", "ground": "ground_z_m"}


if __name__ == "__main__":
    import sys

    names = tuple(sys.argv[1:]) or tuple(SCENARIOS)
    unknown = set(names) - set(SCENARIOS)
    if unknown:
        raise SystemExit(f"unknown scenarios {sorted(unknown)}; known: {sorted(SCENARIOS)}")
    data = {}
    if GOLDEN.is_file():
        with np.load(GOLDEN) as kept:
            data = {key: kept[key] for key in kept.files if key.split("/")[0] not in names}
    data.update(record(names))
    for name in names:  # a probe belongs with the trajectory recorded beside it
        made, probe = physics_probe(name)
        data[f"{name}/reset"], data[f"{name}/physics_probe"] = made, probe
        data[f"{name}/machine"] = np.array(machine())
    np.savez_compressed(GOLDEN, **data)
    print(f"wrote {GOLDEN} ({GOLDEN.stat().st_size / 1e6:.2f} MB, {len(data)} arrays)")
