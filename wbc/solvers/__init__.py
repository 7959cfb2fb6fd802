"""QP backends for the controller, and the registry that finds the installed ones.

Each backend lives in its own module (trailing underscore, so ``osqp_`` does not shadow ``osqp``)
and is imported lazily: a missing solver package only removes its name from
:data:`available_solvers`.

- ``native``: the project's own compiled dual active-set solver
  (:mod:`wbc.solvers.dual_active_set`), always available. It is not a :class:`QPBackend`: the
  controller runs it inside the compiled tick (:func:`wbc.kernels.wbc_solve`), so
  :func:`make_backend` refuses it.
- ``daqp``, ``osqp``, ``quadprog``, ``proxqp``: direct interfaces, set up once and warm-started.
  DAQP also runs inside the compiled tick, through its C library (:mod:`wbc.solvers.daqp_c`),
  where that binding loads and no ``solver_options`` are given.
- every other name in ``qpsolvers.available_solvers``: through ``qpsolvers.solve_qp``.
- ``qpsolvers:NAME``: force the ``qpsolvers.solve_qp`` path for any installed ``NAME``.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wbc.exceptions import SolverNotAvailable
from wbc.solvers.backend import QPBackend

#: Direct backends: registry name -> (module of the solver package, backend module, class).
_DIRECT = {
    "daqp": ("daqp", "wbc.solvers.daqp_", "DAQPBackend"),
    "osqp": ("osqp", "wbc.solvers.osqp_", "OSQPBackend"),
    "quadprog": ("quadprog", "wbc.solvers.quadprog_", "QuadprogBackend"),
    "proxqp": ("proxsuite", "wbc.solvers.proxqp_", "ProxQPBackend"),
}


#: The solver that runs inside ``wbc.kernels`` rather than behind the backend interface.
NATIVE = "native"


def _find_available() -> tuple[str, ...]:
    names = [NATIVE] + [name for name, (package, _, _) in _DIRECT.items()
             if importlib.util.find_spec(package) is not None]
    try:
        import qpsolvers
    except ImportError:
        return tuple(names)
    generic = list(qpsolvers.available_solvers)
    names += [name for name in generic if name not in names]
    names += [f"qpsolvers:{name}" for name in generic]
    return tuple(names)


#: Names accepted by ``WBCConfig.solver`` on this machine.
available_solvers: tuple[str, ...] = _find_available()


def make_backend(
    name: str, constraint_matrix: NDArray[np.float64], options: Mapping[str, Any]
) -> QPBackend:
    """Build the backend called ``name`` for the constraint matrix ``C``.

    Raises
    ------
    SolverNotAvailable
        If ``name`` is not in :data:`available_solvers`.
    """
    if name not in available_solvers:
        raise SolverNotAvailable(
            f"solver: {name!r} is not an installed backend; available: {sorted(available_solvers)}"
        )
    if name == NATIVE:
        raise SolverNotAvailable(
            "solver: 'native' has no QPBackend; SingleRigidBodyWBC runs it through wbc.kernels")
    if name in _DIRECT:
        _, module, cls = _DIRECT[name]
        return getattr(importlib.import_module(module), cls)(constraint_matrix, options)
    from wbc.solvers.qpsolvers_ import PREFIX, QpsolversBackend

    return QpsolversBackend(constraint_matrix, options, name.removeprefix(PREFIX))


__all__ = ["QPBackend", "available_solvers", "make_backend"]
