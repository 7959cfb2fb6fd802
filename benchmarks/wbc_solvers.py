"""Benchmark the controller: time of ``SingleRigidBodyWBC.solve`` per QP backend, and accuracy.

Prints, from one run in one process:

- the floor: median time of ``numpy.linalg.solve`` on an 8x8 system;
- per backend, the median time of ``solve`` and its ratio to the floor, and the same for a whole
  tick (building the ``RigidBodyState`` and ``Reference`` too); the floor is re-timed in blocks
  interleaved with the solves, and a ratio is the median over blocks;
- per backend, accuracy over the same trajectory: the largest relative error of the seed's cost
  ``J`` against an exact reference solve (quadprog's Goldfarb-Idnani active-set method, called
  directly on the matrices from the public functions), the largest constraint violation, and how
  many ticks fell back to the safe wrench.

The trajectory is a standing and stepping robot: the CoM sways, the body wobbles, the contact
state cycles through double support, right stance, left stance and (briefly) flight, and one tick
in five carries a large random feed-forward acceleration so that friction and force bounds bind.

``daqp`` runs inside the compiled tick (its C solver, :mod:`wbc.solvers.daqp_c`) and
``daqp-python`` through DAQP's Python interface (any ``solver_options`` select it).

Run: ``python benchmarks/wbc_solvers.py [--ticks 2000] [--solvers daqp osqp ...]``.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import statistics
import sys
import time
import warnings

import numpy as np
import quadprog
from qpsolvers.warnings import SparseConversionWarning

import wbc
from wbc import so3

# qpsolvers advises sparse matrices for its sparse solvers on their first call; the controller's
# 8x8 problem is dense by nature, and the advice would land in the middle of the table.
warnings.filterwarnings("ignore", category=SparseConversionWarning)

#: Rows that are a backend with options: DAQP's own default iteration limit as an option routes
#: ``daqp`` through its Python interface (``daqp`` alone runs inside the compiled tick where its
#: C solver binds, :mod:`wbc.solvers.daqp_c`).
WITH_OPTIONS = {"daqp-python": ("daqp", {"iter_limit": 10000})}


def config_for(name: str) -> wbc.WBCConfig:
    """The configuration of a row: a backend's name, or one of :data:`WITH_OPTIONS`."""
    solver, options = WITH_OPTIONS.get(name, (name, {}))
    return wbc.WBCConfig(solver=solver, solver_options=options)


def silence_highs_banner() -> None:
    """Construct this process's first ``highspy.Highs`` with stdout pointed at /dev/null.

    HiGHS prints its banner from C++ when the first ``Highs`` object of a process is built,
    before any option (``output_flag``, ``log_to_console``) can be set; later ones are silent.
    """
    try:
        import highspy
    except ImportError:
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            highspy.Highs()
            ctypes.CDLL(None).fflush(None)  # C's buffered copy goes to /dev/null too
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def make_trajectory(ticks: int, seed: int = 0) -> list[tuple[dict, dict, tuple[bool, bool]]]:
    """State and reference keyword arguments, and the contact state, for each tick."""
    rng = np.random.default_rng(seed)
    out = []
    schedule = [(True, True)] * 8 + [(True, False)] * 5 + [(True, True)] * 3 + [(False, True)] * 5
    schedule += [(False, False)]
    for k in range(ticks):
        t = k * 0.002
        p_com = np.array([0.02 * np.sin(2.0 * t), 0.03 * np.sin(3.0 * t), 0.55 + 0.01 * np.sin(t)])
        wobble = so3.exp(0.05 * np.array([np.sin(1.3 * t), np.sin(1.7 * t), 0.3 * np.sin(0.5 * t)]))
        feet = np.array([[0.01 * np.sin(t), -0.09, 0.0], [-0.01 * np.sin(t), 0.09, 0.0]])
        feedforward = rng.normal(scale=8.0, size=3) if k % 5 == 0 else np.zeros(3)
        state = dict(
            p_com_world_m=p_com, v_com_world_mps=rng.normal(scale=0.05, size=3),
            R_body_to_world=wobble, omega_world_radps=rng.normal(scale=0.2, size=3),
            p_foot_world_m=feet,
        )
        reference = dict(p_com_world_m=[0.0, 0.0, 0.55], a_com_feedforward_world_mps2=feedforward)
        out.append((state, reference, schedule[k % len(schedule)]))
    return out


def median_time(function, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def floor_time(repeats: int) -> float:
    rng = np.random.default_rng(1)
    m = rng.normal(size=(8, 8)) + 8.0 * np.eye(8)
    b = rng.normal(size=8)
    return median_time(lambda: np.linalg.solve(m, b), repeats)


def reference_cost(config: wbc.WBCConfig, state: wbc.RigidBodyState, reference: wbc.Reference,
                   contact: tuple[bool, bool], u_prev: np.ndarray) -> tuple[float, np.ndarray]:
    """Seed cost J at the exact optimum, from the public functions and quadprog."""
    a = wbc.dynamics_matrix(state.p_com_world_m, state.p_foot_world_m)
    b_d = wbc.dynamics_target(
        config.mass_kg, config.inertia_body_kgm2, config.gravity_mps2, state.R_body_to_world,
        wbc.desired_com_acceleration(
            config.k_xp, config.k_xd, state.p_com_world_m, state.v_com_world_mps,
            reference.p_com_world_m, reference.v_com_world_mps,
            reference.a_com_feedforward_world_mps2),
        wbc.desired_angular_acceleration(
            config.k_wp, config.k_wd, state.R_body_to_world, state.omega_world_radps,
            reference.R_body_to_world, reference.omega_world_radps,
            reference.omegadot_feedforward_world_radps2),
    )
    p, q = wbc.qp_matrices(a, b_d, u_prev, config.weight_s, config.alpha, config.weight_c,
                           config.beta, config.weight_p)
    # Exact reference on the stance feet's variables only (a swing foot's wrench is zero by the
    # constraints): the same QP without the degenerate rows of a foot in the air.
    stance = [i for foot, on in enumerate(contact) if on for i in range(4 * foot, 4 * foot + 4)]
    u_ref = np.zeros(8)
    if stance:
        m_c = wbc.friction_matrix(config.mu)
        feet = sum(contact)
        rows = np.kron(np.eye(feet), m_c)
        lower = np.tile([0, 0, 0, 0, config.fz_min_n, config.tau_z_min_nm], feet)
        upper = np.tile([config.fz_max_n, config.tau_z_max_nm], feet)
        upper_rows = np.kron(np.eye(feet), m_c[4:6])
        g = np.vstack([rows, -upper_rows])
        h = np.concatenate([lower, -upper])
        u_ref[stance] = quadprog.solve_qp(
            p[np.ix_(stance, stance)], -q[stance], g.T.copy(), h, 0)[0]
    cost = wbc.seed_cost(u_ref, a, b_d, u_prev, config.weight_s, config.alpha, config.weight_c,
                         config.beta, config.weight_p)
    return cost, b_d


def run(solvers: list[str], ticks: int) -> None:
    trajectory = make_trajectory(ticks)
    states = [(wbc.RigidBodyState(**s), wbc.Reference(**r), c) for s, r, c in trajectory]
    floor = floor_time(20 * ticks)
    print(f"floor: numpy.linalg.solve 8x8 median {floor * 1e6:.2f} us  ({ticks} ticks per backend)")
    header = (f"{'backend':18s} {'solve us':>9s} {'ratio':>6s} {'tick us':>8s} {'ratio':>6s}"
              f" {'max rel dJ':>11s} {'max viol':>9s} {'fallbacks':>9s}")
    print(header)
    print("-" * len(header))
    for name in solvers:
        config = config_for(name)
        controller = wbc.SingleRigidBodyWBC(config)
        for state, reference, contact in states[:50]:
            controller.solve(state, reference, contact)
        # Timing first, with nothing else in the loop, then the accuracy pass. The machine is
        # shared and its speed drifts, so the floor is timed in blocks interleaved with the
        # solves, and the ratio is the median over blocks of (solve median / floor median).
        controller.reset()
        times, tick_times, ratios, tick_ratios = [], [], [], []
        block = 100
        for first in range(0, len(states), block):
            floor_block = floor_time(block)
            chunk = []
            for state, reference, contact in states[first:first + block]:
                start = time.perf_counter()
                controller.solve(state, reference, contact)
                chunk.append(time.perf_counter() - start)
            tick_chunk = []
            for s_kwargs, r_kwargs, contact in trajectory[first:first + block]:
                start = time.perf_counter()
                controller.solve(wbc.RigidBodyState(**s_kwargs), wbc.Reference(**r_kwargs),
                                 contact)
                tick_chunk.append(time.perf_counter() - start)
            times += chunk
            tick_times += tick_chunk
            ratios.append(statistics.median(chunk) / floor_block)
            tick_ratios.append(statistics.median(tick_chunk) / floor_block)
        controller.reset()
        worst_cost, worst_violation, fallbacks = 0.0, 0.0, 0
        c = wbc.constraint_matrix(config.mu)
        for state, reference, contact in states:
            u_prev = controller.u_prev
            result = controller.solve(state, reference, contact)
            fallbacks += result.status is not wbc.WBCStatus.SOLVED
            cost_ref, b_d = reference_cost(config, state, reference, contact, u_prev)
            a = wbc.dynamics_matrix(state.p_com_world_m, state.p_foot_world_m)
            cost = wbc.seed_cost(result.u, a, b_d, u_prev, config.weight_s, config.alpha,
                                 config.weight_c, config.beta, config.weight_p)
            worst_cost = max(worst_cost, abs(cost - cost_ref) / max(abs(cost_ref), 1e-9))
            lower, upper = wbc.constraint_bounds(contact, config.fz_min_n, config.fz_max_n,
                                                 config.tau_z_min_nm, config.tau_z_max_nm)
            cu = c @ result.u
            violation = float(np.max(np.maximum(lower - cu, cu - upper)))
            worst_violation = max(worst_violation, violation)
        solve = statistics.median(times)
        tick = statistics.median(tick_times)
        print(f"{name:18s} {solve * 1e6:9.1f} {statistics.median(ratios):6.2f} {tick * 1e6:8.1f}"
              f" {statistics.median(tick_ratios):6.2f} {worst_cost:11.2e}"
              f" {max(worst_violation, 0.0):9.1e} {fallbacks:9d}")


def run_kernel(ticks: int, solver: str = "native") -> None:
    """The whole tick as the compiled kernel (``wbc.kernels.wbc_solve``) on prepared arrays:
    what a compiled control loop pays (the env's action layer calls it from compiled code,
    without even this Python call). ``solver``: ``native``, or ``daqp`` (DAQP's C solver called
    from the kernel, :mod:`wbc.solvers.daqp_c`)."""
    from wbc import kernels
    from wbc.solvers import daqp_c

    trajectory = make_trajectory(ticks)
    config = wbc.WBCConfig(solver=solver)
    if kernels.compiled_solver(config) is None:
        print(f"{solver + ' kernel':18s} unavailable: {daqp_c.REASON}")
        return
    packed = tuple(kernels.pack_config(config))  # see kernels.wbc_solve_from_tuple
    calls = []
    for s_kwargs, r_kwargs, contact in trajectory:
        state, reference = wbc.RigidBodyState(**s_kwargs), wbc.Reference(**r_kwargs)
        ref = np.vstack([reference.p_com_world_m, reference.v_com_world_mps,
                         reference.R_body_to_world, reference.omega_world_radps])
        desired = np.zeros((4, 3))
        desired[0] = reference.a_com_feedforward_world_mps2
        desired[1] = reference.omegadot_feedforward_world_radps2
        calls.append((state, reference, contact, (
            state.p_com_world_m, state.v_com_world_mps, state.R_body_to_world,
            state.omega_world_radps, state.p_foot_world_m, ref, contact[0], contact[1]),
            desired))
    u, b_d, residual, u_prev = np.zeros(8), np.zeros(6), np.zeros(6), np.zeros(8)
    for *_, args, desired in calls[:50]:
        kernels.wbc_solve_from_tuple(packed, *args, u_prev, u, b_d, residual, desired)
    times, ratios = [], []
    block = 100
    for first in range(0, len(calls), block):
        floor_block = floor_time(block)
        chunk = []
        for *_, args, desired in calls[first:first + block]:
            start = time.perf_counter()
            kernels.wbc_solve_from_tuple(packed, *args, u_prev, u, b_d, residual, desired)
            chunk.append(time.perf_counter() - start)
            u_prev[:] = u
        times += chunk
        ratios.append(statistics.median(chunk) / floor_block)
    worst_cost, fallbacks = 0.0, 0
    u_prev[:] = 0.0
    for state, reference, contact, args, desired in calls:
        code = kernels.wbc_solve_from_tuple(packed, *args, u_prev, u, b_d, residual, desired)
        fallbacks += code != 1
        cost_ref, b_ref = reference_cost(config, state, reference, contact, u_prev)
        a = wbc.dynamics_matrix(state.p_com_world_m, state.p_foot_world_m)
        cost = wbc.seed_cost(u, a, b_ref, u_prev, config.weight_s, config.alpha,
                             config.weight_c, config.beta, config.weight_p)
        worst_cost = max(worst_cost, abs(cost - cost_ref) / max(abs(cost_ref), 1e-9))
        u_prev[:] = u
    print(f"{solver + ' kernel':18s} {statistics.median(times) * 1e6:9.1f} "
          f"{statistics.median(ratios):6.2f} {'(arrays, whole tick)':>15s} {worst_cost:11.2e}"
          f" {'':>9s} {fallbacks:9d}")


def main() -> None:
    parser = argparse.ArgumentParser(
        description="Time the WBC's solve per QP backend against numpy's 8x8 solve, and check "
                    "each backend's accuracy against an exact reference.")
    parser.add_argument("--ticks", type=int, default=2000, help="ticks per backend")
    default = [s for s in ("native", "daqp", "daqp-python", "quadprog", "proxqp", "osqp",
                           "qpsolvers:daqp", "qpsolvers:osqp", "piqp", "clarabel", "highs")
               if WITH_OPTIONS.get(s, (s,))[0] in wbc.available_solvers]
    parser.add_argument("--solvers", nargs="+", default=default, help="backends to compare")
    args = parser.parse_args()
    silence_highs_banner()
    run(args.solvers, args.ticks)
    run_kernel(args.ticks, "native")
    run_kernel(args.ticks, "daqp")


if __name__ == "__main__":
    main()
