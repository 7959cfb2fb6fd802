"""What one controller tick returns."""

from __future__ import annotations

import enum
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray


class WBCStatus(enum.Enum):
    """Outcome of one tick. Either way ``u`` is finite and satisfies the constraints."""

    #: The QP backend returned a finite solution that satisfies the constraints.
    SOLVED = "solved"
    #: The backend failed (raised, did not converge, or returned NaN or an infeasible point);
    #: ``u`` is the static support wrench of :func:`wbc.fallback.static_support_wrench`.
    FALLBACK = "fallback"


class WBCResult(NamedTuple):
    """The feet's wrenches for one tick, with what is needed to log and check them.

    Immutable (a named tuple: about five times cheaper to build than a frozen dataclass, and it is
    built on every tick); ``u`` is a read-only array.

    Attributes
    ----------
    u
        ``[f_rx, f_ry, f_rz, tau_r, f_lx, f_ly, f_lz, tau_l]`` (N, N m, world): what the ground
        must exert on each foot. A swing foot's entries are exactly zero.
    status
        :class:`WBCStatus`.
    solve_time_s
        Wall time of the whole tick inside ``solve`` (s).
    b_d
        The target ``[m (xdd_d - g); R I_b R^T omegadot_d]`` (N; N m).
    residual
        ``A u - b_d`` (N; N m): how far the wrenches fall short of the desired motion.
    a_com_desired_world_mps2, omegadot_desired_world_radps2
        The PD laws' outputs (feed-forward included) that ``b_d`` was built from.
    message
        Why the fallback was used; empty when solved.
    """

    u: NDArray[np.float64]
    status: WBCStatus
    solve_time_s: float
    b_d: NDArray[np.float64]
    residual: NDArray[np.float64]
    a_com_desired_world_mps2: NDArray[np.float64]
    omegadot_desired_world_radps2: NDArray[np.float64]
    message: str = ""

    @property
    def wrench_right(self) -> NDArray[np.float64]:
        """Right foot's ``[f_x, f_y, f_z, tau_z]`` (N, N m, world)."""
        return self.u[0:4]

    @property
    def wrench_left(self) -> NDArray[np.float64]:
        """Left foot's ``[f_x, f_y, f_z, tau_z]`` (N, N m, world)."""
        return self.u[4:8]

    @property
    def solved(self) -> bool:
        """Whether the QP solution (not the fallback) was returned."""
        return self.status is WBCStatus.SOLVED
