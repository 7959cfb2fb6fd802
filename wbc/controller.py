"""The controller that ties the seed's equations together: one QP per control tick."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc import kernels
from wbc._checks import as_array
from wbc.config import WBCConfig
from wbc.constraints import (
    _constraint_bounds,
    as_contact,
    constraint_matrix,
    refused_foot,
)
from wbc.exceptions import InvalidInput, SolverFailure
from wbc.fallback import static_support_wrench
from wbc.result import WBCResult, WBCStatus
from wbc.solvers import NATIVE, dual_active_set, make_backend
from wbc.state import Reference, RigidBodyState

_CONTACTS = ((True, True), (True, False), (False, True), (False, False))


class _ContactMode:
    """Everything about one contact state that is fixed for the controller's lifetime."""

    def __init__(self, contact: tuple[bool, bool], config: WBCConfig, backend: Any | None) -> None:
        self.contact = contact
        self.stance = np.array(contact, dtype=float)
        self.lower, self.upper = _constraint_bounds(
            contact, config.fz_min_n, config.fz_max_n, config.tau_z_min_nm, config.tau_z_max_nm
        )
        self.backend_bounds = (None if backend is None
                               else backend.prepare_bounds(self.lower, self.upper))


class SingleRigidBodyWBC:
    """Single-rigid-body whole-body controller (the seed's QP), stateful across ticks.

    Each :meth:`solve` evaluates the PD laws, builds ``A`` and ``b_d``, assembles the QP, solves it
    with the configured backend (an external one set up once and warm-started; ``native`` and
    DAQP's C solver inside the compiled tick) and checks the answer. The previous
    output ``u_prev`` feeds the seed's ``beta`` term; :meth:`reset` clears it.

    Parameters
    ----------
    config
        Validated parameters; the controller keeps it and never mutates it. Default
        ``WBCConfig()``.

    Notes
    -----
    Safety: the returned ``u`` is always finite and inside the constraint set of the requested
    contact state, to within ``1e-6`` of the force scale (``max(fz_max, m g)``, so 0.3 mN by
    default: the slack a tolerance-based backend such as OSQP needs; DAQP's answers are exact).
    If the backend raises, fails to converge, or returns a non-finite or infeasible point, the
    tick answers with :func:`wbc.fallback.static_support_wrench` (each stance foot
    carries its lever-rule share of the weight straight up) and ``status = FALLBACK``. Inputs that
    are themselves invalid raise :class:`wbc.InvalidInput` instead (they are checked when the
    :class:`RigidBodyState` and :class:`Reference` are built), since no wrench is safe to send for
    a state that is not known.

    The equations up to the QP (PD laws, log map, ``A``, ``b_d``, ``P``, ``q``) are one compiled
    call, :func:`wbc.kernels.assemble`, for every backend; with ``solver="native"``, and with
    ``"daqp"`` without ``solver_options`` where DAQP's C solver binds
    (:func:`wbc.kernels.compiled_solver`), the QP, the check and the fallback run in the same
    call (:func:`wbc.kernels.wbc_solve`); those have no backend object and no warm start. The public
    functions of ``wbc.desired``, ``wbc.dynamics`` and ``wbc.qp`` are the readable reference,
    and the tests hold the controller to them.
    """

    def __init__(self, config: WBCConfig | None = None) -> None:
        if config is None:
            config = WBCConfig()
        if not isinstance(config, WBCConfig):
            raise InvalidInput(f"config: expected a WBCConfig, got {type(config).__name__}")
        self.config = config
        c = config
        self._constraint_matrix = constraint_matrix(c.mu)
        # ``native``, and DAQP without options where its C solver binds (wbc.solvers.daqp_c),
        # run inside the compiled tick (wbc.kernels.wbc_solve) and have no backend object:
        # measured, DAQP's Python interface cost 3.7x the compiled tick's time per solve.
        if c.solver == NATIVE and c.solver_options:
            raise InvalidInput(
                f"solver_options: native takes no options, got {sorted(c.solver_options)}")
        self._backend = (None if kernels.compiled_solver(c) is not None
                         else make_backend(c.solver, self._constraint_matrix, c.solver_options))
        self._modes = {contact: _ContactMode(contact, c, self._backend) for contact in _CONTACTS}
        # Slack on the acceptance test of a solution: backends that stop at a tolerance (OSQP)
        # land a hair outside the bounds; 1e-6 of the force scale is far below motor resolution.
        self._tolerance = 1e-6 * max(1.0, c.fz_max_n, c.mass_times_gravity_n)
        self._weight_n = c.mass_times_gravity_n
        self._u_prev = np.zeros(8)
        # The constants of the compiled kernels: every backend's P and q come from
        # wbc.kernels.assemble; ``native`` runs the whole tick there (wbc.kernels.wbc_solve).
        self._constants = kernels.pack_config(c)
        self._constants_tuple = tuple(self._constants)  # see kernels.wbc_solve_from_tuple
        # solve_assembled's backend and contact modes where solve() runs DAQP compiled (made
        # on first use).
        self._assembled: tuple[Any, dict[tuple[bool, bool], _ContactMode]] | None = None

    def __reduce__(self) -> tuple[Any, ...]:
        """Copies and pickles are rebuilt from the config, with ``u_prev``.

        The backend's own workspace (DAQP's working set, OSQP's iterates) lives in C and is not
        copied: the copy sets up its backend again on its first solve.
        """
        return (_rebuild, (type(self), self.config, self._u_prev.copy()))

    @property
    def u_prev(self) -> NDArray[np.float64]:
        """The last ``u`` sent (a copy); zeros after construction or :meth:`reset`."""
        return self._u_prev.copy()

    @property
    def solver_name(self) -> str:
        """Name of the QP backend in use (``native`` and ``daqp`` where the compiled tick runs
        them)."""
        return self.config.solver if self._backend is None else self._backend.name

    def reset(self, u_prev: ArrayLike | None = None) -> None:
        """Forget the previous solution (or set it) and the backend's warm start."""
        self._u_prev = np.zeros(8) if u_prev is None else as_array("u_prev", u_prev, (8,)).copy()
        for backend in (self._backend, self._assembled and self._assembled[0]):
            if backend is not None:
                backend.reset()

    def solve(
        self, state: RigidBodyState, reference: Reference, contact: tuple[bool, bool]
    ) -> WBCResult:
        """Compute the feet's wrenches for one tick.

        Parameters
        ----------
        state
            Measured CoM, orientation, velocities and foot points (world frame).
        reference
            Desired CoM motion and orientation, with feed-forward accelerations.
        contact
            ``(right_in_stance, left_in_stance)``; a foot not in stance gets zero wrench.

        Returns
        -------
        WBCResult
            ``u`` and the data behind it. ``status`` says whether the fallback was used.
        """
        start = time.perf_counter()
        if not isinstance(state, RigidBodyState):
            raise InvalidInput(f"state: expected a RigidBodyState, got {type(state).__name__}")
        if not isinstance(reference, Reference):
            raise InvalidInput(f"reference: expected a Reference, got {type(reference).__name__}")
        try:
            mode = self._modes[contact]
        except (KeyError, TypeError):
            mode = self._modes[as_contact(contact)]
        r = reference
        ref = np.empty((6, 3))
        ref[0], ref[1], ref[5] = r.p_com_world_m, r.v_com_world_mps, r.omega_world_radps
        ref[2:5] = r.R_body_to_world
        desired = np.zeros((4, 3))
        desired[0] = r.a_com_feedforward_world_mps2
        desired[1] = r.omegadot_feedforward_world_radps2
        b_d = np.empty(6)
        states = (state.p_com_world_m, state.v_com_world_mps, state.R_body_to_world,
                  state.omega_world_radps, state.p_foot_world_m, ref)
        if self._backend is None:  # the compiled tick: native, or DAQP's C solver
            u, residual = np.empty(8), np.empty(6)
            code = kernels.wbc_solve_from_tuple(self._constants_tuple, *states, mode.contact[0],
                                     mode.contact[1], self._u_prev, u, b_d, residual, desired)
            if code == kernels.INVALID_INPUT:  # unreachable after validation; never send it
                raise InvalidInput("state, reference: not finite")
            status, message = WBCStatus.SOLVED, ""
            if code != dual_active_set.SOLVED:
                status = WBCStatus.FALLBACK
                message = f"{self.config.solver}: {kernels.REASONS.get(code, f'code {code}')}"
        else:
            a, hessian, linear = np.empty((6, 8)), np.empty((8, 8)), np.empty(8)
            if not kernels.assemble_from_tuple(self._constants_tuple, *states, self._u_prev, a, b_d,
                                    hessian, linear, desired):
                raise InvalidInput("state, reference: not finite")  # unreachable, as above
            u, status, message = self.solve_assembled(hessian, linear, mode.contact,
                                                      state.p_com_world_m, state.p_foot_world_m)
            residual = a @ u - b_d
        u.setflags(write=False)
        self._u_prev = u
        return WBCResult(u, status, time.perf_counter() - start, b_d, residual,
                         desired[2].copy(), desired[3].copy(), message)

    def solve_assembled(
        self, hessian: NDArray[np.float64], linear: NDArray[np.float64],
        contact: tuple[bool, bool], p_com_world_m: NDArray[np.float64],
        p_foot_world_m: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], WBCStatus, str]:
        """The QP step of :meth:`solve` alone, for a loop that assembled ``P`` (8, 8) and ``q``
        (8,) itself (:func:`wbc.kernels.assemble`, as :mod:`wbc.locomotion` does): the backend,
        the acceptance check and the static-support fallback. Inputs are not validated here.

        Returns
        -------
        u, status, message
            The wrenches (8,), SOLVED or FALLBACK, and why it fell back.
        """
        c = self.config
        if c.solver == NATIVE:
            raise InvalidInput("solver: native solves inside wbc.kernels.wbc_solve; "
                               "solve_assembled serves the other backends")
        backend, modes = self._backend, self._modes
        if backend is None:
            # DAQP runs inside the compiled tick for solve(); an assembled problem from outside
            # goes to its Python interface (the same answers), set up at the first such call.
            if self._assembled is None:
                made = make_backend(c.solver, self._constraint_matrix, c.solver_options)
                self._assembled = made, {key: _ContactMode(key, c, made) for key in _CONTACTS}
            backend, modes = self._assembled
        mode = modes[contact]
        try:
            return (self._accept(backend.solve(hessian, linear, mode.backend_bounds), mode),
                    WBCStatus.SOLVED, "")
        except SolverFailure as failure:
            u = static_support_wrench(mode.contact, p_com_world_m, p_foot_world_m, self._weight_n,
                                      self.config.fz_min_n, self.config.fz_max_n)
            return u, WBCStatus.FALLBACK, str(failure)

    def _accept(self, x: Any, mode: _ContactMode) -> NDArray[np.float64]:
        """Check a backend's answer against the seed's constraints, or raise SolverFailure.

        Each foot's rows of ``blkdiag(M_c, M_c)`` against the contact state's bounds, with the
        acceptance tolerance (:func:`wbc.constraints.refused_foot`: the compiled tick's
        :func:`wbc.constraints.wrench_within` on both feet). NaN fails every comparison and
        every entry of ``u`` is bounded by some row, so this also rejects NaN and inf. A swing
        foot's entries are then set to exact zeros: its bounds are zero, so the solver's
        round-off (~1e-15) is the only thing between it and zero.
        """
        u = np.array(x, dtype=float)
        if u.shape != (8,):
            raise SolverFailure(f"backend returned shape {u.shape}, expected (8,)")
        foot = refused_foot(self._constants.m_c, mode.lower, mode.upper, self._tolerance,
                            mode.stance, u)
        if foot >= 0:
            raise SolverFailure(
                f"backend returned an infeasible or non-finite wrench "
                f"{u[4 * foot:4 * foot + 4].tolist()} for foot {foot} (0 = right)")
        return u


def _rebuild(cls: type[SingleRigidBodyWBC], config: WBCConfig,
             u_prev: NDArray[np.float64]) -> SingleRigidBodyWBC:
    """Unpickle a :class:`SingleRigidBodyWBC` (see ``SingleRigidBodyWBC.__reduce__``)."""
    controller = cls(config)
    controller.reset(u_prev=u_prev)
    return controller
