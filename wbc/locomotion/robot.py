"""The robot as the action layer knows it: one description, read from the model once.

The simulator builds it from the MJCF (``bonnie_env.robot.BonnieModel.description``); a robot
builds it from plain data (:meth:`RobotDescription.from_dict`, the JSON of :meth:`to_dict`).
Nothing else in the action layer holds a dimension of the robot.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wbc._checks import as_array, as_scalar
from wbc.exceptions import InvalidInput
from wbc.kinematics import _OFFSET_FIELDS, LEG_JOINT_NAMES, LegGeometry
from wbc.locomotion.records import RobotRecord

#: Leg order of every per-leg array: right, then left.
SIDES: tuple[str, str] = ("right", "left")
#: Joint order of the action layer's ``q``, ``qd`` and torques: ``{side}_{joint}``.
JOINT_NAMES: tuple[str, ...] = tuple(f"{side}_{joint}" for side in SIDES
                                     for joint in LEG_JOINT_NAMES)


@dataclasses.dataclass(frozen=True, eq=False)
class RobotDescription:
    """A two-legged robot of Bonnie's topology (five joints per leg, line feet).

    Attributes
    ----------
    legs
        ``(right, left)`` link offsets of each leg (:class:`wbc.kinematics.LegGeometry`).
    toe_m, heel_m
        Sole point (below the ankle axis) to the toe and to the heel, along the foot (m).
    torque_limit_nm
        (10,) each joint's torque limit (N m), :data:`JOINT_NAMES` order.
    q_stand_rad
        (10,) joint angles of the standing pose (rad): the observation's zero.
    trunk_mass_kg, trunk_com_base_m, trunk_inertia_kgm2
        The trunk's (base body's) mass (kg), centre of mass in the base frame (3,) (m), and
        principal inertia about it (3,) (kg m^2, principal axes along the base frame's).
    link_masses_kg, link_coms_m, link_inertias_kgm2
        (2, 5) each leg link's mass (kg), (2, 5, 3) its centre of mass in its own frame (m) and
        (2, 5, 3) its principal inertia (kg m^2, axes along the link frame's): hip yaw link,
        hip roll link, thigh, shank, foot (the frames of ``wbc.kinematics``).
    sole_radius_m
        Radius of the line foot's rounded sole (m): the sole is a capsule whose lowest line, in
        the foot frame, runs through the sole point from heel to toe. A foot tilted on its toe
        or heel touches the ground at that end's rounded edge, not at the sole point, which the
        estimator's ground-height measurement needs (:mod:`wbc.estimation.kalman`).
    """

    legs: tuple[LegGeometry, LegGeometry]
    toe_m: float
    heel_m: float
    torque_limit_nm: NDArray[np.float64]
    q_stand_rad: NDArray[np.float64]
    trunk_mass_kg: float
    trunk_com_base_m: NDArray[np.float64]
    trunk_inertia_kgm2: NDArray[np.float64]
    link_masses_kg: NDArray[np.float64]
    link_coms_m: NDArray[np.float64]
    link_inertias_kgm2: NDArray[np.float64]
    sole_radius_m: float

    def __post_init__(self) -> None:
        if (len(self.legs) != 2
                or not all(isinstance(leg, LegGeometry) for leg in self.legs)):
            raise InvalidInput("legs: expected (right, left) LegGeometry")
        for name in ("toe_m", "heel_m", "trunk_mass_kg"):
            object.__setattr__(self, name, as_scalar(name, getattr(self, name), minimum=0.0,
                                                     strict=True))
        # Zero is a sharp line foot, which the estimator handles.
        object.__setattr__(self, "sole_radius_m", as_scalar("sole_radius_m",
                                                            self.sole_radius_m, minimum=0.0))
        shapes = {"torque_limit_nm": (len(JOINT_NAMES),), "q_stand_rad": (len(JOINT_NAMES),),
                  "trunk_com_base_m": (3,), "trunk_inertia_kgm2": (3,), "link_masses_kg": (2, 5),
                  "link_coms_m": (2, 5, 3), "link_inertias_kgm2": (2, 5, 3)}
        for name, shape in shapes.items():
            array = as_array(name, getattr(self, name), shape).copy()
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        for name in ("link_masses_kg", "trunk_inertia_kgm2", "link_inertias_kgm2"):
            if not (getattr(self, name) >= 0.0).all():
                raise InvalidInput(f"{name}: must be >= 0, got {getattr(self, name).tolist()}")
        if not (self.torque_limit_nm > 0.0).all():
            raise InvalidInput(f"torque_limit_nm: must be positive, got "
                               f"{self.torque_limit_nm.tolist()}")

    @property
    def mass_kg(self) -> float:
        """Total mass (kg)."""
        return float(self.trunk_mass_kg + self.link_masses_kg.sum())


    def record(self) -> RobotRecord:
        """The constants as the compiled tick reads them."""
        return RobotRecord(np.array([leg.offsets for leg in self.legs]), float(self.toe_m),
                           float(self.heel_m), np.array(self.torque_limit_nm),
                           float(self.trunk_mass_kg), np.array(self.trunk_com_base_m),
                           np.array(self.trunk_inertia_kgm2), np.array(self.link_masses_kg),
                           np.array(self.link_coms_m), np.array(self.link_inertias_kgm2),
                           float(self.sole_radius_m))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists and floats) for JSON; :meth:`from_dict` reads it back."""
        return {
            "legs": [{name: getattr(leg, name).tolist() for name in _OFFSET_FIELDS}
                     for leg in self.legs],
            "toe_m": self.toe_m, "heel_m": self.heel_m,
            "torque_limit_nm": self.torque_limit_nm.tolist(),
            "q_stand_rad": self.q_stand_rad.tolist(), "trunk_mass_kg": self.trunk_mass_kg,
            "trunk_com_base_m": self.trunk_com_base_m.tolist(),
            "trunk_inertia_kgm2": self.trunk_inertia_kgm2.tolist(),
            "link_masses_kg": self.link_masses_kg.tolist(),
            "link_coms_m": self.link_coms_m.tolist(),
            "link_inertias_kgm2": self.link_inertias_kgm2.tolist(),
            "sole_radius_m": self.sole_radius_m,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RobotDescription:
        """The description :meth:`to_dict` wrote; raises :class:`wbc.InvalidInput` on a bad
        field."""
        try:
            legs = tuple(LegGeometry(**{name: leg[name] for name in _OFFSET_FIELDS})
                         for leg in data["legs"])
            return cls(legs=legs, toe_m=data["toe_m"], heel_m=data["heel_m"],  # type: ignore[arg-type]
                       torque_limit_nm=data["torque_limit_nm"], q_stand_rad=data["q_stand_rad"],
                       trunk_mass_kg=data["trunk_mass_kg"],
                       trunk_com_base_m=data["trunk_com_base_m"],
                       trunk_inertia_kgm2=data["trunk_inertia_kgm2"],
                       link_masses_kg=data["link_masses_kg"], link_coms_m=data["link_coms_m"],
                       link_inertias_kgm2=data["link_inertias_kgm2"],
                       sole_radius_m=data["sole_radius_m"])
        except (KeyError, TypeError) as error:
            raise InvalidInput(f"robot description: missing or malformed field ({error})") from None

