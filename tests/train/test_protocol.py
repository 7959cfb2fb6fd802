"""The walking-envelope protocol (``train/protocol.py``): its interval, its episodes, its table."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

from bonnie_env.versions import make_quietly
from train import evaluate, protocol

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("k", "n"), [(0, 100), (5, 100), (1, 20), (20, 20), (37, 80)])
def test_wilson_interval_matches_its_closed_form_and_covers_the_estimate(k: int, n: int) -> None:
    low, high = protocol.wilson_interval(k, n)
    # Independent reference: the bounds are the proportions p at which the normal score
    # (k/n - p) / sqrt(p (1 - p) / n) is +-1.96, roots of a quadratic in p.
    z = stats.norm.ppf(0.975)
    a, b, c = 1 + z * z / n, -(2 * k / n + z * z / n), (k / n) ** 2
    roots = sorted(np.roots([a, b, c]).real)
    assert low == pytest.approx(max(0.0, roots[0]), abs=1e-9)
    assert high == pytest.approx(min(1.0, roots[1]), abs=1e-9)
    assert low <= k / n <= high


def test_the_interval_separates_what_five_episodes_cannot() -> None:
    assert protocol.wilson_interval(0, 100)[1] < 0.04  # 0 falls in 100: under 4 %
    assert protocol.wilson_interval(0, 5)[1] > 0.4  # 0 in 5 says little
    with pytest.raises(ValueError, match="trials"):
        protocol.wilson_interval(0, 0)
    with pytest.raises(ValueError, match="successes"):
        protocol.wilson_interval(3, 2)


def test_episode_commands_are_seeded_and_inside_their_ranges() -> None:
    ranges = ((-0.5, 1.2), (-0.4, 0.4), (-1.2, 1.2))
    commands = np.array([protocol.episode_command(0, seed, ranges) for seed in range(200)])
    for i, (low, high) in enumerate(ranges):
        assert commands[:, i].min() >= low and commands[:, i].max() <= high
        assert commands[:, i].max() - commands[:, i].min() > 0.8 * (high - low)
    np.testing.assert_array_equal(protocol.episode_command(0, 7, ranges),
                                  protocol.episode_command(0, 7, ranges))
    assert not np.array_equal(protocol.episode_command(0, 7, ranges),
                              protocol.episode_command(1, 7, ranges))
    # Not the env's own stream (default_rng(seed) draws its friction, masses and motors):
    # group 0's commands once rose and fell with those.
    for seed in range(5):
        env_stream = np.random.default_rng(seed)
        own = [env_stream.uniform(low, high) for low, high in ranges]
        assert not np.allclose(protocol.episode_command(0, seed, ranges), own)


def test_tracking_errors_separate_the_wobble_from_the_mean() -> None:
    """Errors over one whole period: 0.1 + 0.3 sin(t) has an absolute mean of 0.1 and a mean
    absolute value that scipy's quadrature gives (split where it crosses zero), a constant
    -0.2 has 0.2 for both, 0.3 cos(t) has 0 and 0.6/pi."""
    t = np.linspace(0.0, 2.0 * np.pi, 200001)[:-1]
    rows = np.stack([0.1 + 0.3 * np.sin(t), -0.2 * np.ones_like(t), 0.3 * np.cos(t)], axis=1)
    mean_abs, abs_mean = protocol.tracking_errors(rows)
    from scipy import integrate
    exact = integrate.quad(lambda x: abs(0.1 + 0.3 * np.sin(x)), 0.0, 2.0 * np.pi,
                           points=[np.pi + np.arcsin(1 / 3), 2 * np.pi - np.arcsin(1 / 3)],
                           )[0] / (2.0 * np.pi)
    np.testing.assert_allclose(mean_abs, [exact, 0.2, 0.6 / np.pi], rtol=1e-6)
    np.testing.assert_allclose(abs_mean, [0.1, 0.2, 0.0], atol=1e-9)
    assert np.isnan(protocol.tracking_errors([])[0]).all()


def test_a_push_group_pushes_and_the_table_counts_its_falls() -> None:
    """Standing still, a 40 N s shove knocks the robot over in every direction and a 0 N s one
    never does: the push is applied, and the falls are counted."""
    groups = (protocol.Group("none", ((0.0, 0.0),) * 3, {"push_interval_s": None},
                             push_ns=0.0, push_at_s=0.5),
              protocol.Group("hard", ((0.0, 0.0),) * 3,
                             {"push_interval_s": None, "push_duration_s": 0.1},
                             push_ns=40.0, push_at_s=0.5))
    results = protocol.run_protocol(protocol.PolicySpec("scripted", "stand"), "BonnieStand-v2",
                                    groups, episodes=3, seconds=2.0, workers=1)
    rows = {r["group"]: r for r in protocol.summary(results)}
    assert rows["none"]["falls"] == 0 and rows["hard"]["falls"] == 3
    assert rows["hard"]["fall_rate_ci95"][0] > 0.3
    assert all(e.length_s < 2.0 for e in results["hard"])
    table = protocol.format_summary("t", protocol.summary(results))
    assert "| hard | 3 | 100% |" in table


def test_a_run_of_some_groups_meets_the_full_tables_commands() -> None:
    """The second of two groups run alone with its stream (its position in the whole list)
    holds the commands it held in the full run; without the stream, the first group's."""
    ranges = ((-0.5, 0.5), (-0.2, 0.2), (-0.5, 0.5))
    groups = (protocol.Group("a", ranges, {"push_interval_s": None}),
              protocol.Group("b", ranges, {"push_interval_s": None}))
    spec = protocol.PolicySpec("scripted", "stand")
    full = protocol.run_protocol(spec, "BonnieStand-v2", groups, episodes=2, seconds=0.1,
                                 workers=1)
    alone = protocol.run_protocol(spec, "BonnieStand-v2", groups[1:], episodes=2, seconds=0.1,
                                  workers=1, streams=[1])
    unstreamed = protocol.run_protocol(spec, "BonnieStand-v2", groups[1:], episodes=2,
                                       seconds=0.1, workers=1)
    for k in range(2):
        np.testing.assert_array_equal(alone["b"][k].command, full["b"][k].command)
        np.testing.assert_array_equal(unstreamed["b"][k].command, full["a"][k].command)
        assert not np.array_equal(full["a"][k].command, full["b"][k].command)
    with pytest.raises(ValueError, match="streams"):
        protocol.run_protocol(spec, "BonnieStand-v2", groups, episodes=1, workers=1,
                              streams=[1])


class _Still:
    """A policy that always answers the zero action (10 joint targets by default)."""

    def __init__(self, size: int = 10) -> None:
        self.size = size

    def predict(self, observation):
        return np.zeros(self.size, np.float32), None


def test_a_push_group_runs_on_the_joint_space_twin_too() -> None:
    group = protocol.Group("shove", ((0.0, 0.0),) * 3, {"push_interval_s": None},
                           push_ns=40.0, push_at_s=0.2)
    result = protocol.run_group_episode(_Still(), "BonnieJointWalk-v2", group, 0, 0, 1, 0, 1.5)
    assert result.fell  # 40 N s knocks the standing twin over: the push came


@pytest.mark.parametrize("ramp", [True, False])
def test_a_held_command_is_approached_at_the_rate_limit_unless_switched_on(ramp: bool) -> None:
    """By default the held command starts from zero and rises at the env's rate limit (as the
    robot's runner and training approach theirs); ``ramp=False`` holds it from the first
    step. Over 0.5 s at 1 m/s^2 forward and 2 rad/s^2 yaw: 0.5 m/s and 1.0 rad/s."""
    group = protocol.Group("held", ((1.2, 1.2), (0.0, 0.0), (-1.2, -1.2)),
                           {"push_interval_s": None})
    envs: dict = {}
    protocol.run_group_episode(_Still(), "BonnieJointWalk-v2", group, 0, 0, 1, 0, 0.5, envs,
                               ramp=ramp)
    env = envs["BonnieJointWalk-v2/held"].unwrapped
    np.testing.assert_array_equal(env.commands.target, [1.2, 0.0, -1.2])
    expected = [0.5, 0.0, -1.0] if ramp else [1.2, 0.0, -1.2]
    np.testing.assert_allclose(env.commands.current, expected, atol=1e-12)


def _upgrade_warnings(make: Callable[[], object]) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        make()
    return [str(w.message) for w in caught if "out of date" in str(w.message)]


_OLDER = "BonnieWalk-v1"  # an 11-number action, the v1 layer's
_STILL_GROUP = protocol.Group("still", ((0.0, 0.0),) * 3, {"push_interval_s": None})


def _protocol_episode() -> None:
    envs: dict = {}
    result = protocol.run_group_episode(_Still(11), _OLDER, _STILL_GROUP, 0, 0, 1, 0, 0.1,
                                        envs)
    assert not result.fell
    for env in envs.values():
        env.close()


def _eval_episode() -> None:
    (stats,) = evaluate.evaluate(_Still(11), _OLDER, episodes=1, seconds=0.1)
    assert not stats.fell


def _a_saved_policy_loaded_against_its_probe() -> None:
    # models/policies/walk_v1 was trained on BonnieWalk-v1: loading it makes a probe of that id.
    policy = protocol._load(protocol.PolicySpec("policy", str(REPO / "models" / "policies" /
                                                              "walk_v1")), _OLDER)
    assert policy.predict(np.zeros_like(policy.obs_mean, np.float32))[0].shape == (11,)


def _made_quietly_with_its_keywords() -> None:
    env = make_quietly(_OLDER, max_episode_steps=7, push_interval_s=None)
    assert env.spec.max_episode_steps == 7 and env.unwrapped.push_interval_s is None
    env.close()


@pytest.mark.parametrize("make", [_protocol_episode, _eval_episode,
                                  _a_saved_policy_loaded_against_its_probe,
                                  _made_quietly_with_its_keywords])
def test_an_older_id_is_evaluated_without_gymnasiums_upgrade_warning(make) -> None:
    """The shipped policy's own env is often not the newest id: evaluating it (the protocol's
    episodes, ``train eval``'s, the probe env a saved policy is loaded against) does not tell a
    newcomer to upgrade it. The control: a plain ``gym.make`` of the same id does warn."""
    assert _upgrade_warnings(lambda: gym.make(_OLDER).close())
    assert _upgrade_warnings(make) == []


def test_the_task_group_meets_the_ids_own_episodes() -> None:
    """``--protocol task`` is the training task itself: the episode seeded 3 draws the command,
    friction and pushes that a plain ``reset(seed=3)`` of the id draws, at full difficulty."""
    (group,) = protocol.PROTOCOLS["task"]
    envs: dict = {}
    protocol.run_group_episode(_Still(), "BonnieJointWalk-v2", group, 0, 3, 1, 0, 0.1, envs)
    env = envs["BonnieJointWalk-v2/task"].unwrapped
    reference = gym.make("BonnieJointWalk-v2").unwrapped
    reference.reset(seed=3)
    np.testing.assert_array_equal(env.commands.target, reference.commands.target)
    np.testing.assert_array_equal(env.model.geom_friction, reference.model.geom_friction)
    assert env.push_interval_s == reference.push_interval_s is not None
    assert env.difficulty == reference.difficulty == 1.0
    assert np.any(env.commands.target != 0.0)
    reference.close()


def test_no_ramp_is_refused_for_the_task_which_holds_no_command(tmp_path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "train", "eval", "--protocol", "task", "--scripted", "walk",
         "--env", "BonnieWalk-v2", "--episodes", "1", "--no-ramp", "--out",
         str(tmp_path / "t.json")], capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "holds no command" in done.stderr
    assert not (tmp_path / "t.json").exists()


def test_the_command_line_runs_every_group_and_writes_json(tmp_path) -> None:
    out = tmp_path / "envelope.json"
    done = subprocess.run(
        [sys.executable, "-m", "train", "eval", "--protocol", "envelope", "--scripted", "walk",
         "--env", "BonnieWalk-v2", "--episodes", "1", "--seconds", "0.5", "--workers", "1",
         "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = json.loads(out.read_text())["rows"]
    assert [r["group"] for r in rows] == [g.name for g in protocol.PROTOCOLS["envelope"]]
    assert all(r["episodes"] == 1 and not math.isnan(r["length_s"]) for r in rows)
    assert "| steps | 1 |" in done.stdout
    # Each episode beside the table, with what it met: its seed, command and push; and each
    # group's definition.
    written = json.loads(out.read_text())
    episodes = written["episodes"]
    groups = {g.name: g for g in protocol.PROTOCOLS["envelope"]}
    assert list(episodes) == list(groups) == list(written["groups"])
    for name, group in groups.items():
        definition = written["groups"][name]
        assert definition["commands"] == [list(r) for r in group.commands]
        assert (definition["push_ns"], definition["push_at_s"]) == (group.push_ns,
                                                                    group.push_at_s)
        assert definition["env_kwargs"]["terrain"] == group.env_kwargs["terrain"]
    for name, [episode] in episodes.items():
        group = groups[name]
        assert episode["seed"] == 0 and isinstance(episode["fell"], bool)
        assert episode["length_s"] == pytest.approx(0.5, abs=0.03) or episode["fell"]
        for value, (low, high) in zip(episode["command"], group.commands, strict=True):
            assert low <= value <= high
        g = list(groups).index(name)
        np.testing.assert_array_equal(
            episode["command"], protocol.episode_command(g, 0, group.commands))
        assert episode["push_angle_rad"] == (0.0 if group.push_ns > 0 else None)


def test_eval_runs_an_exported_policy_checked_against_its_manifest(tmp_path) -> None:
    """``eval --onnx`` (the README's command) on the shipped policy, and a protocol group on it
    in a worker, load it through the manifest check."""
    pytest.importorskip("onnxruntime")
    from bonnie_env.robot import model_dir

    onnx = model_dir() / "policies" / "walk_v1" / "policy.onnx"
    done = subprocess.run(
        [sys.executable, "-m", "train", "eval", "--onnx", str(onnx), "--env", "BonnieWalk-v1",
         "--episodes", "1", "--seconds", "0.5"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "fall rate" in done.stdout and "0.00%" in done.stdout
    group = (protocol.Group("walk", ((0.3, 0.3), (0.0, 0.0), (0.0, 0.0)),
                            {"push_interval_s": None}),)
    results = protocol.run_protocol(protocol.PolicySpec("onnx", str(onnx)), "BonnieWalk-v1",
                                    group, episodes=1, seconds=1.5, workers=1)
    assert not results["walk"][0].fell and results["walk"][0].vx_error_mps < 0.2


def test_the_scripted_baseline_is_written_in_the_envs_action_layer() -> None:
    from train.protocol import PolicySpec, _load

    for env_id, layer in (("BonnieWalk-v1", "v1"), ("BonnieWalk-v2", "v2"),
                          ("BonnieWalk-v3", "v3")):
        assert _load(PolicySpec("scripted", "walk"), env_id).layer.name == layer


def test_the_deploy_protocol_is_the_boundary_runs_episodes() -> None:
    """``--protocol deploy`` is the in-process column beside ``python -m train deploy``: its
    default command, held, on flat ground, the simulator's friction range, no pushes."""
    from bonnie_env.sim_server import WALK_RANDOMIZATION

    (group,) = protocol.PROTOCOLS["deploy"]
    help_text = subprocess.run([sys.executable, "-m", "train", "deploy", "--help"],
                               capture_output=True, text=True, timeout=120).stdout
    assert "default 0.5 0 0" in " ".join(help_text.split())
    assert group.commands == ((0.5, 0.5), (0.0, 0.0), (0.0, 0.0))
    assert group.env_kwargs["terrain"] == "flat" and group.env_kwargs["push_interval_s"] is None
    assert group.env_kwargs["friction_range"] == WALK_RANDOMIZATION["friction_range"]
    assert group.push_ns == 0.0
