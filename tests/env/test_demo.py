"""``python -m bonnie_env.demo``: it says what happened, in units, and records headless."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import pytest

from bonnie_env.demo import Push, describe_command

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("impulse", "side"), [
    ((3.0, 0.0), "from behind"), ((-2.0, 0.0), "from the front"),
    ((0.0, 3.0), "from the right"), ((0.0, -2.5), "from the left"),
])
def test_a_push_is_named_by_size_and_side(impulse: tuple[float, float], side: str) -> None:
    size = abs(sum(impulse))
    assert Push(2.5, impulse).describe(10.0) == f"push {size:.1f} N s {side} at 2.5 s"
    assert Push(2.5, impulse).describe(1.0).endswith("at 0.5 s")  # half-way in a short part


def test_command_carries_units() -> None:
    assert describe_command((0.5, -0.1, 0.25)) == (
        "command forward 0.50 m/s, lateral -0.10 m/s, yaw 0.25 rad/s")


def test_demo_reports_each_part_and_records_without_a_display(tmp_path: Path) -> None:
    environ = {k: v for k, v in os.environ.items()
               if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")}
    video = tmp_path / "out" / "demo.mp4"  # a folder that does not exist yet
    picture = tmp_path / "pictures" / "bonnie.png"
    result = subprocess.run(
        [sys.executable, "-m", "bonnie_env.demo", "--seconds", "1", "--video", str(video),
         "--picture", str(picture)],
        cwd=REPO, env={**environ, "PYTHONPATH": str(REPO)}, capture_output=True, text=True,
        timeout=600)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    parts = re.findall(r"^  (\w+) ", out, flags=re.MULTILINE)
    assert parts == ["stand", "pushed", "step", "walk", "WBC", "forward", "turn"]
    assert "push 3.0 N s from the right at 0.5 s" in out
    assert "command forward 0.20 m/s, lateral 0.00 m/s, yaw 0.00 rad/s" in out
    assert len(re.findall(r"1\.0 s up", out)) == 6 and "fell" not in out
    walked = [float(m) for m in re.findall(r"walked (\d+\.\d+) m \(", out)]
    assert len(walked) == 3 and all(0.05 < w < 1.0 for w in walked)  # 1 s at 0.2-0.5 m/s
    assert video.stat().st_size > 10_000
    assert f"video: {video} (150 frames" in out
    frame = imageio.imread(picture)
    assert frame.shape == (360, 480, 3) and frame.std() > 1.0


def test_the_policy_part_runs_on_the_env_the_policy_was_trained_on(tmp_path: Path) -> None:
    from bonnie_env.versions import trained_on

    assert trained_on(tmp_path) == "BonnieWalk-v1"  # no config: the first shipped policy's
    (tmp_path / "config.yaml").write_text("name: x\nenv:\n  id: BonnieWalk-v2\n")
    assert trained_on(tmp_path) == "BonnieWalk-v2"
    for bad in ("name: x\nenv: {}\n", "name: x\nenv: BonnieWalk-v2\n", "- a\n"):
        (tmp_path / "config.yaml").write_text(bad)
        with pytest.raises(ValueError, match=r"env\.id"):
            trained_on(tmp_path)
    shipped = REPO / "models" / "policies" / "walk"
    assert trained_on(shipped).startswith("BonnieWalk-v")


def test_kernels_cached_tells_a_cold_cache(tmp_path: Path) -> None:
    """The demo announces the compilation when numba's cache is empty (a fresh install)."""
    after_a_step = """
import gymnasium as gym, numpy as np
import bonnie_env
from bonnie_env.demo import kernels_cached
env = gym.make("BonnieStand-v1")
env.reset(seed=0)
print(kernels_cached(), end=" ")
env.step(np.zeros(env.action_space.shape, np.float32))
print(kernels_cached())
"""
    environ = {**os.environ, "PYTHONPATH": str(REPO)}
    warm = subprocess.run([sys.executable, "-c", after_a_step], cwd=REPO, env=environ,
                          capture_output=True, text=True, timeout=600)
    assert warm.stdout.split()[-1] == "True", warm.stderr  # compiled (if needed) and cached
    code = "from bonnie_env.demo import kernels_cached; print(kernels_cached())"
    cold = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          env={**environ, "NUMBA_CACHE_DIR": str(tmp_path / "empty")},
                          text=True, timeout=120)
    assert cold.stdout.strip() == "False", cold.stderr


def test_demo_without_the_train_extra_runs_the_scripted_part_and_says_why() -> None:
    code = ("import sys; sys.modules['onnxruntime'] = None; "
            "sys.argv = ['demo', '--seconds', '0.2']; "
            "from bonnie_env.demo import main; main()")
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)}, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "  walk     command forward 0.20 m/s" in result.stdout
    assert ("shipped policy skipped: OnnxPolicy needs onnxruntime, from the 'deploy' extra: "
            'run pip install -e ".[deploy]"') in result.stdout
