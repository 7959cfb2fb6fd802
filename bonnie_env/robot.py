"""Bonnie in MuJoCo: where the model lives, its names, and named accessors on ``MjData``.

Everything the environment reads from the simulator goes through :class:`BonnieModel`, so the
rest of the package never indexes ``qpos`` by hand.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.kinematics import LEG_JOINT_NAMES as LEG_JOINTS
from wbc.kinematics import LegGeometry
from wbc.locomotion import JOINT_NAMES, SIDES, RobotDescription, State

FOOT_SITES = ("right_foot", "left_foot")
FOOT_GEOMS = ("right_foot_collision", "left_foot_collision")
#: Bodies of one leg's chain below the base, ``{side}_{name}``, each moved by the joint of the
#: same position in :data:`LEG_JOINTS`.
LEG_BODIES = ("hip_yaw_link", "hip_roll_link", "thigh", "shank", "foot")
#: Each joint's axis in its body's frame (the chain that ``wbc.kinematics`` implements).
LEG_AXES = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0))


def model_dir() -> Path:
    """Folder of the MJCF: ``bonnie_env/models`` when installed, ``models/`` in a checkout."""
    installed = Path(__file__).resolve().parent / "models"
    if (installed / "scene.xml").is_file():
        return installed
    checkout = Path(__file__).resolve().parent.parent / "models"
    if (checkout / "scene.xml").is_file():
        return checkout
    raise FileNotFoundError(f"Bonnie's MJCF not found in {installed} or {checkout}")


def scene_xml() -> Path:
    """Path of ``scene.xml`` (the robot on a floor)."""
    return model_dir() / "scene.xml"


class BonnieModel:
    """A compiled Bonnie scene and named, allocation-light views of its state.

    Parameters
    ----------
    model
        Compiled scene; default loads :func:`scene_xml`.
    """

    def __init__(self, model: mujoco.MjModel | None = None) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(scene_xml())) if model is None else model
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.base_body = m.body("base").id
        self.joint_qpos = np.array([m.joint(n).qposadr[0] for n in JOINT_NAMES])
        self.joint_qvel = np.array([m.joint(n).dofadr[0] for n in JOINT_NAMES])
        self.actuator = np.array([m.actuator(n).id for n in JOINT_NAMES])
        if not np.array_equal(self.actuator, np.arange(len(JOINT_NAMES))):
            raise ValueError("bonnie.xml: actuators must be ordered as JOINT_NAMES")
        self.torque_limit = m.actuator_ctrlrange[self.actuator, 1].copy()
        self.foot_site = np.array([m.site(n).id for n in FOOT_SITES])
        self.foot_geom = np.array([m.geom(n).id for n in FOOT_GEOMS])
        self.floor_geom = m.geom("floor").id
        #: Geoms a robot may only touch with its feet (the floor; terrain, once added).
        self.ground_geoms = np.array([self.floor_geom])
        # Each geom's role in the fall check (GROUND, FOOT or 0), indexed by geom id: a table
        # lookup per contact, where np.isin cost 80 us per policy step.
        self._geom_role = np.zeros(m.ngeom, np.int64)
        self._geom_role[self.foot_geom] = FOOT
        self._geom_role[self.ground_geoms] = GROUND
        self.stand_key = m.key("stand").id
        self.mass_kg = float(mujoco.mj_getTotalmass(m))
        # Per leg, the dof columns of its five joints in a full Jacobian.
        self.leg_dofs = self.joint_qvel.reshape(2, 5)
        self.leg_dof_start = self.leg_dofs[:, 0].copy()
        if not all(np.array_equal(d, np.arange(d[0], d[0] + 5)) for d in self.leg_dofs):
            raise ValueError("bonnie.xml: each leg's five dofs must be contiguous")
        # Sensor addresses, resolved once: a by-name lookup costs microseconds per call.
        self._com_vel = self._sensor_slice("com_vel")
        self._touch = np.array([m.sensor(n).adr[0] for n in ("right_foot_touch",
                                                              "left_foot_touch")])
        if self._touch[1] != self._touch[0] + 1:
            raise ValueError("model: the soles' touch sensors must be adjacent, right first")
        #: The soles' touch sensors in ``sensordata`` (a slice, so that it gives views).
        self.touch_slice = slice(int(self._touch[0]), int(self._touch[0]) + 2)
        if not (np.array_equal(self.joint_qpos, np.arange(7, 17))
                and np.array_equal(self.joint_qvel, np.arange(6, 16))):
            raise ValueError("model: the base's free joint must come first, then the ten leg "
                             "joints in JOINT_NAMES order")
        # Views of the state, made once (a view costs a microsecond; the env reads these at
        # every step).
        d = self.data
        self._rotation = d.xmat[self.base_body].reshape(3, 3)
        self._com = d.subtree_com[self.base_body]
        self._com_velocity = d.sensordata[self._com_vel]

    def description(self) -> RobotDescription:
        """The robot as the action layer knows it, read from the compiled model.

        Leg offsets from the chain's body positions (each body must be unrotated, and each
        joint on its body's origin with the axis of :data:`LEG_AXES`), toe, heel and sole radius
        from the foot's collision capsule, torque limits from the actuators' ``ctrlrange``,
        the standing pose from the ``stand`` keyframe, masses and centres of mass from the
        bodies' inertials (nominal: the environment's randomization changes the model later).

        Raises
        ------
        ValueError
            If the model does not have the topology ``wbc.kinematics`` implements.
        """
        m = self.model
        legs = []
        parent = m.body("base").id
        for side in SIDES:
            offsets = []
            for body_name, joint_name, axis in zip(LEG_BODIES, LEG_JOINTS, LEG_AXES, strict=True):
                body = m.body(f"{side}_{body_name}")
                joint = m.joint(f"{side}_{joint_name}")
                if not (body.parentid[0] == parent and joint.bodyid[0] == body.id
                        and np.allclose(body.quat, [1.0, 0.0, 0.0, 0.0], atol=1e-12)
                        and np.allclose(joint.pos, 0.0, atol=1e-12)
                        and np.allclose(joint.axis, axis, atol=1e-12)):
                    raise ValueError(f"model: {side}_{body_name} must be a child of the link "
                                     f"above it, unrotated, moved by {side}_{joint_name} on its "
                                     f"origin with axis {axis} (wbc.kinematics' chain)")
                offsets.append(body.pos.copy())
                parent = body.id
            parent = m.body("base").id
            site = m.site(f"{side}_foot")
            if site.bodyid[0] != m.body(f"{side}_foot").id:
                raise ValueError(f"model: site {side}_foot must be on body {side}_foot")
            offsets.append(site.pos.copy())
            legs.append(LegGeometry(*offsets))
        ends = []
        for side, name in enumerate(FOOT_GEOMS):
            geom = m.geom(name)
            rotation = np.empty(9)
            mujoco.mju_quat2Mat(rotation, geom.quat)
            axis = rotation.reshape(3, 3)[:, 2]
            if geom.type[0] != mujoco.mjtGeom.mjGEOM_CAPSULE or not np.allclose(
                    np.abs(axis), [1.0, 0.0, 0.0], atol=1e-9):
                raise ValueError(f"model: {name} must be a capsule along the foot's x axis "
                                 "(a line foot)")
            sole = m.site(FOOT_SITES[side]).pos
            radius = float(geom.size[0])
            # The estimator takes the sole point to lie on the capsule's lowest line.
            if not np.allclose([geom.pos[1], geom.pos[2] - radius], sole[1:], atol=1e-9):
                raise ValueError(f"model: site {FOOT_SITES[side]} must lie on the lowest line "
                                 f"of {name} (y {geom.pos[1]}, z {geom.pos[2] - radius} m)")
            tips = geom.pos[0] + geom.size[1], geom.pos[0] - geom.size[1]
            ends.append((max(tips) - sole[0], sole[0] - min(tips), radius))
        if not np.allclose(ends[0], ends[1], atol=1e-12):
            raise ValueError(f"model: the feet differ (toe, heel, radius {ends[0]} and "
                             f"{ends[1]} m)")
        if not (np.allclose(m.actuator_gear[self.actuator, 0], 1.0)
                and np.allclose(m.actuator_ctrlrange[self.actuator, 0], -self.torque_limit)):
            raise ValueError("model: each actuator must be a direct torque motor (gear 1) with "
                             "a symmetric ctrlrange (the torques are written as ctrl)")
        stand = m.key("stand").qpos[self.joint_qpos]
        links = [[m.body(f"{side}_{name}") for name in LEG_BODIES] for side in SIDES]
        base = m.body("base")
        bodies = [base, *(b for leg in links for b in leg)]
        if not all(np.allclose(b.iquat, [1.0, 0.0, 0.0, 0.0]) for b in bodies) \
                or m.nbody != 1 + len(bodies):
            raise ValueError("model: the bodies' inertial frames must be unrotated, and the "
                             "robot must be the base and its two five-link legs")
        return RobotDescription(
            legs=(legs[0], legs[1]), toe_m=ends[0][0], heel_m=ends[0][1],
            torque_limit_nm=self.torque_limit, q_stand_rad=stand,
            trunk_mass_kg=float(base.mass[0]), trunk_com_base_m=base.ipos.copy(),
            trunk_inertia_kgm2=base.inertia.copy(),
            link_masses_kg=np.array([[b.mass[0] for b in leg] for leg in links]),
            link_coms_m=np.array([[b.ipos for b in leg] for leg in links]),
            link_inertias_kgm2=np.array([[b.inertia for b in leg] for leg in links]),
            sole_radius_m=ends[0][2])

    def state_views(self) -> State:
        """The action layer's input as views of ``MjData`` (no copies: each reads the current
        simulation): base rotation, the free joint's body-frame angular velocity (a gyro), the
        joints, the base origin and its velocity, the whole-robot CoM (``subtree_com``) and its
        velocity (the ``com_vel`` sensor); and a new (2,) array for the feet's sensed contact,
        which the env's loop fills from the touch sensors at each tick
        (:func:`bonnie_env.loop.sense_contact`)."""
        d, base = self.data, self.base_body
        return State(d.xmat[base].reshape(3, 3), d.qvel[3:6], d.qpos[7:17], d.qvel[6:16],
                     d.qpos[0:3], d.qvel[0:3], d.subtree_com[base], d.sensordata[self._com_vel],
                     np.zeros(2))

    def _sensor_slice(self, name: str) -> slice:
        sensor = self.model.sensor(name)
        return slice(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))

    # -- state -------------------------------------------------------------------------------
    def base_rotation(self) -> NDArray[np.float64]:
        """``R_body_to_world`` of the base (3, 3), a view of ``MjData``."""
        return self._rotation

    def com_position(self) -> NDArray[np.float64]:
        """Whole-robot CoM (m, world), a view of ``MjData``."""
        return self._com

    def com_velocity(self) -> NDArray[np.float64]:
        """Whole-robot CoM velocity (m/s, world): the ``com_vel`` sensor (``subtreelinvel``), a
        view of ``MjData``."""
        return self._com_velocity

    def foot_contact_forces(self) -> NDArray[np.float64]:
        """Normal force on each sole (N), from the touch sensors: (2,)."""
        return self.data.sensordata[self._touch]

    def add_ground_geom(self, geom: int | None) -> None:
        """Count ``geom`` (a terrain's) as ground for :meth:`nonfoot_floor_contact`; None
        adds nothing."""
        if geom is not None:
            self.ground_geoms = np.append(self.ground_geoms, geom)
            self._geom_role[geom] = GROUND

    def fallen(self, ground_height_m: float = 0.0) -> bool:
        """Whether the robot has fallen: CoM less than 0.3 m above the ground under it
        (``ground_height_m``, m, world z), tilt beyond 60 degrees (the base's z axis below 0.5
        of vertical), or anything but a foot on the floor or the terrain."""
        return bool(self.com_position()[2] - ground_height_m < 0.3
                    or self.base_rotation()[2, 2] < 0.5 or self.nonfoot_floor_contact())

    def nonfoot_floor_contact(self) -> bool:
        """Whether anything but a foot touches the floor or the terrain (a fall)."""
        # (ncon, 2): one array access, not one per contact.
        return bool(touches_ground_off_foot(self.data.contact.geom, self._geom_role))


#: Roles of a geom in :func:`touches_ground_off_foot`.
GROUND, FOOT = 1, 2


@njit
def touches_ground_off_foot(contact_geoms: NDArray[np.int32],
                            geom_role: NDArray[np.int64]) -> bool:
    """Whether a contact of ``contact_geoms`` (ncon, 2: the geom ids of each contact) pairs a
    :data:`GROUND` geom with anything but a :data:`FOOT` (``geom_role``: each geom's role)."""
    for k in range(contact_geoms.shape[0]):
        first, second = geom_role[contact_geoms[k, 0]], geom_role[contact_geoms[k, 1]]
        if (first == GROUND and second != FOOT) or (second == GROUND and first != FOOT):
            return True
    return False

