"""Per-episode domain randomization of the model: foot friction, trunk mass, motor strength."""

from __future__ import annotations

import mujoco
import numpy as np

from bonnie_env.robot import JOINT_NAMES, BonnieModel


class DomainRandomization:
    """Uniform factors drawn at each reset, applied to the nominal model.

    Parameters
    ----------
    robot
        The simulated robot; its model's values at construction are the nominal ones.
    friction_range, mass_scale_range, motor_strength_range
        Uniform ranges of the factor on the feet's sliding friction, on the trunk's mass and
        inertia, and on each motor's gear (so the factor acts at saturation too: ``ctrlrange``
        clamps the command before the gear multiplies it).
    """

    def __init__(self, robot: BonnieModel, friction_range: tuple[float, float],
                 mass_scale_range: tuple[float, float],
                 motor_strength_range: tuple[float, float]) -> None:
        self.robot = robot
        self.friction_range = friction_range
        self.mass_scale_range = mass_scale_range
        self.motor_strength_range = motor_strength_range
        m = robot.model
        self._friction = m.geom_friction.copy()
        self._mass = m.body_mass.copy()
        self._inertia = m.body_inertia.copy()
        self._gear = m.actuator_gear[:, 0].copy()
        #: The last drawn motor strength factors, :data:`JOINT_NAMES` order.
        self.motor_strength = np.ones(len(JOINT_NAMES))

    def apply(self, rng: np.random.Generator) -> None:
        """Draw this episode's factors and write them into the model. Derived constants
        (subtree masses, which ``subtree_com`` and the ``com_vel`` sensor divide by) follow
        through ``mj_setConst``, which also rewrites ``qpos``: reset the data afterwards."""
        robot, m = self.robot, self.robot.model
        m.geom_friction[:] = self._friction
        m.geom_friction[robot.foot_geom, 0] *= rng.uniform(*self.friction_range)
        scale = rng.uniform(*self.mass_scale_range)
        m.body_mass[:] = self._mass
        m.body_inertia[:] = self._inertia
        m.body_mass[robot.base_body] *= scale
        m.body_inertia[robot.base_body] *= scale
        self.motor_strength = rng.uniform(*self.motor_strength_range, size=len(JOINT_NAMES))
        m.actuator_gear[robot.actuator, 0] = self._gear[robot.actuator] * self.motor_strength
        mujoco.mj_setConst(m, robot.data)
