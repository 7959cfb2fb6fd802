"""What a newcomer meets first: headless rendering without settings, a hint naming the missing
extra, the registered versions (v0 points to v1) and Gymnasium's ``dt``."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from bonnie_env.headless import choose_gl_backend

REPO = Path(__file__).resolve().parents[2]


def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a fresh interpreter from the repository, with DISPLAY, WAYLAND_DISPLAY
    and MUJOCO_GL removed (and ``env`` added)."""
    environ = {k: v for k, v in os.environ.items()
               if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")}
    environ.update(env, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=REPO, env=environ,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize(("environ", "platform", "chosen"), [
    ({}, "linux", "egl"),
    ({"DISPLAY": ":0"}, "linux", None),
    ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", None),
    ({"MUJOCO_GL": "osmesa"}, "linux", None),
    ({}, "darwin", None),
    ({}, "win32", None),
])
def test_egl_is_chosen_only_without_a_display_or_a_setting(
        environ: dict[str, str], platform: str, chosen: str | None) -> None:
    before = dict(environ)
    assert choose_gl_backend(environ, platform) == chosen
    assert environ.get("MUJOCO_GL") == (chosen or before.get("MUJOCO_GL"))
    assert {k: v for k, v in environ.items() if k != "MUJOCO_GL"} == {
        k: v for k, v in before.items() if k != "MUJOCO_GL"}


def test_render_works_headless_with_nothing_set() -> None:
    """``env.render()`` in a process with no display and no MUJOCO_GL: a frame of the robot."""
    result = _python("""
        import os
        import gymnasium as gym
        import numpy as np
        import bonnie_env
        env = gym.make("BonnieStand-v1", render_mode="rgb_array")
        env.reset(seed=0)
        frame = env.render()
        print(os.environ["MUJOCO_GL"], frame.shape, frame.dtype, float(np.std(frame)))
        env.close()
    """)
    assert result.returncode == 0, result.stderr
    backend, *rest = result.stdout.split()
    assert backend == "egl"
    assert " ".join(rest[:4]) == "(240, 320, 3) uint8"
    assert float(rest[4]) > 1.0  # not a blank image


_BLOCK = "import sys\nfor name in {names!r}: sys.modules[name] = None  # import fails\n"


@pytest.mark.parametrize(("package", "blocked", "extra", "named"), [
    ("bonnie_env", ("mujoco",), "sim", "mujoco"),
    ("bonnie_env", ("gymnasium",), "sim", "gymnasium"),
    ("train", ("stable_baselines3",), "train", "stable_baselines3"),
    ("train", ("yaml", "onnxruntime"), "train", "yaml, onnxruntime"),
    ("train", ("mujoco",), "sim", "mujoco"),  # train needs bonnie_env, whose extra is named
])
def test_a_missing_extra_is_named_with_its_install_command(
        package: str, blocked: tuple[str, ...], extra: str, named: str) -> None:
    result = _python(_BLOCK.format(names=blocked) + f"import {package}\n")
    assert result.returncode != 0
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("bonnie_env.extras.MissingExtra: "), last
    assert f"needs {named}, from the '{extra}' extra" in last
    assert f'pip install -e ".[{extra}]"' in last


def test_missing_extra_is_a_module_not_found_error() -> None:
    """Code that catches ``ModuleNotFoundError`` (optional imports) still catches it."""
    from bonnie_env.extras import MissingExtra, require_extra

    with pytest.raises(ModuleNotFoundError, match=r'pip install -e "\.\[sim\]"') as caught:
        require_extra("bonnie_env", "sim", ("numpy", "no_such_module_bonnie"))
    assert isinstance(caught.value, MissingExtra)
    assert caught.value.name == "no_such_module_bonnie"
    require_extra("bonnie_env", "sim", ("numpy",))  # present: no error


@pytest.mark.parametrize("name", ["BonnieWalk", "BonnieStand"])
def test_v0_is_gone_and_points_to_the_latest_version(name: str) -> None:
    with (pytest.raises(gym.error.DeprecatedEnv, match=f"Please use `{name}-v9` instead"),
          pytest.warns(DeprecationWarning, match="upgrading to version `v9`")):
        gym.make(f"{name}-v0")


def test_dt_is_the_simulated_time_of_one_step(make_env) -> None:
    env = make_env("BonnieStand-v1", policy_hz=25.0)
    env.reset(seed=0)
    times = [env.step(np.zeros(env.action_space.shape, np.float32))[4]["time_s"]
             for _ in range(3)]
    assert env.unwrapped.dt == pytest.approx(0.04)
    np.testing.assert_allclose(np.diff([0.0, *times]), env.unwrapped.dt, atol=1e-12)


def test_v7_is_v6_through_the_v5_layer(make_env) -> None:
    """BonnieWalk-v7 and -v6 differ in their action layer alone, and it acts: the same seeded
    episode and scripted walk part ways once a foot swings (v5's path lifts it sooner)."""
    for task in ("Walk", "Stand"):
        v6, v7 = gym.spec(f"Bonnie{task}-v6").kwargs, gym.spec(f"Bonnie{task}-v7").kwargs
        assert v7 == {**v6, "action_layer": "v5"}
    from bonnie_env.scripted import ScriptedController

    envs = [make_env(f"BonnieWalk-v{n}", push_interval_s=None, terrain="flat") for n in (6, 7)]
    assert [env.unwrapped.controller.gains.swing_clearance for env in envs] == [0.0, 0.15]
    policy = ScriptedController("walk", "v4")  # one action sequence for both
    observations = [env.reset(seed=5, options={"command": [0.3, 0.0, 0.0]})[0] for env in envs]
    np.testing.assert_array_equal(*observations)
    for _ in range(25):  # 0.5 s: the first swings
        action = policy.predict(observations[0])[0]
        observations = [env.step(action)[0] for env in envs]
    assert not np.allclose(*observations, atol=1e-6)


@pytest.mark.parametrize(("version", "name", "mixture"), [
    (8, "STEPS_WEIGHTED_TERRAIN", {"flat": 0.4, "rough": 0.1, "slope": 0.1, "steps": 0.4}),
    (9, "STEPS_OVER_FLAT_TERRAIN", {"flat": 0.2, "rough": 0.2, "slope": 0.2, "steps": 0.4}),
])
def test_v8_and_v9_are_v6_with_the_terrain_weighted_to_steps(make_env, version: int, name: str,
                                                             mixture: dict) -> None:
    """The registrations differ in the walking task's terrain mixture alone, and the episodes
    draw from it: over the same 150 seeds each kind's count lies within 4 sigma of 150 times
    its weight (steps: 60 +- 24 on v8 and v9, 30 +- 20 on v6), and the later id lands on steps
    more often."""
    import bonnie_env

    assert getattr(bonnie_env, name) == mixture
    v6, later = gym.spec("BonnieWalk-v6").kwargs, gym.spec(f"BonnieWalk-v{version}").kwargs
    assert later == {**v6, "terrain": mixture}
    assert v6["terrain"] == {"flat": 0.4, "rough": 0.2, "slope": 0.2, "steps": 0.2}
    assert gym.spec(f"BonnieStand-v{version}").kwargs == gym.spec("BonnieStand-v6").kwargs
    counts = {}
    for n in (6, version):
        env = make_env(f"BonnieWalk-v{n}").unwrapped
        kinds = []
        for seed in range(150):
            env.reset(seed=seed)
            kinds.append(env.terrain.kind)
        counts[n] = {kind: kinds.count(kind) for kind in ("flat", "rough", "slope", "steps")}
    for n, weights in ((6, v6["terrain"]), (version, mixture)):
        for kind, p in weights.items():
            sigma = (150 * p * (1 - p)) ** 0.5
            assert abs(counts[n][kind] - 150 * p) < 4 * sigma, (n, counts)
    assert counts[version]["steps"] > counts[6]["steps"]


@pytest.mark.parametrize(("version", "weight"), [(5, 1.0), (6, 0.75)])
def test_v5_and_v6_are_v4_with_another_yaw_rate_weight(make_env, version: int,
                                                         weight: float) -> None:
    """The same seeded episode and actions on BonnieWalk-v4 and a later id: the same
    simulation (the reward does not act on it), every reward term the same but the yaw-rate
    tracking, which is scaled by ``weight / 0.5`` exactly; the registrations differ in
    nothing else."""
    v4, later = gym.spec("BonnieWalk-v4").kwargs, gym.spec(f"BonnieWalk-v{version}").kwargs
    assert {k: v for k, v in later.items() if k != "reward_weights"} == v4
    assert later["reward_weights"] == {"tracking_ang_vel": weight}
    assert gym.spec(f"BonnieStand-v{version}").kwargs == {
        **gym.spec("BonnieStand-v4").kwargs, "reward_weights": {"tracking_ang_vel": weight}}
    envs = [make_env(f"BonnieWalk-v{n}") for n in (4, version)]
    rng = np.random.default_rng(3)
    for env in envs:
        env.reset(seed=11)
    scale = weight / 0.5
    scaled = 0
    for _ in range(40):
        action = rng.uniform(-0.3, 0.3, envs[0].action_space.shape).astype(np.float32)
        (o4, r4, t4, _, i4), (o5, r5, t5, _, i5) = (env.step(action) for env in envs)
        assert np.array_equal(o4, o5) and t4 == t5
        assert np.array_equal(envs[0].unwrapped.data.qpos, envs[1].unwrapped.data.qpos)
        terms = [key for key in i4 if key.startswith("reward_")]
        for key in terms:
            expected = scale * i4[key] if key == "reward_tracking_ang_vel" else i4[key]
            assert i5[key] == pytest.approx(expected, rel=1e-12, abs=0.0)
        assert r5 - r4 == pytest.approx((scale - 1.0) * i4["reward_tracking_ang_vel"],
                                        rel=1e-9)
        scaled += i4["reward_tracking_ang_vel"] > 0.0
        if t4:
            break
    assert scaled > 0
