"""WBCConfig: defaults, validation naming the field, immutability, round trip through to_dict."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import wbc

ARRAY_FIELDS = ("inertia_body_kgm2", "gravity_mps2", "k_xp", "k_xd", "k_wp", "k_wd", "weight_s",
                "weight_c", "weight_p")


def test_defaults_are_valid_and_documented_values() -> None:
    config = wbc.WBCConfig()
    assert config.mass_kg == 13.9
    np.testing.assert_array_equal(config.inertia_body_kgm2, np.diag([0.541, 0.520, 0.069]))
    np.testing.assert_array_equal(config.gravity_mps2, [0.0, 0.0, -9.81])
    assert config.solver == "daqp"
    assert config.mass_times_gravity_n == pytest.approx(13.9 * 9.81, rel=1e-15)
    for name, size in (("k_xp", 3), ("k_xd", 3), ("k_wp", 3), ("k_wd", 3), ("weight_s", 6),
                       ("weight_c", 8), ("weight_p", 8)):
        assert getattr(config, name).shape == (size, size)
    wbc.SingleRigidBodyWBC(config)  # a controller can be built from the defaults


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass_kg": 0.0}, "mass_kg"),
        ({"mass_kg": -1.0}, "mass_kg"),
        ({"mass_kg": np.nan}, "mass_kg"),
        ({"mass_kg": np.inf}, "mass_kg"),
        ({"mass_kg": "heavy"}, "mass_kg"),
        ({"inertia_body_kgm2": np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])},
         "inertia_body_kgm2"),  # not symmetric
        ({"inertia_body_kgm2": np.diag([1.0, 1.0, 0.0])}, "inertia_body_kgm2"),  # only PSD
        ({"inertia_body_kgm2": np.diag([1.0, -1.0, 1.0])}, "inertia_body_kgm2"),
        ({"inertia_body_kgm2": np.full((3, 3), np.nan)}, "inertia_body_kgm2"),
        ({"inertia_body_kgm2": np.eye(4)}, "inertia_body_kgm2"),
        ({"gravity_mps2": [0.0, -9.81]}, "gravity_mps2"),
        ({"gravity_mps2": [0.0, 0.0, np.nan]}, "gravity_mps2"),
        ({"mu": 0.0}, "mu"),
        ({"mu": np.nan}, "mu"),
        ({"fz_min_n": 100.0, "fz_max_n": 50.0}, "fz_min_n, fz_max_n"),
        ({"fz_min_n": -1.0}, "fz_min_n"),
        ({"fz_max_n": np.nan}, "fz_max_n"),
        ({"tau_z_min_nm": 2.0, "tau_z_max_nm": 1.0}, "tau_z_min_nm, tau_z_max_nm"),
        ({"tau_z_min_nm": 1.0, "tau_z_max_nm": 2.0}, "tau_z_min_nm, tau_z_max_nm"),  # 0 outside
        ({"k_xp": -1.0}, "k_xp"),
        ({"k_xd": [1.0, -1.0, 1.0]}, "k_xd"),
        ({"k_wp": np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])}, "k_wp"),  # indef.
        ({"k_wd": np.ones((2, 2))}, "k_wd"),
        ({"weight_s": -np.eye(6)}, "weight_s"),
        ({"weight_s": np.ones(5)}, "weight_s"),
        ({"weight_c": -np.eye(8)}, "weight_c"),
        ({"weight_p": np.diag([1.0] * 7 + [-1e-3])}, "weight_p"),
        ({"alpha": -1e-3}, "alpha"),
        ({"beta": np.nan}, "beta"),
        ({"alpha": 0.0, "beta": 0.0}, "alpha W_c + beta W_p must be positive definite"),
        ({"alpha": 1.0, "weight_c": np.diag([1.0] * 7 + [0.0]), "beta": 0.0},
         "alpha W_c + beta W_p must be positive definite"),
        ({"solver_options": [("eps_abs", 1e-8)]}, "solver_options"),
    ],
)
def test_invalid_field_raises_invalid_input_naming_it(kwargs: dict, field: str) -> None:
    with pytest.raises(wbc.InvalidInput) as info:
        wbc.WBCConfig(**kwargs)
    assert field in str(info.value)
    assert isinstance(info.value, ValueError)


def test_singular_weights_are_fine_when_the_sum_is_definite() -> None:
    # W_c singular, W_p covering its null space: strictly convex, so accepted.
    w_c = np.diag([1.0] * 7 + [0.0])
    w_p = np.diag([0.0] * 7 + [1.0])
    config = wbc.WBCConfig(alpha=1.0, weight_c=w_c, beta=1.0, weight_p=w_p)
    np.testing.assert_array_equal(config.weight_c, w_c)


@pytest.mark.parametrize("solver", ["no_such_solver", "", "qpsolvers:no_such_solver", 3, None])
def test_unknown_solver_raises_solver_not_available(solver: object) -> None:
    with pytest.raises(wbc.SolverNotAvailable, match="solver"):
        wbc.WBCConfig(solver=solver)


def test_every_available_solver_is_accepted() -> None:
    assert {"daqp", "osqp", "quadprog", "proxqp"} <= set(wbc.available_solvers)
    for name in wbc.available_solvers:
        assert wbc.WBCConfig(solver=name).solver == name


def test_gain_shapes_are_normalised_to_matrices() -> None:
    config = wbc.WBCConfig(k_xp=5.0, k_xd=[1.0, 2.0, 3.0], weight_s=[1, 2, 3, 4, 5, 6],
                           weight_c=2.0)
    np.testing.assert_array_equal(config.k_xp, 5.0 * np.eye(3))
    np.testing.assert_array_equal(config.k_xd, np.diag([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(config.weight_s, np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]))
    np.testing.assert_array_equal(config.weight_c, 2.0 * np.eye(8))
    assert config.k_xp.dtype == np.float64


def test_replace_revalidates() -> None:
    config = wbc.WBCConfig()
    heavier = dataclasses.replace(config, mass_kg=20.0)
    assert heavier.mass_kg == 20.0 and config.mass_kg == 13.9
    with pytest.raises(wbc.InvalidInput, match="mass_kg"):
        dataclasses.replace(config, mass_kg=-1.0)
    with pytest.raises(wbc.InvalidInput, match="k_xp"):
        dataclasses.replace(config, k_xp=-np.eye(3))
    with pytest.raises(wbc.SolverNotAvailable):
        dataclasses.replace(config, solver="nope")


def test_config_is_frozen_and_arrays_read_only() -> None:
    config = wbc.WBCConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.mass_kg = 1.0  # type: ignore[misc]
    for name in ARRAY_FIELDS:
        array = getattr(config, name)
        assert not array.flags.writeable, name
        with pytest.raises(ValueError):
            array[0] = 1.0
    with pytest.raises(TypeError):
        config.solver_options["eps_abs"] = 1.0  # type: ignore[index]


def test_config_copies_the_callers_arrays() -> None:
    inertia = np.diag([0.5, 0.5, 0.1])
    options = {"eps_abs": 1e-8}
    config = wbc.WBCConfig(inertia_body_kgm2=inertia, solver="osqp", solver_options=options)
    inertia[0, 0] = 99.0
    options["eps_abs"] = 1.0
    assert config.inertia_body_kgm2[0, 0] == 0.5
    assert config.solver_options["eps_abs"] == 1e-8
    assert inertia.flags.writeable  # the caller's array is not frozen behind their back


def test_to_dict_round_trip() -> None:
    config = wbc.WBCConfig(
        mass_kg=12.0, inertia_body_kgm2=[[0.5, 0.01, 0.0], [0.01, 0.4, 0.0], [0.0, 0.0, 0.1]],
        mu=0.6, fz_min_n=5.0, k_xp=[10.0, 20.0, 30.0], alpha=1e-2, beta=0.0,
        solver="osqp", solver_options={"eps_abs": 1e-8, "max_iter": 500},
    )
    plain = config.to_dict()
    assert {f.name for f in dataclasses.fields(config)} == set(plain)
    for value in plain.values():
        assert isinstance(value, (float, int, str, list, dict))
    again = wbc.WBCConfig(**plain)
    for field in dataclasses.fields(config):
        a, b = getattr(config, field.name), getattr(again, field.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
            assert a.dtype == b.dtype
        elif field.name == "solver_options":
            assert dict(a) == dict(b)
        else:
            assert a == b, field.name
