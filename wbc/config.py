"""Configuration of the single-rigid-body whole-body controller.

Every default is a documented choice for a HECTOR-class biped of about 14 kg (see the seed's
README, "Figures from a comparable robot"); the simulator passes the figures of its own model.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wbc._checks import as_array, as_gain, as_scalar
from wbc.exceptions import InvalidInput, SolverNotAvailable

#: Bound magnitude that counts as "no bound". Solvers disagree about ``inf``; all accept this.
UNBOUNDED = 1e20


#: Physical ranges of the configuration: (field, largest magnitude, unit). Wide enough for any
#: legged robot a single rigid body describes, and narrow enough that the acceptance tolerance
#: of a solution (1e-6 of ``max(fz_max_n, m |g|)``, so at most 0.1 N) still means something:
#: with a mass of 1e21 kg it was 1e16 N, and answers far outside the bounds counted as solved.
LIMITS: dict[str, tuple[float, str]] = {
    "mass_kg": (1e3, "kg"),
    "inertia_body_kgm2": (1e3, "kg m^2"),
    "gravity_mps2": (100.0, "m/s^2"),
    "mu": (10.0, ""),
    "fz_min_n": (1e5, "N"),
    "fz_max_n": (1e5, "N"),
    "tau_z_min_nm": (1e4, "N m"),
    "tau_z_max_nm": (1e4, "N m"),
    "k_xp": (1e6, "1/s^2"),
    "k_xd": (1e4, "1/s"),
    "k_wp": (1e6, "1/s^2"),
    "k_wd": (1e4, "1/s"),
    "weight_s": (1e8, ""),
    "alpha": (1e6, ""),
    "weight_c": (1e8, ""),
    "beta": (1e6, ""),
    "weight_p": (1e8, ""),
}


def _default(value: Any) -> Any:
    return dataclasses.field(default_factory=lambda: np.array(value, dtype=float))


@dataclasses.dataclass(frozen=True, eq=False)
class WBCConfig:
    """Parameters of the seed's QP and PD laws. Immutable and validated on construction.

    Gains and weights accept a scalar (times identity), a vector (diagonal) or a full matrix; they
    are stored as read-only matrices. Use ``dataclasses.replace(config, field=value)`` to derive a
    variant: it is validated again.

    Attributes
    ----------
    mass_kg
        Total mass ``m`` of the robot, treated as one rigid body (kg). HECTOR: 13.9 kg.
    inertia_body_kgm2
        Rotational inertia ``I_b`` about the CoM in the body frame (kg m^2), 3x3 symmetric
        positive definite. Default HECTOR's single-rigid-body ``diag(0.541, 0.520, 0.069)``.
    gravity_mps2
        Gravity vector ``g`` in the world frame (m/s^2), pointing down.
    mu
        Friction coefficient of the seed's pyramid ``|f_x|, |f_y| <= mu f_z``. 0.5 as in HECTOR's
        controller: well inside a rubber-on-floor coefficient of about 1, because the pyramid's
        corners reach ``sqrt(2) mu``.
    fz_min_n, fz_max_n
        Bounds ``f_z^low, f_z^upp`` of a stance foot's normal force (N). The upper default 300 N
        is about 2.2 m g, what the 67 N m knee can carry in a moderate crouch.
    tau_z_min_nm, tau_z_max_nm
        Bounds ``tau_z^low, tau_z^upp`` of a stance foot's yaw moment (N m). A 0.15 m line foot
        resists about ``mu f_z L / 4``, 1.3 N m at half body weight; +-3 N m allows for the
        friction at both ends of the foot.
    k_xp, k_xd
        CoM position and velocity gains ``K_xp`` (1/s^2) and ``K_xd`` (1/s), per unit mass.
    k_wp, k_wd
        Orientation and angular-velocity gains ``K_wp`` (1/s^2) and ``K_wd`` (1/s).
    weight_s
        ``S`` (6x6), weight of the Newton-Euler residual ``A u - b_d``; rows are force (N) then
        moment (N m), so the moment rows weigh more to be comparable at a ~0.1 m lever.
    alpha, weight_c
        Weight and matrix ``alpha W_c`` (8x8) of the input-size term ``u^T W_c u``.
    beta, weight_p
        Weight and matrix ``beta W_p`` (8x8) of the rate term ``(u - u_prev)^T W_p (u - u_prev)``.
    solver
        Name of the QP backend; see :data:`wbc.solvers.available_solvers`. The default, DAQP, was
        chosen by measurement (``benchmarks/wbc_solvers.py``, README "Choice of solver").
    solver_options
        Keyword options passed to the backend (e.g. ``{"eps_abs": 1e-8}`` for OSQP); checked
        when the controller builds its backend.

    Every number must be finite and within :data:`LIMITS` (magnitudes: mass 1e3 kg, inertia
    1e3 kg m^2, gravity 100 m/s^2, mu 10, forces 1e5 N, moments 1e4 N m, gains 1e6, weights
    1e8); a violation raises :class:`InvalidInput` naming the field.
    """

    mass_kg: float = 13.9
    inertia_body_kgm2: NDArray[np.float64] = _default(np.diag([0.541, 0.520, 0.069]))
    gravity_mps2: NDArray[np.float64] = _default([0.0, 0.0, -9.81])
    mu: float = 0.5
    fz_min_n: float = 0.0
    fz_max_n: float = 300.0
    tau_z_min_nm: float = -3.0
    tau_z_max_nm: float = 3.0
    k_xp: NDArray[np.float64] = _default(np.diag([40.0, 40.0, 60.0]))
    k_xd: NDArray[np.float64] = _default(np.diag([12.0, 12.0, 15.0]))
    k_wp: NDArray[np.float64] = _default(np.diag([60.0, 60.0, 40.0]))
    k_wd: NDArray[np.float64] = _default(np.diag([10.0, 10.0, 8.0]))
    weight_s: NDArray[np.float64] = _default(np.diag([1.0, 1.0, 1.0, 10.0, 10.0, 10.0]))
    alpha: float = 1e-3
    weight_c: NDArray[np.float64] = _default(np.eye(8))
    beta: float = 1e-3
    weight_p: NDArray[np.float64] = _default(np.eye(8))
    solver: str = "daqp"
    solver_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        def store(name: str, value: Any) -> None:
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

        store("mass_kg", as_scalar("mass_kg", self.mass_kg, minimum=0.0, strict=True))
        inertia = as_gain("inertia_body_kgm2", self.inertia_body_kgm2)
        if np.linalg.eigvalsh(inertia).min() <= 0.0:
            raise InvalidInput("inertia_body_kgm2: must be positive definite")
        store("inertia_body_kgm2", inertia)
        store("gravity_mps2", as_array("gravity_mps2", self.gravity_mps2, (3,)).copy())
        store("mu", as_scalar("mu", self.mu, minimum=0.0, strict=True))
        for name in ("fz_min_n", "fz_max_n", "tau_z_min_nm", "tau_z_max_nm"):
            store(name, as_scalar(name, getattr(self, name)))
        if self.fz_min_n < 0.0:
            raise InvalidInput(f"fz_min_n: a foot cannot pull on the ground, got {self.fz_min_n}")
        if not self.fz_min_n <= self.fz_max_n:
            raise InvalidInput(
                f"fz_min_n, fz_max_n: bounds out of order ({self.fz_min_n} > {self.fz_max_n})"
            )
        if not self.tau_z_min_nm <= self.tau_z_max_nm:
            raise InvalidInput(
                f"tau_z_min_nm, tau_z_max_nm: bounds out of order "
                f"({self.tau_z_min_nm} > {self.tau_z_max_nm})"
            )
        if not (self.tau_z_min_nm <= 0.0 <= self.tau_z_max_nm):
            # A swing foot is pinned to zero and the safe fallback commands zero yaw moment;
            # both must lie inside the stance bounds for the fallback to be feasible.
            raise InvalidInput("tau_z_min_nm, tau_z_max_nm: the interval must contain 0")
        for name in ("k_xp", "k_xd", "k_wp", "k_wd"):
            store(name, as_gain(name, getattr(self, name), 3))
        store("weight_s", as_gain("weight_s", self.weight_s, 6))
        store("alpha", as_scalar("alpha", self.alpha, minimum=0.0))
        store("beta", as_scalar("beta", self.beta, minimum=0.0))
        store("weight_c", as_gain("weight_c", self.weight_c, 8))
        store("weight_p", as_gain("weight_p", self.weight_p, 8))
        regulariser = self.alpha * self.weight_c + self.beta * self.weight_p
        smallest = float(np.linalg.eigvalsh(regulariser).min())
        if not smallest > 1e-12 * max(1.0, float(np.abs(regulariser).max())):
            raise InvalidInput(
                "alpha, weight_c, beta, weight_p: alpha W_c + beta W_p must be positive definite "
                f"for a strictly convex QP (smallest eigenvalue {smallest:.3g})"
            )
        for name, (limit, unit) in LIMITS.items():
            largest = float(np.abs(getattr(self, name)).max())
            if not largest <= limit:
                raise InvalidInput(f"{name}: |{name}| must be <= {limit:g} {unit}".rstrip()
                                   + f", got {largest:g} (see wbc.config.LIMITS)")
        from wbc.solvers import available_solvers  # deferred: solvers imports this module

        if not isinstance(self.solver, str) or self.solver not in available_solvers:
            raise SolverNotAvailable(
                f"solver: {self.solver!r} is not an installed backend; "
                f"available: {sorted(available_solvers)}"
            )
        if not isinstance(self.solver_options, Mapping):
            raise InvalidInput(
                f"solver_options: expected a mapping, got {type(self.solver_options).__name__}"
            )
        store("solver_options", types.MappingProxyType(dict(self.solver_options)))

    def __reduce__(self) -> tuple[Any, ...]:
        """Copies and pickles are rebuilt through the constructor (and so validated again):
        the read-only options mapping itself cannot be pickled."""
        values = {field.name: getattr(self, field.name) for field in dataclasses.fields(self)}
        values["solver_options"] = dict(self.solver_options)
        return (_rebuild, (type(self), values))

    @property
    def mass_times_gravity_n(self) -> float:
        """Weight ``m |g|`` of the robot (N)."""
        return self.mass_kg * float(np.linalg.norm(self.gravity_mps2))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python copy (lists, floats, str) for logs and run folders; round-trips."""
        out: dict[str, Any] = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                value = value.tolist()
            elif isinstance(value, Mapping):
                value = dict(value)
            out[field.name] = value
        return out


def _rebuild(cls: type[WBCConfig], values: dict[str, Any]) -> WBCConfig:
    """Unpickle a :class:`WBCConfig` (see ``WBCConfig.__reduce__``)."""
    return cls(**values)
