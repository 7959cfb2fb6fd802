"""scripts/carry_run.py: what a stopped run needs to go on in a later session."""

from __future__ import annotations

import shutil
from pathlib import Path

from stable_baselines3.common.base_class import BaseAlgorithm

from train import manifest, run_folder

from script_loading import LoadScript

SmokeRun = tuple[Path, BaseAlgorithm]


def test_the_carried_files_resume_and_keep_the_selection(smoke_run: SmokeRun,
                                                         load_script: LoadScript,
                                                         tmp_path: Path) -> None:
    folder = tmp_path / "run"
    shutil.copytree(smoke_run[0], folder)
    # A damaged checkpoint is not carried: the others are.
    newest = run_folder.checkpoint_steps(folder)[0]
    damaged, _, _ = run_folder.checkpoint_files(folder, newest)
    damaged.write_bytes(b"half a zip")
    files = set(load_script("scripts/carry_run.py").carried_files(folder, checkpoints=4))
    names = {p.relative_to(folder).as_posix() for p in files}
    resume = run_folder.resume_point(folder)
    assert {resume[0], resume[1]} <= files
    assert {run_folder.CONFIG, run_folder.META, manifest.MANIFEST, "select/selection.json",
            "select/selection.csv", "eval/evaluations.npz"} <= names
    assert damaged not in files
    for path in files:  # every carried model is one the manifest vouches for
        if path.suffix == ".zip":
            manifest.check(folder, path)
