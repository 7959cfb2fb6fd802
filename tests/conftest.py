"""Fixtures every test folder shares.

The repository's scripts (``scripts/``, ``benchmarks/``) are run by path, not installed as a
package, so a test that calls their functions loads them by path too:
through ``load_script`` here, once, rather than each test file repeating importlib's three steps.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def load_script() -> Callable[[str], ModuleType]:
    """``load_script("scripts/carry_run.py")``: that file, relative to the repository root, executed
    as a module (once per session and path) and returned."""
    loaded: dict[str, ModuleType] = {}

    def load(relative: str) -> ModuleType:
        if relative not in loaded:
            path = REPO / relative
            if not path.is_file():
                raise FileNotFoundError(f"no script {path}")
            spec = importlib.util.spec_from_file_location(path.stem, path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            # Registered before it runs, as an import would: a dataclass looks its module up.
            sys.modules[spec.name] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[spec.name]  # as a failed import leaves nothing behind
                raise
            loaded[relative] = module
        return loaded[relative]

    return load
