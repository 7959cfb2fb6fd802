"""The WBC's configuration for the simulated Bonnie: its mass and its own composite inertia."""

from __future__ import annotations

import mujoco
import numpy as np

import wbc
from bonnie_env.robot import BonnieModel


def default_wbc_config(robot: BonnieModel) -> wbc.WBCConfig:
    """WBC configuration for this model: its mass, its standing composite inertia, and yaw gains
    and yaw-moment bounds tuned on it.

    Yaw: in single support the body turns about the stance hip, not about its CoM, so it is
    about 2.4 times heavier in yaw than the single rigid body says (0.17 against 0.07 kg m^2),
    and the swing leg kicks it at every step. With ``K_wp,z = 50``, ``K_wd,z = 30`` (from 40
    and 8) and ``|tau_z| <= 6 N m``, which the 0.15 m sole can resist at half the robot's weight
    (torsional and end friction, condim 4 in bonnie.xml), the scripted gait's mean yaw-rate
    error fell from 0.85 to 0.74 rad/s.
    """
    # A scratch copy of the model and data at the standing keyframe: the robot's own data is
    # left exactly as it was.
    scratch = BonnieModel(robot.model)
    mujoco.mj_resetDataKeyframe(scratch.model, scratch.data, scratch.stand_key)
    mujoco.mj_forward(scratch.model, scratch.data)
    inertia = scratch.composite_inertia_body()
    inertia = 0.5 * (inertia + inertia.T)
    return wbc.WBCConfig(
        mass_kg=robot.mass_kg, inertia_body_kgm2=inertia,
        k_wp=np.diag([60.0, 60.0, 50.0]), k_wd=np.diag([10.0, 10.0, 30.0]),
        tau_z_min_nm=-6.0, tau_z_max_nm=6.0, solver="native",
    )
