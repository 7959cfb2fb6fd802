"""Nothing a user points at is unpickled: crafted files never run code, and each refusal is clear.

Each attack writes a pickle whose unpickling would create a marker file; every test asserts
that the marker does not exist afterwards, as well as the error it expects.
"""

from __future__ import annotations

import base64
import io
import json
import pathlib
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from train import manifest, normalization, run_folder, safe_load
from train.__main__ import main
from train.config import EnvConfig, check_env_id
from train.convert import convert
from train.policy import SpaceMismatchError, check_spaces, load_policy
from train.train import ship, train

STAND = "BonnieStand-v1"
REPO = Path(__file__).resolve().parents[2]
SmokeRun = tuple[Path, BaseAlgorithm]


class _Touch:
    """Unpickling this creates ``path``: the stand-in for arbitrary code."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple:
        return (pathlib.Path.touch, (pathlib.Path(self.path),))


def _payload(marker: Path) -> dict[str, str]:
    blob = base64.b64encode(cloudpickle.dumps(_Touch(marker))).decode()
    return {":type:": "<class 'abc.ABCMeta'>", ":serialized:": blob}


def _rewrite_data(model: Path, change: dict) -> None:
    """Replace entries of a model zip's ``data`` JSON in place."""
    with zipfile.ZipFile(model) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    data.update(change)
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(model, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)


@pytest.fixture
def run_copy(smoke_run: SmokeRun, tmp_path: Path) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    return folder


def test_saved_files_hold_no_pickle(smoke_run: SmokeRun) -> None:
    folder = smoke_run[0]
    assert not list(folder.rglob("*.pkl"))
    for model in folder.rglob("*.zip"):
        assert safe_load.serialized_keys(safe_load.read_data(model)) == [], model
    for stats in folder.rglob("*vecnormalize*.npz"):
        with np.load(stats, allow_pickle=False) as data:  # raises on object arrays
            assert set(normalization.FIELDS) <= set(data.files)


@pytest.mark.parametrize("key", ["policy_class", "observation_space", "lr_schedule",
                                 "clip_range", "_last_obs", "ep_info_buffer"])
def test_a_crafted_serialized_entry_is_never_unpickled(run_copy: Path, tmp_path: Path,
                                                       key: str) -> None:
    marker = tmp_path / "pwned"
    model = run_copy / run_folder.MODEL
    payload = _payload(marker)
    if key == "observation_space":  # keep the readable fields the loader rebuilds from
        payload = {**safe_load.read_data(model)[key], ":serialized:": payload[":serialized:"]}
    _rewrite_data(model, {key: payload})
    manifest.record(run_copy, model)  # an attacker can rewrite the manifest too
    policy = load_policy(run_copy, gym.make(STAND))
    assert policy.model.observation_space.shape == (54,)
    assert not marker.exists()


def test_an_unknown_serialized_entry_is_refused(run_copy: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    for each in run_copy.rglob("*.zip"):  # final, best and checkpoints
        _rewrite_data(each, {"features_extractor_class": _payload(marker)})
        manifest.record(run_copy, each)
    with pytest.raises(safe_load.UnsafeModelError, match="features_extractor_class"):
        load_policy(run_copy)
    with pytest.raises(safe_load.UnsafeModelError):
        train(None, run_copy, resume=True, progress_bar=False)  # type: ignore[arg-type]
    assert not marker.exists()


def test_the_cli_verbs_refuse_and_exit_non_zero(run_copy: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    model = run_copy / run_folder.MODEL
    _rewrite_data(model, {"evil": _payload(marker)})
    manifest.record(run_copy, model)
    for best in (run_copy / "best" / "best_model.zip",):
        _rewrite_data(best, {"evil": _payload(marker)})
        manifest.record(run_copy, best)
    for argv in (["eval", "--policy", str(run_copy), "--env", STAND, "--episodes", "1",
                  "--seconds", "0.1"],
                 ["export", "--policy", str(run_copy), "--out", str(tmp_path / "p.onnx")],
                 ["ship", "--run-dir", str(run_copy), "--out", str(tmp_path / "shipped")]):
        result = subprocess.run([sys.executable, "-m", "train", *argv], cwd=REPO,
                                capture_output=True, text=True, timeout=180)
        assert result.returncode != 0, argv
        assert "UnsafeModelError" in result.stderr and "'evil'" in result.stderr, argv
    assert not marker.exists()
    assert not (tmp_path / "shipped" / "model.zip").exists()  # nothing was shipped


def test_a_crafted_vecnormalize_pickle_is_ignored(run_copy: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    (run_copy / run_folder.VECNORMALIZE).unlink()
    (run_copy / run_folder.LEGACY_VECNORMALIZE).write_bytes(pickle.dumps(_Touch(marker)))
    policy = load_policy(run_copy)  # best/ is the next valid pair; the pickle is not read
    assert policy.model.num_timesteps > 0
    assert not marker.exists()
    with pytest.raises(FileNotFoundError):
        load_policy(run_copy / run_folder.MODEL)  # its own statistics are the pickle only
    assert not marker.exists()
    # --trust-pickle is what it says: the pickle runs.
    with pytest.raises(AttributeError):  # the payload returns None, not statistics
        load_policy(run_copy / run_folder.MODEL, trust_pickle=True)
    assert marker.exists()


def test_an_object_array_in_an_npz_is_refused(run_copy: Path) -> None:
    stats = run_copy / run_folder.VECNORMALIZE
    arrays = dict(np.load(stats))
    arrays["obs_mean"] = np.array([object()] * 3, dtype=object)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    stats.write_bytes(buffer.getvalue())
    with pytest.raises(normalization.StatisticsError, match=r"obs_mean|pickle"):
        normalization.load(stats)


def test_a_changed_file_fails_the_manifest(run_copy: Path) -> None:
    model = run_copy / run_folder.MODEL
    content = bytearray(model.read_bytes())
    content[len(content) // 2] ^= 0xFF
    model.write_bytes(bytes(content))
    with pytest.raises(manifest.ManifestError, match="sha256"):
        load_policy(model)
    policy = load_policy(run_copy)  # the folder falls back to best/, which is intact
    assert policy.model is not None
    (run_copy / manifest.MANIFEST).unlink()
    with pytest.raises(manifest.ManifestError, match="convert"):
        load_policy(run_copy)


def test_ship_writes_a_manifest_and_no_pickle(smoke_run: SmokeRun, tmp_path: Path) -> None:
    out = ship(smoke_run[0], tmp_path / "shipped")
    entries = manifest.read(out)
    assert set(entries) == {"model.zip", "vecnormalize.npz", "config.yaml", "meta.json",
                            "policy.onnx"}
    for name in entries:
        manifest.check(out, out / name)
    assert not list(out.rglob("*.pkl"))


def _legacy_folder(smoke_run: SmokeRun, folder: Path) -> None:
    """A folder as the code before this change wrote it: SB3's own save and a pickle."""
    folder.mkdir()
    shutil.copy(smoke_run[0] / run_folder.CONFIG, folder / run_folder.CONFIG)
    model = load_policy(smoke_run[0]).model
    model.save(str(folder / run_folder.MODEL))  # with its :serialized: entries
    stats = normalization.load(smoke_run[0] / run_folder.VECNORMALIZE)
    venv = normalization.wrap(DummyVecEnv([lambda: gym.make(STAND)]), stats)
    venv.save(str(folder / run_folder.LEGACY_VECNORMALIZE))


def test_old_folders_need_trust_pickle_and_convert(smoke_run: SmokeRun, tmp_path: Path) -> None:
    folder = tmp_path / "old"
    _legacy_folder(smoke_run, folder)
    assert safe_load.serialized_keys(safe_load.read_data(folder / run_folder.MODEL))
    with pytest.raises(FileNotFoundError):
        load_policy(folder)
    with pytest.raises(manifest.ManifestError, match="convert"):
        train(None, folder, resume=True, progress_bar=False)  # type: ignore[arg-type]
    trusted = load_policy(folder, trust_pickle=True)
    with pytest.raises(SystemExit):  # convert insists on the flag
        main(["convert", "--policy", str(folder)])
    assert main(["convert", "--policy", str(folder), "--trust-pickle"]) == 0
    assert not list(folder.rglob("*.pkl"))
    assert safe_load.serialized_keys(safe_load.read_data(folder / run_folder.MODEL)) == []
    converted = load_policy(folder)
    observations = np.random.default_rng(0).normal(size=(10, 54)).astype(np.float32)
    for observation in observations:
        np.testing.assert_array_equal(converted.predict(observation)[0],
                                      trusted.predict(observation)[0])
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    recorded: list[object] = []
    original_record = manifest.record
    manifest.record = lambda *args: recorded.append(args)  # type: ignore[assignment]
    try:
        convert(folder)  # a second time writes nothing, vouches for nothing anew
    finally:
        manifest.record = original_record  # type: ignore[assignment]
    assert recorded == []
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before
    assert load_policy(folder).model.num_timesteps == trusted.model.num_timesteps


def test_convert_keeps_the_evaluation_metrics_floating_point(smoke_run: SmokeRun,
                                                             tmp_path: Path) -> None:
    """Only step counts and episode lengths are integers: fall rates, forward errors (NaN
    where an episode had none) and the clock must survive the conversion as they were."""
    folder = tmp_path / "old"
    _legacy_folder(smoke_run, folder)
    (folder / "eval").mkdir()
    arrays = {"timesteps": np.array([64, 128]), "results": np.array([[1.5], [2.5]]),
              "ep_lengths": np.array([[50], [50]]), "falls": np.array([[0.0], [1.0]]),
              "forward_error_mps": np.array([[0.05], [np.nan]]),
              "elapsed_s": np.array([12.7, 25.3])}
    np.savez(folder / run_folder.EVALUATIONS, **arrays)
    convert(folder)
    with np.load(folder / run_folder.EVALUATIONS, allow_pickle=False) as data:
        for name, expected in arrays.items():
            np.testing.assert_array_equal(data[name], expected)
            assert data[name].dtype.kind == ("i" if name in ("timesteps", "ep_lengths")
                                             else "f"), name


def test_the_committed_policies_load_without_pickle() -> None:
    policies = REPO / "models" / "policies"
    names = ("walk", "walk_v4", "walk_v3", "walk_v2", "walk_v1")
    for folder in (*(policies / name for name in names),
                   REPO / "examples" / "runs" / "walk_ppo"):
        assert not list(folder.rglob("*.pkl")), folder
        entries = manifest.read(folder)
        for name in entries:
            manifest.check(folder, folder / name)
        policy = load_policy(folder, gym.make("BonnieWalk-v1"))
        assert policy.obs_mean.shape == (54,)


@pytest.mark.parametrize("env_id", ["tests_marker_module:Env", "os:system", "NoSuchEnv-v0",
                                    7])
def test_env_ids_name_registered_envs_only(env_id: object) -> None:
    with pytest.raises(ValueError, match="registered"):
        EnvConfig(id=env_id)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="registered"):
        check_env_id(env_id)
    assert "tests_marker_module" not in sys.modules
    assert check_env_id(STAND) == STAND


def test_space_checks_compare_types_and_bounds(smoke_run: SmokeRun) -> None:
    model = load_policy(smoke_run[0]).model

    class _Spaces:
        def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
            self.observation_space, self.action_space = observation_space, action_space

    observation = model.observation_space
    cases = {
        "action_space": [gym.spaces.MultiDiscrete([3] * 11), gym.spaces.Box(-1, 1, (11,)),
                         gym.spaces.Box(-1.0, 1.0, (11,), np.float64)],
        "observation_space": [gym.spaces.MultiDiscrete([5] * 54),
                              gym.spaces.Box(-10.0, 10.0, (54,), np.float32)],
    }
    for kind, spaces in cases.items():
        for space in spaces:
            env = (_Spaces(observation, space) if kind == "action_space"
                   else _Spaces(space, model.action_space))
            if space == getattr(model, kind) and type(space) is type(getattr(model, kind)):
                continue
            with pytest.raises(SpaceMismatchError, match=kind):
                check_spaces(model, env)
    check_spaces(model, _Spaces(observation, model.action_space))


def test_safe_load_rebuilds_what_sb3_would_unpickle(smoke_run: SmokeRun, tmp_path: Path) -> None:
    path = tmp_path / "plain.zip"
    original = load_policy(smoke_run[0]).model
    original.save(str(path))  # SB3's own file, blobs included
    trusted = PPO.load(str(path), device="cpu")
    safe = safe_load.load_model(path, PPO, {}, device="cpu")
    assert safe.observation_space == trusted.observation_space
    assert safe.action_space == trusted.action_space
    assert safe.lr_schedule(0.5) == trusted.lr_schedule(0.5)
    assert safe.clip_range(0.5) == trusted.clip_range(0.5)
    assert safe.num_timesteps == trusted.num_timesteps


def test_vecnormalize_statistics_round_trip(tmp_path: Path) -> None:
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(STAND)]), gamma=0.97, clip_obs=7.0)
    venv.reset()
    for _ in range(5):
        venv.step(np.zeros((1, 11), np.float32))
    normalization.save(venv, tmp_path / "s.npz", timesteps=5)
    stats = normalization.load(tmp_path / "s.npz")
    again = normalization.wrap(DummyVecEnv([lambda: gym.make(STAND)]), stats)
    np.testing.assert_array_equal(again.obs_rms.mean, venv.obs_rms.mean)
    np.testing.assert_array_equal(again.obs_rms.var, venv.obs_rms.var)
    assert again.obs_rms.count == venv.obs_rms.count and again.ret_rms.count == venv.ret_rms.count
    assert (again.gamma, again.clip_obs, stats["timesteps"]) == (0.97, 7.0, 5)
    observations = np.random.default_rng(1).normal(size=(4, 54))
    np.testing.assert_array_equal(again.normalize_obs(observations),
                                  venv.normalize_obs(observations))


@pytest.mark.parametrize(("data", "field"), [
    ({"name": "x", "total_timesteps": 1e39}, "total_timesteps"),
    ({"name": "x", "seed": "0"}, "seed"),
    ({"name": "x", "env": {"n_envs": True}}, "n_envs"),
    ({"name": "x", "env": {"kwargs": [1, 2]}}, "kwargs"),
    ({"name": "x", "env": {"id": "os:system"}}, "env.id"),
])
def test_config_types_are_checked(data: dict, field: str) -> None:
    from train.config import from_dict

    with pytest.raises(ValueError, match=field):
        from_dict(data)
