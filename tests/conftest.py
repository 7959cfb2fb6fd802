"""Fixtures every test folder shares.

The repository's scripts (``scripts/``, ``benchmarks/``) are run by path, not installed as a
package, so a test that calls their functions loads them by path too: through ``load_script``
here, once, rather than each test file repeating importlib's three steps
(``tests/script_loading.py``, which also holds the fixture's type for the test files).
"""

from __future__ import annotations

import pytest

from script_loading import LoadScript, script_loader


@pytest.fixture(scope="session")
def load_script() -> LoadScript:
    """``load_script("scripts/carry_run.py")``: that file, relative to the repository root, executed
    as a module (once per session and path) and returned."""
    return script_loader()
