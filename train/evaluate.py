"""Evaluate a policy (trained, exported or scripted) over seeded episodes and print a table.

Metrics per episode, averaged over the episodes:

- return: sum of rewards;
- velocity-tracking error: mean ``|command - actual|`` of forward and lateral speed (m/s,
  heading frame) and yaw rate (rad/s), against the rate-limited command the policy sees, and
  the forward error against the drawn command (``info["command_target"]``: the ramp's lag
  included);
- fall rate: fraction of episodes that ended in a fall;
- episode length (s);
- cost of transport: mechanical energy ``sum |tau qdot| dt`` over ``m g`` times the distance the
  CoM travelled (dimensionless);
- mean WBC residual ``|A u - b_d|`` (N).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.versions import make_quietly, trained_on
from train.run_folder import chosen_model


class Policy(Protocol):
    def predict(self, observation: NDArray[np.float32]) -> tuple[NDArray[np.float32], Any]: ...


@dataclasses.dataclass
class EpisodeStats:
    """One episode's figures (see the module docstring)."""

    episode_return: float
    vx_error_mps: float
    vy_error_mps: float
    wz_error_radps: float
    fell: bool
    length_s: float
    cost_of_transport: float
    wbc_residual_n: float
    vx_target_error_mps: float = float("nan")


@dataclasses.dataclass
class Trace:
    """Per-step signals of one episode, for plots."""

    time_s: list[float] = dataclasses.field(default_factory=list)
    command: list[NDArray[np.float64]] = dataclasses.field(default_factory=list)
    velocity: list[NDArray[np.float64]] = dataclasses.field(default_factory=list)
    wrenches: list[NDArray[np.float64]] = dataclasses.field(default_factory=list)
    contact: list[tuple[bool, bool]] = dataclasses.field(default_factory=list)


def run_episode(env: gym.Env, policy: Policy, seed: int, trace: Trace | None = None,
                frames: list[NDArray[np.uint8]] | None = None) -> EpisodeStats:
    """Run one seeded episode to termination or the time limit."""
    observation, _ = env.reset(seed=seed)
    raw = env.unwrapped
    weight = raw.weight_n
    total, errors, energy, distance, residuals = 0.0, [], 0.0, 0.0, []
    target_errors: list[float] = []
    previous = raw.robot.com_position()[:2].copy()
    info: dict[str, Any] = {"fall": False, "time_s": 0.0}
    while True:
        action, _ = policy.predict(observation)
        observation, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        if info["unstable"]:
            break
        errors.append(np.abs(info["command"] - info["velocity_heading"]))
        target_errors.append(abs(info["command_target"][0] - info["velocity_heading"][0]))
        energy += info["energy_j"]
        position = raw.robot.com_position()[:2]
        distance += float(np.linalg.norm(position - previous))
        previous = position.copy()
        if "wbc_residual_n" in info:  # a joint-space env has no WBC
            residuals.append(info["wbc_residual_n"])
        if trace is not None:
            trace.time_s.append(info["time_s"])
            trace.command.append(info["command"])
            trace.velocity.append(info["velocity_heading"])
            trace.wrenches.append(info.get("foot_wrenches"))
            trace.contact.append(info.get("contact_schedule"))
        if frames is not None:
            frames.append(env.render())
        if terminated or truncated:
            break
    mean_error = np.mean(errors, axis=0) if errors else np.full(3, np.nan)
    return EpisodeStats(
        episode_return=total, vx_error_mps=float(mean_error[0]),
        vy_error_mps=float(mean_error[1]), wz_error_radps=float(mean_error[2]),
        vx_target_error_mps=float(np.mean(target_errors)) if target_errors else float("nan"),
        fell=bool(info["fall"] or info.get("unstable", False)), length_s=float(info["time_s"]),
        cost_of_transport=energy / (weight * distance) if distance > 1e-6 else float("nan"),
        wbc_residual_n=float(np.mean(residuals)) if residuals else float("nan"),
    )


def evaluate(policy: Policy, env_id: str = "BonnieWalk-v1", episodes: int = 10, seed: int = 0,
             seconds: float = 20.0, video: str | None = None, plots: str | None = None,
             env_kwargs: dict[str, Any] | None = None) -> list[EpisodeStats]:
    """Run ``episodes`` episodes seeded ``seed, seed + 1, ...``; optionally record the first."""
    kwargs = dict(env_kwargs or {})
    kwargs["max_episode_steps"] = round(seconds * kwargs.get("policy_hz", 50.0))
    if video:
        kwargs["render_mode"] = "rgb_array"
    # the id is named by the caller or is the policy's own
    env = make_quietly(env_id, **kwargs)
    stats = []
    for episode in range(episodes):
        trace = Trace() if (plots and episode == 0) else None
        frames: list[NDArray[np.uint8]] | None = [] if (video and episode == 0) else None
        stats.append(run_episode(env, policy, seed + episode, trace, frames))
        if frames:
            import imageio

            imageio.mimsave(video, frames, fps=50)
        if trace is not None:
            save_plots(trace, Path(plots))
    env.close()
    return stats


def format_table(name: str, stats: list[EpisodeStats]) -> str:
    """Mean (and spread) of each metric, one row per metric."""
    def column(field: str) -> NDArray[np.float64]:
        return np.array([getattr(s, field) for s in stats], dtype=float)

    rows = [
        ("episodes", f"{len(stats)}"),
        ("return", _mean_std(column("episode_return"))),
        ("forward speed error (m/s)", _mean_std(column("vx_error_mps"))),
        ("  vs drawn command (m/s)", _mean_std(column("vx_target_error_mps"))),
        ("lateral speed error (m/s)", _mean_std(column("vy_error_mps"))),
        ("yaw rate error (rad/s)", _mean_std(column("wz_error_radps"))),
        ("fall rate", f"{column('fell').mean():.2%}"),
        ("episode length (s)", _mean_std(column("length_s"))),
        ("cost of transport", _mean_std(column("cost_of_transport"))),
        ("WBC residual (N)", _mean_std(column("wbc_residual_n"))),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [f"{name}", "-" * (width + 24)]
    lines += [f"{label:<{width}}  {value}" for label, value in rows]
    return "\n".join(lines)


def _mean_std(values: NDArray[np.float64]) -> str:
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return "n/a"
    return f"{values.mean():9.3f} +- {values.std():.3f}"


def save_plots(trace: Trace, folder: Path) -> None:
    """Commanded against actual velocity, foot wrenches, and the contact schedule."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    t = np.array(trace.time_s)
    command, velocity = np.array(trace.command), np.array(trace.velocity)
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 6))
    for i, label in enumerate(("forward (m/s)", "lateral (m/s)", "yaw rate (rad/s)")):
        axes[i].plot(t, command[:, i], "k--", label="command")
        axes[i].plot(t, velocity[:, i], label="actual")
        axes[i].set_ylabel(label)
    axes[0].legend()
    axes[-1].set_xlabel("time (s)")
    fig.savefig(folder / "velocity.png", dpi=100)
    plt.close(fig)
    wrenches = np.array(trace.wrenches)
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    for side, name in ((0, "right"), (1, "left")):
        for k, label in enumerate(("f_x", "f_y", "f_z")):
            axes[side].plot(t, wrenches[:, 4 * side + k], label=label)
        axes[side].set_ylabel(f"{name} foot (N)")
    axes[0].legend()
    axes[-1].set_xlabel("time (s)")
    fig.savefig(folder / "wrenches.png", dpi=100)
    plt.close(fig)
    contact = np.array(trace.contact, dtype=float)
    fig, ax = plt.subplots(figsize=(8, 2))
    ax.step(t, contact[:, 0] + 1.1, where="post", label="right stance")
    ax.step(t, contact[:, 1], where="post", label="left stance")
    ax.set_yticks([0, 1, 1.1, 2.1], ["swing", "stance", "swing", "stance"])
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right")
    fig.savefig(folder / "contact.png", dpi=100, bbox_inches="tight")
    plt.close(fig)


def trained_env_id(args: argparse.Namespace) -> str:
    """The env ``eval`` runs without ``--env``: the one in the policy's ``config.yaml`` (beside
    an ONNX file, in a shipped or run folder, or the folder a checkpoint belongs to), else
    ``BonnieWalk-v1`` (the scripted walker's and a bare file's default)."""
    from train import run_folder

    config = None
    if args.onnx:
        config = Path(args.onnx).parent / run_folder.CONFIG
    elif args.policy:
        try:
            model_path, _ = run_folder.policy_files(Path(args.policy),
                                                    trust_pickle=args.trust_pickle)
        except (FileNotFoundError, ValueError):
            return "BonnieWalk-v1"  # loading it will say what is wrong
        config = run_folder.manifest_folder(model_path) / run_folder.CONFIG
    if config is None or not config.is_file():
        return "BonnieWalk-v1"
    # Only env.id: an old or edited config that no longer validates must not stop an eval
    # of a policy that loads.
    return trained_on(config.parent)


def evaluate_command(args: argparse.Namespace) -> int:
    """``python -m train eval``: load what was asked for and print the table."""
    from train.config import check_env_id

    if args.env is None:
        args.env = trained_env_id(args)
    check_env_id(args.env, "--env")
    if args.protocol:
        return protocol_command(args)
    if args.scripted:
        from bonnie_env.scripted import ScriptedController

        policy: Policy = ScriptedController(args.scripted)
        name = f"scripted {args.scripted}"
    elif args.onnx:
        from train.deploy import load_onnx

        policy = load_onnx(args.onnx)
        name = f"onnx {args.onnx}"
    else:
        from train.policy import load_policy

        args.policy = chosen_model(args.policy, args.trust_pickle)
        probe = make_quietly(args.env)
        policy = load_policy(args.policy, probe, trust_pickle=args.trust_pickle)
        probe.close()
        name = f"policy {args.policy}"
    stats = evaluate(policy, args.env, args.episodes, args.seed, args.seconds, args.video,
                     args.plots)
    print(format_table(f"{name} on {args.env}, {args.episodes} seeded episodes of "
                       f"{args.seconds:.0f} s", stats))
    return 0


def protocol_command(args: argparse.Namespace) -> int:
    """``python -m train eval --protocol NAME``: every group's episodes, one table (and JSON
    with ``--out``)."""
    import json

    from train import protocol
    from train.atomic import write_text

    if args.episodes < 1 or args.workers < 1:
        raise SystemExit("--episodes and --workers must be at least 1")
    if args.scripted:
        spec = protocol.PolicySpec("scripted", args.scripted)
    elif args.onnx:
        spec = protocol.PolicySpec("onnx", args.onnx)
    else:
        spec = protocol.PolicySpec("policy", chosen_model(args.policy, args.trust_pickle),
                                   args.trust_pickle)
    groups = protocol.PROTOCOLS[args.protocol]
    held = any(group.commands is not None for group in groups)
    if args.no_ramp and not held:
        raise SystemExit(f"--no-ramp: protocol {args.protocol} holds no command (its episodes "
                         f"draw their own)")
    results = protocol.run_protocol(spec, args.env, groups, args.episodes, args.seed,
                                    args.seconds, args.workers, ramp=not args.no_ramp)
    rows = protocol.summary(results)
    if not held:
        commands = "the id's own commands"
    elif args.no_ramp:
        commands = "commands switched on at the first step"
    else:
        commands = "commands approached at the rate limit"
    title = (f"{spec.kind} {spec.path} on {args.env}, protocol {args.protocol}: "
             f"{args.episodes} seeded episodes of {args.seconds:.0f} s per group, {commands}")
    print(protocol.format_summary(title, rows))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        # Each episode beside the table: scripts/envelope_failures.py reads where they fell.
        write_text(Path(args.out), json.dumps(
            {"title": title, "rows": rows, "groups": protocol.group_records(groups),
             "episodes": protocol.episode_records(results)},
            indent=1))
    return 0
