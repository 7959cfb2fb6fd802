"""Copies of configs and controllers, and the clear error for every kind of bad number."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import wbc
from wbc.solvers import available_solvers

STATE = {"p_com_world_m": [0.0, 0.0, 0.5], "v_com_world_mps": [0.0, 0.0, 0.0],
         "R_body_to_world": np.eye(3), "omega_world_radps": [0.0, 0.0, 0.0],
         "p_foot_world_m": [[0.0, -0.09, 0.0], [0.0, 0.09, 0.0]]}
COPIES = {"deepcopy": copy.deepcopy, "pickle": lambda x: pickle.loads(pickle.dumps(x))}


@pytest.mark.parametrize("how", sorted(COPIES))
def test_config_copies_are_equal_and_validated(how: str) -> None:
    config = wbc.WBCConfig(mass_kg=12.0, solver_options={"iter_limit": 500})
    duplicate = COPIES[how](config)
    assert duplicate.to_dict() == config.to_dict()
    assert not duplicate.k_xp.flags.writeable
    with pytest.raises(TypeError):
        duplicate.solver_options["iter_limit"] = 1  # still read-only


@pytest.mark.parametrize("how", sorted(COPIES))
@pytest.mark.parametrize("solver", ["daqp", "daqp-python", "native"])
def test_controller_copies_continue_like_the_original(how: str, solver: str) -> None:
    # daqp-python: DAQP's Python interface, whose warm start the copy sets up again.
    config = (wbc.WBCConfig(solver="daqp", solver_options={"iter_limit": 10000})
              if solver == "daqp-python" else wbc.WBCConfig(solver=solver))
    controller = wbc.SingleRigidBodyWBC(config)
    state = wbc.RigidBodyState(**STATE)
    reference = wbc.Reference(p_com_world_m=[0.02, 0.0, 0.52])
    controller.solve(state, reference, (True, True))
    duplicate = COPIES[how](controller)
    assert np.array_equal(duplicate.u_prev, controller.u_prev)
    mine = duplicate.solve(state, reference, (True, False))
    theirs = controller.solve(state, reference, (True, False))
    np.testing.assert_allclose(mine.u, theirs.u, atol=1e-9)
    assert mine.status == theirs.status == wbc.WBCStatus.SOLVED


@pytest.mark.parametrize(("field", "value"), [
    ("mass_kg", 1e21), ("gravity_mps2", [0.0, 0.0, -1e300]), ("fz_max_n", 1e12),
    ("inertia_body_kgm2", 1e9), ("k_xp", 1e300), ("mu", 1e3), ("alpha", 1e30),
])
def test_absurd_scales_are_refused(field: str, value: object) -> None:
    with pytest.raises(wbc.InvalidInput, match=field):
        wbc.WBCConfig(**{field: value})


@pytest.mark.parametrize(("field", "value"), [
    ("mass_kg", 10**400), ("mass_kg", "13.9"), ("mass_kg", 13.9j), ("mass_kg", True),
    ("gravity_mps2", [0, 0, -(10**400)]), ("gravity_mps2", ["0", "0", "-9.81"]),
    ("k_xp", np.array([1 + 2j, 1, 1])), ("fz_max_n", 10**309),
])
def test_config_numbers_must_be_real_and_float_sized(field: str, value: object) -> None:
    with pytest.raises(wbc.InvalidInput, match=field):
        wbc.WBCConfig(**{field: value})


@pytest.mark.parametrize("bad", [[0, 0, 10**400], ["0", "0", "0.5"], [0, 0, 0.5j],
                                 np.array([0, 0, 1 + 0.5j]), [True, False, True]])
def test_state_numbers_must_be_real_and_float_sized(bad: object) -> None:
    with pytest.raises(wbc.InvalidInput, match="p_com_world_m"):
        wbc.RigidBodyState(**{**STATE, "p_com_world_m": bad})
    with pytest.raises(wbc.InvalidInput, match="p_com_world_m"):
        wbc.Reference(p_com_world_m=bad)


@pytest.mark.parametrize(("solver", "options"), [
    ("daqp", {"primal_tol": -1.0}), ("daqp", {"primal_tol": "small"}),
    ("daqp", {"iter_limit": -5}), ("daqp", {"eps_prox": float("nan")}),
    ("osqp", {"eps_abs": -1.0}), ("osqp", {"max_iter": -5}), ("osqp", {"rho": float("nan")}),
    ("osqp", {"no_such_setting": 1}), ("daqp", {"no_such_setting": 1}),
])
def test_bad_solver_options_raise_at_construction(solver: str, options: dict) -> None:
    if solver not in available_solvers:
        pytest.skip(f"{solver} not installed")
    config = wbc.WBCConfig(solver=solver, solver_options=options)
    with pytest.raises(wbc.InvalidInput, match="solver_options"):
        wbc.SingleRigidBodyWBC(config)


def test_good_solver_options_still_solve() -> None:
    config = wbc.WBCConfig(solver="daqp", solver_options={"primal_tol": 1e-7})
    result = wbc.SingleRigidBodyWBC(config).solve(
        wbc.RigidBodyState(**STATE), wbc.Reference(p_com_world_m=[0.0, 0.0, 0.5]), (True, True))
    assert result.status == wbc.WBCStatus.SOLVED
