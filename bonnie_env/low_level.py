"""The action layer: what runs at every control tick between a policy step and the motors.

A :class:`Command` (set once per policy step) says how the body should move and how the feet
should step. Each control tick :class:`LowLevelController`:

1. advances the gait clock and reads the contact schedule;
2. builds the WBC reference: CoM position and velocity targets, orientation, feed-forwards;
3. solves the seed's QP (``wbc.SingleRigidBodyWBC``) for the stance feet's wrenches;
4. stance legs: ``tau = -J^T w`` on hip yaw, hip roll, hip pitch and knee (``J`` the sole
   point's world Jacobian rows ``[v; omega_z]``), and the released ankle driven by the ankle
   strategy: the centre of pressure moves with the CoM's horizontal error and velocity along
   the heading, ``tau_ankle = f_z cop``, clipped to the foot
   (``-0.95 f_z heel <= tau_ankle <= 0.95 f_z toe``). The QP has no pitch moment (the
   4-component wrench), and without this the sagittal plane is an inverted pendulum on a line
   contact (the seed's README). The seed prototype's PD on trunk pitch is kept as an option
   (``ankle_kp_nm_per_rad``); it did not stand on this model;
5. swing legs: the sole tracks a path from lift-off to a Raibert foothold with task-space PD
   (``tau = J_v^T F`` on hip roll, hip pitch and knee), hip yaw holds its angle relative to the
   trunk, and the ankle keeps the foot level.

Torques are clipped to the motors' limits; a non-finite torque is never sent (it raises).

Two implementations of the tick, held to each other by the tests: the compiled one
(:mod:`bonnie_env.tick`, used with the ``native`` WBC solver when numba is present, the
default) and :meth:`LowLevelController._step_python`, which runs with any WBC backend.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

import wbc
from bonnie_env import tick
from bonnie_env.gait import GaitClock
from bonnie_env.robot import HEEL_M, LEG_JOINTS, SIDES, TOE_M, BonnieModel
from bonnie_env.swing import raibert_foothold, swing_trajectory
from wbc import kernels
from wbc._jit import COMPILED
from wbc.joint_torques import _joint_torques


@dataclasses.dataclass
class Command:
    """What the policy (or a script) asks of the action layer for one policy step.

    Attributes
    ----------
    a_com_feedforward_mps2
        Added to the WBC's CoM PD law (m/s^2), in the heading frame (x forward, y left, z up).
    roll_rad, pitch_rad
        Desired trunk roll and pitch (rad).
    yaw_offset_rad
        Desired yaw relative to the commanded heading (rad).
    period_s
        Gait cycle period (s): one step of each leg.
    duty
        Fraction of the cycle each foot is in stance, in [0.5, 1]; 1 means stand.
    foothold_offset_m
        Added to the Raibert foothold (m, heading frame x, y); the left foot's y is mirrored.
    swing_height_m
        Apex of the swing foot above the ground (m).
    velocity_command
        Commanded forward and lateral speed (m/s, heading frame) and yaw rate (rad/s).
    """

    a_com_feedforward_mps2: NDArray[np.float64] = dataclasses.field(
        default_factory=lambda: np.zeros(3))
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_offset_rad: float = 0.0
    period_s: float = 0.7
    duty: float = 1.0
    foothold_offset_m: NDArray[np.float64] = dataclasses.field(
        default_factory=lambda: np.zeros(2))
    swing_height_m: float = 0.06
    velocity_command: NDArray[np.float64] = dataclasses.field(
        default_factory=lambda: np.zeros(3))


@dataclasses.dataclass(frozen=True)
class LowLevelGains:
    """Gains of the parts of the action layer outside the QP (documented choices).

    Attributes
    ----------
    ankle_kp_nm_per_rad, ankle_kd_nms_per_rad
        The seed prototype's ankle strategy on trunk pitch, per stance foot (N m/rad,
        N m s/rad). Off by default: on this model it fell within 2 s at 40 and 3 (README).
    cop_kp, cop_kd_s
        The default ankle strategy: the centre of pressure moves ``cop_kp`` (m per m) with the
        CoM's horizontal offset from the support point and ``cop_kd_s`` (s) with its velocity
        error, along the heading; ``tau_ankle = f_z * cop``. Chosen by measurement: 2.0 and 0.5
        stand and survive 3 N s pushes from all four sides.
    cop_edge_fraction
        How far towards toe and heel the centre of pressure may go (fraction of 0.09 m and
        0.06 m). 0.95 took the largest survived sagittal push from 3.0 to 3.5 N s (0.8 and 0.9
        gave 3.0 and 3.25); 1.0 would let the foot start to roll.
    swing_kp_n_per_m, swing_kd_ns_per_m
        Task-space PD of a swing sole (N/m, N s/m): about 19 rad/s (3 Hz), critically damped
        within a factor 1.4, on the 1.7 kg leg.
    swing_gravity_n
        Upward feed-forward on a swing sole (N): the weight of thigh, shank and foot.
    hip_yaw_kp, hip_yaw_kd
        Swing hip-yaw joint PD (N m/rad, N m s/rad).
    swing_ankle_kp, swing_ankle_kd
        Swing ankle joint PD that keeps the foot level (N m/rad, N m s/rad).
    raibert_gain_s
        Velocity-error gain of the foothold heuristic (s).
    com_height_m
        CoM height target (m); about the standing keyframe's.
    """

    ankle_kp_nm_per_rad: float = 0.0
    ankle_kd_nms_per_rad: float = 0.0
    cop_kp: float = 2.0
    cop_kd_s: float = 0.5
    cop_edge_fraction: float = 0.95
    swing_kp_n_per_m: float = 600.0
    swing_kd_ns_per_m: float = 25.0
    swing_gravity_n: float = 17.0
    hip_yaw_kp: float = 30.0
    hip_yaw_kd: float = 1.0
    swing_ankle_kp: float = 15.0
    swing_ankle_kd: float = 0.5
    raibert_gain_s: float = 0.25
    com_height_m: float = 0.50


#: Hip yaw joint positions in the base frame (m): bonnie.xml.
HIP_OFFSETS_BASE_M = np.array([[0.0, -0.09, -0.05], [0.0, 0.09, -0.05]])
_WRENCH_ROWS = [0, 1, 2, 5]


def _rot_z(yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rpy(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


class LowLevelController:
    """WBC, ankle strategy and swing control for one Bonnie, stateful across ticks.

    Parameters
    ----------
    robot
        The simulated robot the controller reads and whose torques it computes.
    config
        WBC configuration; default: :func:`default_wbc_config` for this model.
    gains
        Gains outside the QP.
    """

    def __init__(self, robot: BonnieModel, config: wbc.WBCConfig | None = None,
                 gains: LowLevelGains | None = None) -> None:
        self.robot = robot
        self.config = default_wbc_config(robot) if config is None else config
        self.gains = LowLevelGains() if gains is None else gains
        self.wbc = wbc.SingleRigidBodyWBC(self.config)
        #: Heading, phase, lift-off points, ``u_prev`` and the last tick's outputs, in the
        #: slots of :mod:`bonnie_env.tick` (shared by both implementations of :meth:`step`).
        self.memory = np.zeros(tick.MEMORY_SIZE)
        self._liftoff = self.memory[tick.LIFTOFF:tick.LIFTOFF + 6].reshape(2, 3)
        self.torque = np.zeros(10)
        #: Whether :meth:`step` runs the compiled tick (``native`` solver, numba present) or the
        #: Python one (any other backend).
        self.compiled = self.config.solver == "native" and COMPILED
        self._wbc_arrays = kernels.pack_config(self.config)
        self._gains_array = np.array([getattr(self.gains, f.name)
                                      for f in dataclasses.fields(LowLevelGains)])
        self._foot_geometry = np.array([TOE_M, HEEL_M])
        self._command_key: Command | None = None
        self._command_array = np.zeros(14)
        self._outputs = (np.zeros(8), np.zeros(6), np.zeros(6), np.zeros((4, 3)))
        d, m, sites = robot.data, robot.model, robot.foot_site
        stride = int(sites[1] - sites[0])
        if stride <= 0:
            raise ValueError("bonnie.xml: the right foot site must come before the left one")
        leg_joints = np.array([[m.joint(f"{side}_{joint}").id for joint in LEG_JOINTS]
                               for side in SIDES], dtype=np.int64)
        self._jacobians = np.zeros((2, 6, m.nv))
        #: Views of MjData, taken once (its arrays keep their memory for its lifetime), and the
        #: model's index arrays beside them: the kernels' state inputs.
        self.views = tick.TickViews(
            d.qpos, d.qvel, d.xmat[robot.base_body].reshape(3, 3),
            d.subtree_com[robot.base_body], d.sensordata[robot._com_vel],
            d.site_xpos[sites[0]:sites[1] + 1:stride],
            d.xpos[robot.base_body], d.xanchor, d.xaxis, leg_joints, self._jacobians,
            robot.joint_qpos.astype(np.int64), robot.leg_dof_start.astype(np.int64),
            robot.torque_limit,
        )
        # control_tick's arguments before dt_s: the command and constants, then the views.
        self._head = (self._command_array, self._gains_array, self.memory, self._wbc_arrays,
                      HIP_OFFSETS_BASE_M, self._foot_geometry)
        self._tail = tuple(self.views)
        self._result: wbc.WBCResult | None = None
        self._result_tick = -1
        self._ticks = 0
        self.reset()

    @property
    def heading_rad(self) -> float:
        """Commanded heading (rad, world yaw), integrated from the yaw-rate command."""
        return float(self.memory[tick.HEADING])

    @heading_rad.setter
    def heading_rad(self, value: float) -> None:
        self.memory[tick.HEADING] = value

    @property
    def clock(self) -> GaitClock:
        """The gait clock (a copy: the phase lives in :attr:`memory`)."""
        return GaitClock(float(self.memory[tick.PHASE]))

    @property
    def contact(self) -> tuple[bool, bool]:
        """The last tick's contact schedule ``(right_in_stance, left_in_stance)``."""
        return bool(self.memory[tick.CONTACT]), bool(self.memory[tick.CONTACT + 1])

    @property
    def last_solved(self) -> bool:
        """Whether the last tick's QP was solved (False: the fallback wrench was sent)."""
        return self.memory[tick.STATUS] == 1.0

    @property
    def last_residual_n(self) -> float:
        """``|A u - b_d|`` (N) of the last tick."""
        return float(self.memory[tick.RESIDUAL])

    @property
    def last_u(self) -> NDArray[np.float64]:
        """A copy of the last tick's wrenches ``u`` (8,): zeros before the first tick."""
        if self.compiled:
            return self._outputs[0].copy()
        return np.zeros(8) if self._result is None else np.array(self._result.u)

    @property
    def last_result(self) -> wbc.WBCResult | None:
        """The last tick's :class:`wbc.WBCResult` (``None`` before the first tick)."""
        if self.compiled and self._result_tick != self._ticks and self._ticks > 0:
            u, b_d, residual, desired = (a.copy() for a in self._outputs)
            status = int(self.memory[tick.STATUS])
            u.setflags(write=False)
            self._result = wbc.WBCResult(
                u, wbc.WBCStatus.SOLVED if status == 1 else wbc.WBCStatus.FALLBACK, 0.0, b_d,
                residual, desired[2], desired[3],
                "" if status == 1 else f"native: code {status}")
            self._result_tick = self._ticks
        return self._result

    def reset(self, heading_rad: float = 0.0, phase: float = 0.0) -> None:
        """Start a new episode: heading, gait phase, WBC memory."""
        self.wbc.reset()
        self.memory[:] = 0.0
        self.memory[tick.HEADING] = heading_rad
        self.memory[tick.PHASE] = phase
        self.memory[tick.WAS_STANCE:tick.WAS_STANCE + 2] = 1.0
        self.memory[tick.CONTACT:tick.CONTACT + 2] = 1.0
        self.memory[tick.STATUS] = 1.0
        self._liftoff[:] = self.robot.foot_positions()
        self._result = None
        self._ticks = 0
        self._result_tick = -1
        self.torque[:] = 0.0

    def kernel_arguments(self, command: Command) -> tuple[tuple, tuple]:
        """The arguments of :func:`bonnie_env.tick.control_tick` before ``dt_s``, as the two
        tuples ``(command and constants, views)``, for ``command``: for loops that call the
        kernel themselves."""
        if command is not self._command_key:
            self._pack(command)
        return self._head, self._tail

    def _pack(self, command: Command) -> NDArray[np.float64]:
        """Write ``command`` into the kernel's (14,) command array; :meth:`step` calls this
        only when the command object changes."""
        c = command
        self._command_array[:] = (
            *c.a_com_feedforward_mps2, c.roll_rad, c.pitch_rad, c.yaw_offset_rad,
            c.period_s, c.duty, *c.foothold_offset_m, c.swing_height_m, *c.velocity_command)
        self._command_key = command
        return self._command_array

    def step(self, command: Command, dt_s: float) -> NDArray[np.float64]:
        """Joint torques (N m, ordered as ``JOINT_NAMES``) for one control tick of ``dt_s``.

        The command is read as it is at the call; a changed command must be a new
        :class:`Command` object (the compiled tick re-packs it only then).

        Raises
        ------
        wbc.InvalidInput
            If the measured state is not finite.
        FloatingPointError
            If a torque came out non-finite (none is sent).
        """
        self._ticks += 1
        if not self.compiled:
            return self._step_python(command, dt_s)
        if command is not self._command_key:
            self._pack(command)
        code = tick.control_tick(*self._head, *self._tail, dt_s, *self._outputs, self.torque)
        if code == kernels.INVALID_INPUT:
            raise wbc.InvalidInput("state: the measured state is not finite")
        if code == tick.NON_FINITE_TORQUE:
            raise FloatingPointError("non-finite joint torque (zero sent)")
        return self.torque

    def _step_python(self, command: Command, dt_s: float) -> NDArray[np.float64]:
        """:meth:`step` in Python, for any WBC backend: the reference the compiled tick is held
        to. 3-vectors are Python floats, and the heading rotation is applied by hand."""
        robot, g = self.robot, self.gains
        vx, vy, wz = command.velocity_command.tolist()
        memory = self.memory
        memory[tick.HEADING] += wz * dt_s
        clock = self.clock
        clock.advance(dt_s, command.period_s)
        memory[tick.PHASE] = clock.phase
        contact, progress = clock.schedule(command.duty)
        memory[tick.CONTACT:tick.CONTACT + 2] = contact
        memory[tick.PROGRESS:tick.PROGRESS + 2] = progress
        heading = float(memory[tick.HEADING])
        ch, sh = math.cos(heading), math.sin(heading)

        feet = robot.foot_positions()
        state = wbc.RigidBodyState(robot.com_position(), robot.com_velocity(),
                                   robot.base_rotation(), robot.omega_world(), feet)
        x = state._floats  # the state's entries as Python floats
        px, py, _ = x["p_com_world_m"]
        v_com = x["v_com_world_mps"]
        foot = x["p_foot_world_m"]
        v_cmd = (ch * vx - sh * vy, sh * vx + ch * vy, 0.0)
        if vx == 0.0 and vy == 0.0:
            # Standing or stepping in place: hold the CoM over the middle of the feet. When a
            # speed is commanded the CoM has no position target, only the velocity one.
            px, py = 0.5 * (foot[0] + foot[3]), 0.5 * (foot[1] + foot[4])
        ax, ay, az = command.a_com_feedforward_mps2.tolist()
        reference = wbc.Reference(
            p_com_world_m=(px, py, g.com_height_m),
            v_com_world_mps=v_cmd,
            R_body_to_world=_rpy(command.roll_rad, command.pitch_rad,
                                 heading + command.yaw_offset_rad),
            omega_world_radps=(0.0, 0.0, wz),
            a_com_feedforward_world_mps2=(ch * ax - sh * ay, sh * ax + ch * ay, az),
        )
        result = self.wbc.solve(state, reference, contact)
        self._result = result
        memory[tick.STATUS] = 1.0 if result.solved else -1.0
        memory[tick.RESIDUAL] = math.sqrt(float(result.residual @ result.residual))

        r = x["R_body_to_world"]
        omega = x["omega_world_radps"]
        # Trunk pitch in the heading frame (forward lean positive) and its rate.
        pitch = math.atan2(-r[6], r[0] * ch + r[3] * sh)
        pitch_error = pitch - command.pitch_rad
        pitch_rate = -sh * omega[0] + ch * omega[1]
        if contact[0] and contact[1]:
            sx, sy = 0.5 * (foot[0] + foot[3]), 0.5 * (foot[1] + foot[4])
        else:
            k = 0 if contact[0] else 3
            sx, sy = foot[k], foot[k + 1]
        p_com = x["p_com_world_m"]
        com_error_x = ch * (p_com[0] - sx) + sh * (p_com[1] - sy)
        com_rate_x = ch * (v_com[0] - v_cmd[0]) + sh * (v_com[1] - v_cmd[1])
        ankle_stance = (g.ankle_kp_nm_per_rad * pitch_error + g.ankle_kd_nms_per_rad * pitch_rate)

        tau = self.torque
        u = result.u
        qd_all = robot.data.qvel
        for side in (0, 1):
            jac = robot.full_foot_jacobian(side)
            d0 = robot.leg_dof_start[side]
            j0 = 5 * side
            if contact[side]:
                wrench = u[4 * side: 4 * side + 4]
                fz = float(wrench[2])
                # tau = -J^T w on hip yaw, hip roll, hip pitch and knee (wbc's kernel of
                # foot_wrench_to_joint_torques: rows [v; omega_z] of the sole's Jacobian).
                tau[j0:j0 + 4] = _joint_torques(jac[:, d0:d0 + 4], wrench)
                # Centre of pressure ahead of the ankle (m) from the CoM's error and rate; the
                # ankle torque that puts it there is f_z times it.
                cop = g.cop_kp * com_error_x + g.cop_kd_s * com_rate_x
                ankle = ankle_stance + fz * cop
                edge = g.cop_edge_fraction * fz
                # NaN passes through (max(x, nan) would be x) for the finiteness check below.
                tau[j0 + 4] = ankle if ankle != ankle else min(edge * TOE_M,
                                                               max(-edge * HEEL_M, ankle))
                memory[tick.WAS_STANCE + side] = 1.0
                continue
            self._swing_torques(command, side, jac, d0, progress[side], pitch, ch, sh, v_cmd,
                                feet, qd_all)
        # np.minimum/maximum: np.clip costs several times more on a 10-vector.
        np.minimum(tau, robot.torque_limit, out=tau)
        np.maximum(tau, -robot.torque_limit, out=tau)
        if not math.isfinite(float(tau @ tau)):
            raise FloatingPointError(f"non-finite joint torque {tau.tolist()}")
        return tau

    def _swing_torques(self, command: Command, side: int, jac: NDArray[np.float64], d0: int,
                       progress: float, pitch: float, ch: float, sh: float,
                       v_cmd: tuple[float, float, float], feet: NDArray[np.float64],
                       qvel: NDArray[np.float64]) -> None:
        """Swing leg: sole on its path to the Raibert foothold, hip yaw held, foot level."""
        robot, g, tau = self.robot, self.gains, self.torque
        j0 = 5 * side
        if self.memory[tick.WAS_STANCE + side]:
            self._liftoff[side] = feet[side]
            self.memory[tick.WAS_STANCE + side] = 0.0
        rotation = robot.base_rotation()
        p_hip = robot.data.qpos[0:3] + rotation @ HIP_OFFSETS_BASE_M[side]
        ox = command.foothold_offset_m[0]
        oy = command.foothold_offset_m[1] * (1.0 if side else -1.0)
        offset = np.array([ch * ox - sh * oy, sh * ox + ch * oy, 0.0])
        stance_time = command.duty * command.period_s
        swing_time = max((1.0 - command.duty) * command.period_s, 1e-3)
        target = raibert_foothold(p_hip, robot.com_velocity(), np.array(v_cmd), stance_time,
                                  g.raibert_gain_s, offset)
        p_ref, v_ref = swing_trajectory(self._liftoff[side], target, progress,
                                        command.swing_height_m, swing_time)
        v_foot = jac[:3] @ qvel
        force = g.swing_kp_n_per_m * (p_ref - feet[side]) + g.swing_kd_ns_per_m * (v_ref - v_foot)
        force[2] += g.swing_gravity_n
        tau[j0 + 1:j0 + 4] = force @ jac[:3, d0 + 1:d0 + 4]
        q = robot.data.qpos
        qa = robot.joint_qpos[j0]
        tau[j0] = -g.hip_yaw_kp * q[qa] - g.hip_yaw_kd * qvel[d0]
        ankle_level = -(pitch + q[qa + 2] + q[qa + 3])
        tau[j0 + 4] = g.swing_ankle_kp * (ankle_level - q[qa + 4]) - g.swing_ankle_kd * qvel[d0 + 4]


def default_wbc_config(robot: BonnieModel) -> wbc.WBCConfig:
    """WBC configuration for this model: its mass, its standing composite inertia, and yaw gains
    and yaw-moment bounds tuned on it.

    Yaw: in single support the body turns about the stance hip, not about its CoM, so it is
    about 2.4 times heavier in yaw than the single rigid body says (0.17 against 0.07 kg m^2),
    and the swing leg kicks it at every step. Measured on stepping in place and on walking at
    0.3 m/s (scripted gait, 6 s each), the mean yaw-rate error fell from 0.85 to 0.74 rad/s and
    its peaks from 2.9 to 1.2-3.0 rad/s with ``K_wp,z = 50``, ``K_wd,z = 30`` (from 40 and 8)
    and ``|tau_z| <= 6 N m``, which the 0.15 m sole can resist at half the robot's weight
    (torsional and end friction, condim 4 in bonnie.xml).
    """
    import mujoco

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
