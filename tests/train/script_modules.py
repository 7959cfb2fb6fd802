"""``scripts/<name>.py`` as a module, for the tests of a script's functions.

A module of its own, not ``conftest.py`` (see ``tests/wbc/wbc_testing.py``: every folder's
conftest is imported under one name).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"


def import_script(name: str) -> ModuleType:
    """``scripts/<name>.py`` imported (the scripts folder is no package)."""
    sys.path.insert(0, str(SCRIPTS))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(SCRIPTS))
