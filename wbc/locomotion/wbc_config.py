"""The WBC's configuration for a robot, from its description alone: mass, the composite inertia
at the standing pose, and the yaw gains and bounds tuned on Bonnie."""

from __future__ import annotations

import numpy as np

from wbc.config import WBCConfig
from wbc.locomotion.robot import RobotDescription
from wbc.mass_properties import composite_inertia_base


def default_wbc_config(robot: RobotDescription, solver: str = "native") -> WBCConfig:
    """WBC configuration for ``robot``: its mass, its composite inertia about the CoM at the
    standing pose (base frame, :func:`wbc.mass_properties.composite_inertia_base`), and yaw
    gains and yaw-moment bounds tuned on Bonnie.

    Yaw: in single support the body turns about the stance hip, not about its CoM, so it is
    about 2.4 times heavier in yaw than the single rigid body says (0.17 against 0.07 kg m^2),
    and the swing leg kicks it at every step. With ``K_wp,z = 50``, ``K_wd,z = 30`` (from 40
    and 8) and ``|tau_z| <= 6 N m``, which the 0.15 m sole can resist at half the robot's weight
    (torsional and end friction, condim 4 in bonnie.xml), the scripted gait's mean yaw-rate
    error fell from 0.85 to 0.74 rad/s.
    """
    inertia = np.empty((3, 3))
    composite_inertia_base(robot.record(), np.array(robot.q_stand_rad), inertia)
    return WBCConfig(
        mass_kg=robot.mass_kg, inertia_body_kgm2=0.5 * (inertia + inertia.T),
        k_wp=np.diag([60.0, 60.0, 50.0]), k_wd=np.diag([10.0, 10.0, 30.0]),
        tau_z_min_nm=-6.0, tau_z_max_nm=6.0, solver=solver,
    )
