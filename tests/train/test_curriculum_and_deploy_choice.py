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


def _policy_folder(tmp_path: Path, env_id: str | None, **kwargs: object) -> Path:
    folder = tmp_path / (f"{env_id}{sorted(kwargs)}" if env_id else "bare")
    folder.mkdir()
    onnx = folder / "policy.onnx"
    onnx.write_bytes(b"")
    if env_id is not None:
        save_config(TrainConfig(name="p", env=EnvConfig(id=env_id, kwargs=kwargs)),
                    folder / "config.yaml")
    return onnx


def test_deploy_picks_the_action_layer_the_policy_was_trained_with(tmp_path, capsys) -> None:
    assert choose_action_layer(_policy_folder(tmp_path, "BonnieWalk-v1"), "auto") == "v1"
    assert choose_action_layer(_policy_folder(tmp_path, "BonnieStand-v1"), "auto") == "v1"
    assert choose_action_layer(_policy_folder(tmp_path, "BonnieWalk-v2"), "auto") == "v2"
    # The config's own argument wins over the id's: the v3 layer trained on a v2 id.
    v3 = _policy_folder(tmp_path, "BonnieWalk-v2", action_layer="v3")
    assert choose_action_layer(v3, "auto") == "v3"
    bare = _policy_folder(tmp_path, None)
    assert choose_action_layer(bare, "auto") == "v2"
    assert "--action-layer v1" in capsys.readouterr().err  # says it could not tell
    for name in ("v1", "v2", "v3"):
        assert choose_action_layer(bare, name) == name
    with pytest.raises(ValueError, match="action_layer"):
        choose_action_layer(bare, "v4")
