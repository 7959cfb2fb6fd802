"""Loading the repository's scripts by path, for the tests that call their functions.

``scripts/`` and ``benchmarks/`` are run by path, not installed as a package, so a test loads
them by path too: through the ``load_script`` fixture (``tests/conftest.py``), whose type,
``LoadScript``, the test files import from here: a conftest would be imported as ``conftest``,
a name that ``tests/train/conftest.py`` shares.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parents[1]

LoadScript = Callable[[str], ModuleType]
"""``load_script("scripts/carry_run.py")``: that file, relative to the repository root,
executed as a module and returned."""


def script_loader() -> LoadScript:
    """A ``LoadScript`` that executes each path once and returns the same module after.

    Returns
    -------
    LoadScript
        The loader; it raises ``FileNotFoundError`` for a path that is not a file under the
        repository root, and ``ImportError`` where Python cannot load the file.
    """
    loaded: dict[str, ModuleType] = {}

    def load(relative: str) -> ModuleType:
        if relative not in loaded:
            path = REPO / relative
            if not path.is_file():
                raise FileNotFoundError(f"no script {path}")
            spec = importlib.util.spec_from_file_location(path.stem, path)
            if spec is None or spec.loader is None:
                raise ImportError(f"{path}: not a Python file importlib can load")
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
