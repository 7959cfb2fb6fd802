"""The difficulty curriculum's level, and which action layer ``train deploy`` runs a policy
with."""

from __future__ import annotations

from pathlib import Path

import pytest

from train.config import EnvConfig, TrainConfig, save_config
from train.curriculum import check_curriculum, difficulty
from train.deploy import choose_action_layer


def test_the_level_rises_linearly_to_one_and_stays() -> None:
    assert difficulty(0, 0.3, 1000) == 0.3
    assert difficulty(500, 0.3, 1000) == pytest.approx(0.65)
    assert difficulty(1000, 0.3, 1000) == 1.0
    assert difficulty(5000, 0.3, 1000) == 1.0
    assert check_curriculum({}) == {}
    assert check_curriculum({"start": 0, "full_at_steps": 10}) == {"start": 0.0,
                                                                  "full_at_steps": 10}
    for bad in ({"start": 1.5, "full_at_steps": 10}, {"start": 0.2, "full_at_steps": 0},
                {"start": 0.2}, {"start": 0.2, "full_at_steps": 10, "end": 1}):
        with pytest.raises(ValueError, match="curriculum"):
            check_curriculum(bad)


def _policy_folder(tmp_path: Path, env_id: str | None) -> Path:
    folder = tmp_path / (env_id or "bare")
    folder.mkdir()
    onnx = folder / "policy.onnx"
    onnx.write_bytes(b"")
    if env_id is not None:
        save_config(TrainConfig(name="p", env=EnvConfig(id=env_id)), folder / "config.yaml")
    return onnx


@pytest.mark.parametrize(("env_id", "layer"), [
    ("BonnieWalk-v1", "v1"), ("BonnieStand-v1", "v1"), ("BonnieWalk-v2", "v2"),
    ("BonnieStand-v2", "v2"), ("BonnieWalk-v3", "v3"), ("BonnieStand-v3", "v3"),
    ("BonnieWalk-v4", "v4"), ("BonnieStand-v4", "v4"), ("BonnieWalk-v5", "v4"),
    ("BonnieStand-v5", "v4"), ("BonnieWalk-v6", "v4"), ("BonnieStand-v6", "v4"),
    ("BonnieWalk-v7", "v5"), ("BonnieStand-v7", "v5"), ("BonnieWalk-v8", "v4"),
    ("BonnieStand-v8", "v4"), ("BonnieWalk-v9", "v4"), ("BonnieStand-v9", "v4"),
    ("BonnieJointWalk-v2", None),  # no action layer: left to the controller
])
def test_deploy_picks_the_action_layer_the_policy_was_trained_with(tmp_path, env_id: str,
                                                                   layer: str | None) -> None:
    import gymnasium

    assert choose_action_layer(_policy_folder(tmp_path, env_id), "auto") == layer
    if layer is not None:  # and the id builds that layer
        env = gymnasium.make(env_id)
        assert env.unwrapped.action_layer.name == layer
        env.close()


def test_without_a_config_the_controller_decides_and_asking_wins(tmp_path, capsys) -> None:
    bare = _policy_folder(tmp_path, None)
    assert choose_action_layer(bare, "auto") is None
    assert "the ONNX file names" in capsys.readouterr().err  # says it could not tell
    for name in ("v1", "v2", "v3", "v4", "v5"):
        assert choose_action_layer(bare, name) == name
    with pytest.raises(ValueError, match="action_layer"):
        choose_action_layer(bare, "v6")


def test_a_config_may_not_set_the_action_layer_beside_its_id() -> None:
    with pytest.raises(ValueError, match="action_layer belongs to the env's version"):
        EnvConfig(id="BonnieWalk-v2", kwargs={"action_layer": "v3"})


def test_the_deploy_commands_offer_every_action_layer() -> None:
    """``train deploy --action-layer`` lists its choices by hand (its parser imports no
    controller code), ``python -m wbc.deploy``'s come from the table: both must be the layers
    there are."""
    import subprocess
    import sys

    from wbc.locomotion import ACTION_LAYERS

    for command, extra in ((["-m", "train", "deploy", "--onnx", "x.onnx"], ["auto"]),
                           (["-m", "wbc.deploy", "--onnx", "x", "--description", "y",
                             "--port", "1"], [])):
        done = subprocess.run([sys.executable, *command, "--action-layer", "v0"],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 2
        offered = done.stderr.rsplit("choose from", 1)[1]
        assert sorted(c.strip(" '\n)") for c in offered.split(",")) == sorted(
            [*extra, *ACTION_LAYERS]), done.stderr


def test_each_shipped_policy_file_names_the_layer_its_config_trained_it_on() -> None:
    pytest.importorskip("onnxruntime")
    from bonnie_env.robot import model_dir
    from train.deploy import trained_action_layer
    from wbc.locomotion.onnx_policy import OnnxPolicy

    shipped = sorted((model_dir() / "policies").glob("*/policy.onnx"))
    assert len(shipped) >= 2
    for onnx in shipped:
        assert OnnxPolicy(onnx).action_layer == trained_action_layer(onnx) is not None, onnx
