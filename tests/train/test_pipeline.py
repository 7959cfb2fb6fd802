"""The training pipeline end to end, on budgets of a few hundred steps: a run folder and what it
holds, reloading, resuming (also after a kill), space checks, ONNX export parity, deployment
without torch, configuration validation, the SAC path and the evaluation table.

Step counts are budgeted: one environment step costs about 5 ms on a busy 2-core machine, and a
PPO update on the smoke config's 32x32 network well under a second.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import onnx
import pytest
import torch
import yaml
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv

from bonnie_env.env import ACTION_SIZE
from bonnie_env.scripted import ScriptedController
from train import manifest, normalization, run_folder
from train.__main__ import main
from train.config import CONFIG_DIR, EnvConfig, TrainConfig, from_dict, load_config, save_config
from train.evaluate import evaluate, format_table
from train.export import PARITY_TOLERANCE, export_onnx
from train.policy import SpaceMismatchError, check_spaces, load_policy
from train.train import save_model, ship, train
from wbc.locomotion.onnx_policy import OnnxPolicy

STAND = "BonnieStand-v1"
REPO = Path(__file__).resolve().parents[2]
SmokeRun = tuple[Path, BaseAlgorithm]


# -- helpers -------------------------------------------------------------------------------------
def checkpoint_steps(folder: Path) -> dict[str, set[int]]:
    """Step counts of the checkpoint files, by kind (model zip, statistics, replay buffer)."""
    kinds = {"model": r"model_(\d+)_steps\.zip", "stats": r"model_vecnormalize_(\d+)_steps\.npz",
             "buffer": r"model_replay_buffer_(\d+)_steps\.npz"}
    out: dict[str, set[int]] = {kind: set() for kind in kinds}
    for path in (folder / "checkpoints").iterdir():
        for kind, pattern in kinds.items():
            match = re.fullmatch(pattern, path.name)
            if match:
                out[kind].add(int(match.group(1)))
    return out


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def real_observations(policy: object, count: int, seed: int = 0) -> np.ndarray:
    """``count`` observations of BonnieStand-v1 driven by ``policy`` (reset at episode ends)."""
    env = gym.make(STAND, max_episode_steps=25)
    observation, _ = env.reset(seed=seed)
    out = []
    while len(out) < count:
        out.append(observation)
        action, _ = policy.predict(observation)
        observation, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            observation, _ = env.reset(seed=seed + len(out))
    env.close()
    return np.array(out, dtype=np.float32)


def subprocess_env() -> dict[str, str]:
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


class _ExtraObservation(gym.ObservationWrapper):
    """Appends one zero to the observation: same env, observation shape one larger."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        size = env.observation_space.shape[0] + 1
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.append(observation, np.float32(0.0))


class _WiderActions(gym.ActionWrapper):
    """Actions in [-2, 2] (halved for the env): same shape, other bounds."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Box(-2.0, 2.0, (ACTION_SIZE,), np.float32)

    def action(self, action: np.ndarray) -> np.ndarray:
        return np.asarray(action) / 2.0


# -- 1. the run folder ---------------------------------------------------------------------------
def test_smoke_run_folder_holds_everything(smoke_run: SmokeRun, smoke_config: TrainConfig) -> None:
    folder, model = smoke_run
    assert model.num_timesteps == smoke_config.total_timesteps == 256
    for name in (run_folder.MODEL, run_folder.VECNORMALIZE, run_folder.CONFIG, run_folder.META,
                 manifest.MANIFEST):
        assert (folder / name).is_file(), name
    assert not list(folder.rglob("*.pkl"))  # nothing pickled
    assert (folder / "best" / "best_model.zip").is_file()
    assert (folder / "best" / run_folder.VECNORMALIZE).is_file()

    assert load_config(folder / run_folder.CONFIG) == smoke_config

    meta = run_folder.read_meta(folder)
    assert meta["seed"] == smoke_config.seed
    assert meta["timesteps"] == smoke_config.total_timesteps
    commit = meta["code"]["commit"]
    assert commit is None or re.fullmatch(r"[0-9a-f]{40}", commit), commit
    if commit is not None:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True,
                              text=True, check=True).stdout.strip()
        assert commit == head
        assert isinstance(meta["code"]["dirty"], bool)
    versions = meta["versions"]
    assert versions["torch"] == torch.__version__
    assert versions["gymnasium"] == gym.__version__
    assert versions["python"] == ".".join(map(str, sys.version_info[:3]))
    assert {"numpy", "mujoco", "stable_baselines3"} <= set(versions)

    # checkpoint_every 128 of 256 steps: two checkpoints, each a model with its statistics.
    steps = checkpoint_steps(folder)
    assert steps["model"] == steps["stats"] == {128, 256}
    assert steps["buffer"] == set()  # PPO has no replay buffer


def test_reload_and_evaluate(smoke_run: SmokeRun, smoke_config: TrainConfig) -> None:
    folder, model = smoke_run
    policy = load_policy(folder)
    assert isinstance(policy.model, PPO)
    assert policy.config == smoke_config
    assert policy.model.num_timesteps == model.num_timesteps
    # The final model is what was reloaded, not best/ or a checkpoint: same weights.
    for name, value in model.policy.state_dict().items():
        assert torch.equal(value, policy.model.policy.state_dict()[name]), name

    stats = evaluate(policy, STAND, episodes=2, seconds=1)
    assert len(stats) == 2
    for episode in stats:
        assert np.isfinite(episode.episode_return)
        assert 0.0 < episode.length_s <= 1.0 + 1e-9
        if not episode.fell:
            assert episode.length_s == pytest.approx(1.0)
    table = format_table("smoke", stats)
    assert "fall rate" in table and "forward speed error" in table


def test_load_policy_from_a_checkpoint_or_best_zip(smoke_run: SmokeRun,
                                                   smoke_config: TrainConfig) -> None:
    folder, _ = smoke_run
    final = load_policy(folder)
    checkpoint = load_policy(folder / "checkpoints" / "model_128_steps.zip")
    assert checkpoint.model.num_timesteps == 128
    assert checkpoint.config == smoke_config  # found two levels up
    # Its own statistics (at 128 steps), not the final ones.
    stats = normalization.load(folder / "checkpoints" / "model_vecnormalize_128_steps.npz")
    assert stats["timesteps"] == 128
    np.testing.assert_array_equal(checkpoint.obs_mean, stats["obs_mean"])
    assert not np.allclose(checkpoint.obs_mean, final.obs_mean)
    best = load_policy(folder / "best" / "best_model.zip")
    assert best.config == smoke_config


def test_ship_copies_the_best_policy(smoke_run: SmokeRun, tmp_path: Path) -> None:
    folder, _ = smoke_run
    out = ship(folder, tmp_path / "shipped")
    assert {p.name for p in out.iterdir()} == {run_folder.MODEL, run_folder.VECNORMALIZE,
                                               run_folder.CONFIG, run_folder.META,
                                               "policy.onnx", manifest.MANIFEST}
    best = folder / "best"
    assert digest(out / run_folder.MODEL) == digest(best / "best_model.zip")
    assert digest(out / run_folder.VECNORMALIZE) == digest(best / run_folder.VECNORMALIZE)
    shipped = load_policy(out)
    assert shipped.config == load_policy(folder).config
    shipped_meta = run_folder.read_meta(out)
    # best/ is the end-of-training selection's choice (train.selection), and says so.
    chosen = run_folder.read_meta(folder)["best_selection"]
    assert run_folder.model_timesteps(best / "best_model.zip") == chosen["timesteps"]
    assert shipped_meta.pop("policy_timesteps") == chosen["timesteps"]  # which was shipped
    assert shipped_meta.pop("policy") == "selection over 2 episodes"
    assert shipped_meta == run_folder.read_meta(folder)
    # A selection older than best/ (a resumed run replaced best/ afterwards) is not claimed.
    stale = tmp_path / "stale"
    shutil.copytree(folder, stale)
    run_folder.write_meta(stale, best_selection={**chosen, "timesteps": chosen["timesteps"] + 1})
    manifest.record(stale, stale / run_folder.META)
    stale_meta = run_folder.read_meta(ship(stale, tmp_path / "shipped_stale"))
    assert not stale_meta["policy"].startswith("selection")
    assert "best_selection" not in stale_meta


def test_eval_command_prints_the_table(smoke_run: SmokeRun) -> None:
    folder, _ = smoke_run
    result = subprocess.run(
        [sys.executable, "-m", "train", "eval", "--policy", str(folder), "--env", STAND,
         "--episodes", "1", "--seconds", "1"],
        cwd=REPO, env=subprocess_env(), capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "fall rate" in result.stdout
    assert "forward speed error" in result.stdout
    # The table names the file the folder gave (its final model), and stderr says where the
    # selected one is: evaluating a folder is easily mistaken for evaluating its best/.
    assert f"policy {folder / run_folder.MODEL} on {STAND}, 1 seeded episodes" in result.stdout
    assert (f"note: {folder} gives its final model (model.zip); the selected one is "
            f"{folder / run_folder.BEST_MODEL}") in result.stderr
    episode_length = re.search(r"episode length \(s\)\s+(\S+)", result.stdout)
    assert episode_length is not None and 0.0 < float(episode_length.group(1)) <= 1.0


def test_a_folder_says_which_model_it_gave(smoke_run: SmokeRun, tmp_path: Path) -> None:
    """The note names the final model, else the latest checkpoint, and is silent where the
    folder gives its selected model (no final model) or has no best/ to point to."""
    from train.evaluate import chosen_model

    folder, _ = smoke_run
    assert run_folder.folder_choice_note(folder, folder / run_folder.BEST_MODEL) is None
    bare = tmp_path / "bare"
    shutil.copytree(folder, bare)
    shutil.rmtree(bare / "best")
    assert run_folder.folder_choice_note(bare, bare / run_folder.MODEL) is None
    (bare / run_folder.MODEL).unlink()
    latest, _, steps = run_folder.latest_checkpoint(bare)
    assert chosen_model(str(bare), False) == str(latest)
    shutil.copytree(folder / "best", bare / "best")
    assert run_folder.folder_choice_note(bare, latest) == (
        f"{bare} gives its latest model (checkpoints/model_{steps}_steps.zip); the selected one "
        f"is {bare / run_folder.BEST_MODEL}: pass that file to use it")
    # A file is its own choice; a path that resolves to nothing is left for loading to refuse.
    best = str(folder / run_folder.BEST_MODEL)
    assert chosen_model(best, False) == best
    assert chosen_model(str(tmp_path / "missing"), False) == str(tmp_path / "missing")


def test_exporting_a_best_model_or_checkpoint_names_the_runs_action_layer(
        smoke_run: SmokeRun, tmp_path: Path) -> None:
    """The run's config.yaml is the folder above best/ and checkpoints/: an export of either
    file names the layer the run trained on (it named none before, and the runner then
    assumed v2 for this v1 policy)."""
    folder, _ = smoke_run
    latest, _, _ = run_folder.latest_checkpoint(folder)
    for model in (folder / run_folder.BEST_MODEL, latest):
        out = tmp_path / f"{model.stem}.onnx"
        export_onnx(model, out)
        assert OnnxPolicy(out).action_layer == "v1", model


# -- 2. resuming ---------------------------------------------------------------------------------
def test_resume_continues_the_step_count(smoke_config: TrainConfig, tmp_path: Path) -> None:
    config = dataclasses.replace(smoke_config, total_timesteps=128, checkpoint_every=64)
    folder = tmp_path / "run"
    first = train(config, folder, progress_bar=False)
    assert first.num_timesteps == 128
    assert checkpoint_steps(folder)["model"] == {64, 128}
    before = {steps: digest(folder / "checkpoints" / f"model_{steps}_steps.zip")
              for steps in (64, 128)}

    model = train(config, folder, resume=True, total_timesteps=256, progress_bar=False)
    assert model._num_timesteps_at_start == 128  # continued from the checkpoint, not from 0
    assert model.num_timesteps >= 256
    meta = run_folder.read_meta(folder)
    assert meta["timesteps"] == model.num_timesteps
    assert meta["total_timesteps"] == 256
    steps = checkpoint_steps(folder)
    assert steps["model"] == steps["stats"] == {64, 128, 192, 256}
    for count, value in before.items():  # the earlier checkpoints are kept, untouched
        assert digest(folder / "checkpoints" / f"model_{count}_steps.zip") == value

    # The command line resumes the same way, with a new budget.
    assert main(["train", "--run-dir", str(folder), "--resume", "--total-timesteps", "320",
                 "--no-progress"]) == 0
    assert run_folder.read_meta(folder)["timesteps"] == 320
    assert load_policy(folder).model.num_timesteps == 320
    # A run resumed with --total-timesteps 384 and killed before it got there leaves saves at
    # 320 and the budget 384 in meta.json (written before training): a plain --resume goes
    # on to 384, not back to config.yaml's 128.
    run_folder.write_meta(folder, total_timesteps=384)
    assert load_config(folder / run_folder.CONFIG).total_timesteps == 128
    assert train(config, folder, resume=True, progress_bar=False).num_timesteps == 384

    with pytest.raises(FileExistsError, match="already holds a run"):
        train(config, folder, progress_bar=False)


def test_resume_keeps_the_evaluation_history_and_best(smoke_config: TrainConfig,
                                                      tmp_path: Path) -> None:
    """A resumed run's first evaluation is compared with the best before the interruption."""
    config = dataclasses.replace(smoke_config, total_timesteps=128, checkpoint_every=64,
                                 eval_every=64)
    folder = tmp_path / "run"
    train(config, folder, progress_bar=False)
    before = np.load(folder / "eval" / "evaluations.npz")
    assert list(before["timesteps"]) == [64, 128]
    best_before = float(np.max(before["results"].mean(axis=1)))
    best_file = folder / "best" / "best_model.zip"
    # Make the earlier best unbeatable: a resumed evaluation must not replace best/.
    np.savez(folder / "eval" / "evaluations.npz", timesteps=before["timesteps"],
             results=before["results"] + 1e6, ep_lengths=before["ep_lengths"])
    manifest.record(folder, folder / "eval" / "evaluations.npz")
    best_digest = digest(best_file)
    train(config, folder, resume=True, total_timesteps=192, progress_bar=False)
    after = np.load(folder / "eval" / "evaluations.npz")
    assert list(after["timesteps"]) == [64, 128, 192]  # history kept, one evaluation added
    assert float(np.max(after["results"].mean(axis=1))) > best_before
    assert digest(best_file) == best_digest


def test_a_resume_never_drops_an_evaluation_history_silently(smoke_config: TrainConfig,
                                                             tmp_path: Path) -> None:
    """A kill between the history's atomic write and its manifest entry leaves a complete file
    the manifest does not vouch for: it is kept. One that cannot be read is moved aside."""
    config = dataclasses.replace(smoke_config, total_timesteps=128, checkpoint_every=64,
                                 eval_every=64, select_episodes=0)
    trained = tmp_path / "trained"
    train(config, trained, progress_bar=False)
    for damage in ("not in the manifest", "unreadable"):
        folder = tmp_path / damage.replace(" ", "_")
        shutil.copytree(trained, folder)
        history = folder / "eval" / "evaluations.npz"
        if damage == "not in the manifest":
            manifest.forget(folder, history)
        else:
            history.write_bytes(b"not an npz")
        train(config, folder, resume=True, total_timesteps=192, progress_bar=False)
        after = np.load(history)
        if damage == "not in the manifest":
            assert list(after["timesteps"]) == [64, 128, 192]
        else:
            assert list(after["timesteps"]) == [192]
            [aside] = (folder / "eval").glob("evaluations.unreadable-*.npz")
            assert aside.read_bytes() == b"not an npz"
        assert manifest.matches(folder, history)


def test_best_is_saved_after_the_history_that_holds_its_score(
        smoke_config: TrainConfig, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """SB3 saves a new best before its after-evaluation callback: the history on disk must
    already hold the best's evaluation, or a kill in between would let a resume replace
    best/ with a poorer model."""
    import train.train as trainer

    config = dataclasses.replace(smoke_config, total_timesteps=128, checkpoint_every=64,
                                 eval_every=64, select_episodes=0)
    folder = tmp_path / "run"
    seen: list[tuple[int, list[int]]] = []
    original = trainer.save_model

    def watching(model: BaseAlgorithm, path: Path, run: Path) -> None:
        if Path(path).name == "best_model.zip":
            with np.load(folder / "eval" / "evaluations.npz") as history:
                seen.append((int(model.num_timesteps), history["timesteps"].tolist()))
        original(model, path, run)

    monkeypatch.setattr(trainer, "save_model", watching)
    train(config, folder, progress_bar=False)
    assert seen and all(steps in history for steps, history in seen)


def test_a_resume_keeps_the_evaluation_grid_and_drops_lost_evaluations(
        smoke_config: TrainConfig, tmp_path: Path) -> None:
    """Killed past its last checkpoint (no final save), a run resumes from that checkpoint (64,
    off the evaluation grid of 48). It evaluates where a fresh run would (a study's mean over
    seeds needs one grid), and the evaluation it ran after the checkpoint (96, lost training)
    is not kept twice."""
    config = dataclasses.replace(smoke_config, total_timesteps=128, checkpoint_every=64,
                                 eval_every=48, select_episodes=0)
    folder = tmp_path / "run"
    train(config, folder, progress_bar=False)
    # What a SIGKILL at about 110 steps leaves: the checkpoint at 64, evaluations at 48 and 96.
    for path in (folder / run_folder.MODEL, folder / run_folder.VECNORMALIZE,
                 *run_folder.checkpoint_files(folder, 128)[:2]):
        path.unlink()
    assert run_folder.resume_point(folder)[2] == 64
    train(config, folder, resume=True, total_timesteps=256, progress_bar=False)
    after = np.load(folder / "eval" / "evaluations.npz")
    assert list(after["timesteps"]) == [48, 96, 144, 192, 240]


@pytest.mark.parametrize("signals", [1, 2])
def test_sigterm_saves_and_the_run_resumes(smoke_config: TrainConfig, tmp_path: Path,
                                           signals: int) -> None:
    """A run killed with SIGTERM (started in the background, where SIGINT is ignored) saves its
    model and statistics, and resumes from there; a second SIGTERM 50 ms later (during the save
    or after it: ``timeout`` signals the process and then its group) changes nothing, exit
    status included (CI once saw -SIGTERM here when the save beat the second signal)."""
    import signal
    import time

    # Two subprocess workers: an interrupt between their two results once hung the close.
    config = dataclasses.replace(smoke_config, name="long", total_timesteps=1_000_000,
                                 checkpoint_every=64, eval_every=1_000_000,
                                 env=dataclasses.replace(smoke_config.env, n_envs=2,
                                                         vec_env="subproc"))
    config_path = tmp_path / "long.yaml"
    save_config(config, config_path)
    folder = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "train", "train", "--config", str(config_path), "--run-dir",
         str(folder), "--no-progress"], env=subprocess_env(), cwd=Path(__file__).parents[2],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        deadline = time.monotonic() + 120
        while run_folder.latest_checkpoint(folder) is None:
            assert process.poll() is None, process.stderr.read().decode()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            time.sleep(0.5)
        for _ in range(signals):
            process.send_signal(signal.SIGTERM)
            time.sleep(0.05)
        code = process.wait(timeout=60)
        assert code == 128 + signal.SIGTERM, process.stderr.read().decode()[-3000:]
    finally:
        if process.poll() is None:
            process.kill()
    steps = run_folder.read_meta(folder)["timesteps"]
    assert steps >= 64
    assert load_policy(folder).model.num_timesteps == steps
    # Resumes from the save at the signal, which is past the last checkpoint.
    assert run_folder.resume_point(folder)[2] == steps
    resumed = train(config, folder, resume=True, total_timesteps=steps + 64, progress_bar=False)
    assert resumed._num_timesteps_at_start == steps
    assert resumed.num_timesteps >= steps + 64


def test_a_folder_without_a_save_starts_again_from_its_config(smoke_config: TrainConfig,
                                                             tmp_path: Path) -> None:
    """A run killed before its first checkpoint used to be stuck: --resume found nothing and a
    fresh start raised FileExistsError. --resume now starts it again from its config."""
    folder = tmp_path / "run"
    folder.mkdir()
    save_config(smoke_config, folder / run_folder.CONFIG)
    manifest.record(folder, folder / run_folder.CONFIG)
    model = train(smoke_config, folder, resume=True, total_timesteps=64, progress_bar=False)
    assert model.num_timesteps == 64 and model._num_timesteps_at_start == 0
    assert run_folder.resume_point(folder)[2] == 64
    with pytest.raises(FileExistsError, match="--resume"):
        train(smoke_config, folder, progress_bar=False)
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train(smoke_config, tmp_path / "empty", resume=True, progress_bar=False)
    with pytest.raises(SystemExit):
        main(["train", "--resume"])  # --resume needs --run-dir


def test_a_resume_before_the_first_checkpoint_starts_over(smoke_run: SmokeRun,
                                                          tmp_path: Path) -> None:
    """Killed after its first evaluation (a valid best/) but before its first checkpoint and
    its final save, a run starts again: it loses less than a checkpoint interval."""
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    shutil.rmtree(folder / "checkpoints")
    (folder / run_folder.MODEL).unlink()
    assert run_folder.resume_point(folder) is None
    config = dataclasses.replace(load_config(folder / run_folder.CONFIG), total_timesteps=64)
    model = train(config, folder, resume=True, total_timesteps=64, progress_bar=False)
    assert model._num_timesteps_at_start == 0 and model.num_timesteps == 64


@pytest.mark.parametrize("damage", ["manifest lost", "digests stale"])
def test_a_resume_never_starts_over_on_top_of_damaged_saves(smoke_run: SmokeRun,
                                                            tmp_path: Path, damage: str) -> None:
    """Checkpoints that once completed but no longer match the manifest are a damaged folder:
    a resume refuses, and every file is left as it was (a fresh start would overwrite them)."""
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    if damage == "manifest lost":
        (folder / manifest.MANIFEST).unlink()
    else:
        entries = manifest.read(folder)
        (folder / manifest.MANIFEST).write_text(
            json.dumps({name: "0" * 64 for name in entries}))
    before = {p: digest(p) for p in folder.rglob("*") if p.is_file()}
    with pytest.raises(manifest.ManifestError, match="not starting over"):
        train(load_config(folder / run_folder.CONFIG), folder, resume=True, progress_bar=False)
    assert {p: digest(p) for p in folder.rglob("*") if p.is_file()} == before


def test_latest_checkpoint_skips_damaged_ones(smoke_run: SmokeRun, tmp_path: Path) -> None:
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    assert run_folder.latest_checkpoint(folder)[2] == 256
    model, stats, _ = run_folder.checkpoint_files(folder, 256)
    for damage in (lambda: stats.write_bytes(b""),  # empty (killed at the start of a write)
                   lambda: stats.write_bytes(stats.read_bytes()[:100]),  # truncated
                   lambda: model.write_bytes(model.read_bytes()[:-50]),
                   lambda: manifest.forget(folder, model)):  # written, never recorded
        backup = {p: p.read_bytes() for p in (model, stats, folder / manifest.MANIFEST)}
        damage()
        latest = run_folder.latest_checkpoint(folder)
        assert latest is not None and latest[2] == 128  # the one before
        assert latest[0] == run_folder.checkpoint_files(folder, 128)[0]
        for path, content in backup.items():
            path.write_bytes(content)
    assert run_folder.latest_checkpoint(folder)[2] == 256
    (folder / "checkpoints" / "model_900_steps.zip").touch()  # not a model: skipped
    assert run_folder.latest_checkpoint(folder)[2] == 256


def test_killed_run_resumes_from_latest_complete_checkpoint(smoke_run: SmokeRun,
                                                            tmp_path: Path) -> None:
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    # A kill: no final model, and the last checkpoint's statistics were never written.
    (folder / run_folder.MODEL).unlink()
    (folder / run_folder.VECNORMALIZE).unlink()
    (folder / "checkpoints" / "model_vecnormalize_256_steps.npz").unlink()
    latest = run_folder.latest_checkpoint(folder)
    assert latest is not None and latest[2] == 128

    model = train(load_config(folder / run_folder.CONFIG), folder, resume=True,
                  progress_bar=False)
    assert model._num_timesteps_at_start == 128
    assert model.num_timesteps == 256
    assert run_folder.read_meta(folder)["timesteps"] == 256
    assert (folder / run_folder.MODEL).is_file() and (folder / run_folder.VECNORMALIZE).is_file()
    steps = checkpoint_steps(folder)
    assert steps["model"] == steps["stats"] == {128, 256}


# -- 3. spaces -----------------------------------------------------------------------------------
def test_space_mismatch_names_the_space(smoke_run: SmokeRun) -> None:
    folder, _ = smoke_run
    assert issubclass(SpaceMismatchError, ValueError)
    stand = gym.make(STAND)
    load_policy(folder, stand)  # the env it was trained on: no error
    cases = [(gym.make("Pendulum-v1"), "observation_space"),
             (_ExtraObservation(gym.make(STAND)), "observation_space"),
             (_WiderActions(gym.make(STAND)), "action_space")]
    for env, kind in cases:
        with pytest.raises(SpaceMismatchError, match=f"^{kind} mismatch") as error:
            load_policy(folder, env)
        assert str(getattr(env, kind)) in str(error.value)
        env.close()
    model = load_policy(folder).model
    with pytest.raises(ValueError, match="action_space"):
        check_spaces(model, _WiderActions(stand))
    stand.close()


# -- 4. ONNX parity ------------------------------------------------------------------------------
def test_export_reports_parity(smoke_onnx: tuple[Path, float]) -> None:
    path, worst = smoke_onnx
    assert path.is_file()
    assert 0.0 <= worst <= PARITY_TOLERANCE <= 1e-5
    graph = onnx.load(str(path)).graph
    assert [i.name for i in graph.input] == ["observation"]
    assert [o.name for o in graph.output] == ["action"]


def test_the_export_names_its_action_layer_and_the_runner_holds_to_it(
        smoke_onnx: tuple[Path, float], tmp_path: Path) -> None:
    """The smoke run trained on BonnieStand-v1: its ONNX file says v1; the robot-side runner
    takes it and refuses another; a file without the entry (an older export) leaves the
    choice to the caller, v2 by default."""
    import onnx

    from wbc import InvalidInput
    from wbc.deploy import PolicyRunner
    from wbc.locomotion import RobotDescription
    from wbc.locomotion.onnx_policy import ACTION_LAYER_KEY, OnnxPolicy

    policy = OnnxPolicy(smoke_onnx[0])
    assert policy.action_layer == "v1"
    description = RobotDescription.from_dict(
        json.loads((REPO / "models" / "bonnie_description.json").read_text()))
    assert PolicyRunner(description, policy).action_layer.name == "v1"
    assert PolicyRunner(description, policy, action_layer="v1").action_layer.name == "v1"
    with pytest.raises(InvalidInput, match="trained with the v1 action layer, not v3"):
        PolicyRunner(description, policy, action_layer="v3")
    proto = onnx.load(str(smoke_onnx[0]))
    assert [(e.key, e.value) for e in proto.metadata_props] == [(ACTION_LAYER_KEY, "v1")]
    del proto.metadata_props[:]
    older = tmp_path / "older.onnx"
    onnx.save(proto, str(older))
    unnamed = OnnxPolicy(older)
    assert unnamed.action_layer is None
    assert PolicyRunner(description, unnamed).action_layer.name == "v2"
    assert PolicyRunner(description, unnamed, action_layer="v3").action_layer.name == "v3"


def test_onnx_matches_predict_on_real_observations(smoke_run: SmokeRun,
                                                   smoke_onnx: tuple[Path, float]) -> None:
    folder, _ = smoke_run
    policy, onnx_policy = load_policy(folder), OnnxPolicy(str(smoke_onnx[0]))
    observations = real_observations(onnx_policy, 50)
    assert observations.shape == (50, *gym.make(STAND).observation_space.shape)
    assert np.ptp(observations, axis=0).max() > 0.01  # a trajectory, not one state 50 times

    # The policy's normalisation is VecNormalize's, read from the same statistics.
    vecnormalize = normalization.wrap(DummyVecEnv([lambda: gym.make(STAND)]),
                                      normalization.load(folder / run_folder.VECNORMALIZE),
                                      training=False)
    np.testing.assert_allclose(policy.normalize(observations),
                               vecnormalize.normalize_obs(observations), atol=1e-6)

    expected = np.array([policy.predict(o)[0] for o in observations])
    actual = np.array([onnx_policy.predict(o)[0] for o in observations])
    assert expected.shape == actual.shape == (50, ACTION_SIZE)
    assert np.max(np.abs(expected - actual)) <= 1e-5


def test_onnx_clips_actions(smoke_run: SmokeRun, smoke_onnx: tuple[Path, float],
                            tmp_path: Path) -> None:
    size = load_policy(smoke_run[0]).obs_mean.shape[0]
    signs = np.where(np.arange(size) % 2, 1.0, -1.0)
    extremes = [np.full(size, 1e6), np.full(size, -1e6), 1e6 * signs]
    onnx_policy = OnnxPolicy(str(smoke_onnx[0]))
    for observation in extremes:
        action, _ = onnx_policy.predict(observation.astype(np.float32))
        assert np.isfinite(action).all() and np.all(np.abs(action) <= 1.0)

    # An actor whose raw output lies far outside [-1, 1]: the clip must be in the graph.
    folder = tmp_path / "loud"
    folder.mkdir()
    for name in (run_folder.CONFIG, run_folder.VECNORMALIZE):
        shutil.copy(smoke_run[0] / name, folder / name)
        manifest.record(folder, folder / name)
    model = load_policy(smoke_run[0]).model
    with torch.no_grad():
        model.policy.action_net.weight.mul_(1000.0)
    save_model(model, folder / run_folder.MODEL, folder)
    export_onnx(folder, tmp_path / "loud.onnx", check=False)
    loud, policy = OnnxPolicy(str(tmp_path / "loud.onnx")), load_policy(folder)
    saturated = 0
    for observation in extremes:
        action, _ = loud.predict(observation.astype(np.float32))
        assert np.all(np.abs(action) <= 1.0)
        saturated += int(np.sum(np.abs(action) == 1.0))
        np.testing.assert_allclose(action, policy.predict(observation.astype(np.float32))[0],
                                   atol=1e-4)
    assert saturated > 0


# -- 5. deployment without torch -----------------------------------------------------------------
def test_deploy_runs_across_the_process_boundary_without_torch(
        smoke_onnx: tuple[Path, float]) -> None:
    """``train.deploy.deploy``: the simulator's process and the controller's; the controller's
    imports nothing of mujoco, gymnasium, torch or SB3 (its own sys.modules, reported)."""
    script = textwrap.dedent(f"""
        from train.deploy import deploy
        out = deploy({str(smoke_onnx[0])!r}, episodes=1, seconds=1.0, command=(0, 0, 0),
                     timeout_ms=200)
        print("figures", out["forbidden_imports"], len(out["episodes"]),
              out["simulator"]["samples"] > 100)
    """)
    result = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=subprocess_env(),
                            capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "episode 0 (seed 0):" in result.stdout
    assert "figures [] 1 True" in result.stdout
    assert "imported mujoco, gymnasium, torch, SB3 or bonnie_env: none" in result.stdout


# -- 6. configuration ----------------------------------------------------------------------------
def write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def test_config_rejects_unknown_keys(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="learning_rat"):
        load_config(write_yaml(tmp_path / "a.yaml", {"name": "x", "learning_rat": 1e-3}))
    with pytest.raises(ValueError, match=r"config\.env: unknown keys \['n_env'\]"):
        load_config(write_yaml(tmp_path / "b.yaml", {"name": "x", "env": {"n_env": 2}}))


@pytest.mark.parametrize(("data", "field"), [
    ({"name": "x", "algo": "ddpg"}, "algo"),
    ({"name": "x", "env": {"n_envs": 0}}, "n_envs"),
    ({"name": "x", "env": {"vec_env": "ray"}}, "vec_env"),
    ({"name": "x", "total_timesteps": 0}, "total_timesteps"),
    ({"name": "x", "checkpoint_every": -1}, "checkpoint_every"),
])
def test_config_rejects_bad_values(data: dict, field: str, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=field):
        load_config(write_yaml(tmp_path / "c.yaml", data))


def test_config_dataclasses_validate_directly() -> None:
    with pytest.raises(ValueError, match="n_envs"):
        EnvConfig(n_envs=0)
    with pytest.raises(ValueError, match="algo"):
        TrainConfig(name="x", algo="PPO")
    assert from_dict({"name": "x"}) == TrainConfig(name="x")


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_config_loads(path: Path, tmp_path: Path) -> None:
    config = load_config(path)
    assert config == load_config(path.stem)  # by name, as the command line takes it
    assert config.name == path.stem  # runs/<name> is the file's name
    save_config(config, tmp_path / "config.yaml")
    assert load_config(tmp_path / "config.yaml") == config
    env = gym.make(config.env.id, **config.env.kwargs)  # every kwarg is one the env takes
    env.close()


def test_shipped_config_names_are_found() -> None:
    assert {p.stem for p in CONFIG_DIR.glob("*.yaml")} >= {"smoke_ppo", "walk_ppo", "walk_sac"}


# -- 7. SAC --------------------------------------------------------------------------------------
def test_sac_trains_resumes_and_exports(smoke_config: TrainConfig, tmp_path: Path) -> None:
    config = dataclasses.replace(
        smoke_config, name="smoke_sac", algo="sac", total_timesteps=128,
        algo_kwargs={"learning_starts": 32, "buffer_size": 1000, "batch_size": 32},
        policy_kwargs={"net_arch": [32, 32]}, checkpoint_every=64)
    folder = tmp_path / "run"
    model = train(config, folder, progress_bar=False)
    assert isinstance(model, SAC) and model.num_timesteps == 128
    assert (folder / run_folder.MODEL).is_file() and (folder / run_folder.VECNORMALIZE).is_file()
    steps = checkpoint_steps(folder)
    assert steps["model"] == steps["stats"] == steps["buffer"] == {64, 128}

    # Resuming reloads the checkpoint's replay buffer: 128 old transitions plus 64 new ones,
    # less one: SB3 runs callbacks (the checkpoint) before storing the step's transition.
    resumed = train(config, folder, resume=True, total_timesteps=192, progress_bar=False)
    assert resumed._num_timesteps_at_start == 128 and resumed.num_timesteps == 192
    assert resumed.replay_buffer.size() == 128 - 1 + 64

    policy = load_policy(folder)
    assert isinstance(policy.model, SAC)
    worst = export_onnx(folder, tmp_path / "policy.onnx")
    assert worst <= 1e-5
    onnx_policy = OnnxPolicy(str(tmp_path / "policy.onnx"))
    observations = real_observations(onnx_policy, 20)
    expected = np.array([policy.predict(o)[0] for o in observations])
    actual = np.array([onnx_policy.predict(o)[0] for o in observations])
    assert np.max(np.abs(expected - actual)) <= 1e-5


# -- 8. the scripted baseline --------------------------------------------------------------------
def test_scripted_stand_table() -> None:
    stats = evaluate(ScriptedController("stand"), STAND, episodes=2, seconds=2)
    assert len(stats) == 2
    assert np.mean([s.fell for s in stats]) == 0.0
    assert all(s.length_s == pytest.approx(2.0) for s in stats)
    assert np.mean([s.vx_error_mps for s in stats]) < 0.05
    table = format_table("scripted stand", stats)
    assert re.search(r"fall rate\s+0\.00%", table), table
