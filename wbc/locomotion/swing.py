"""A swing leg: where the foot lands (Raibert's heuristic), the path it takes, and the torques.

The sole follows a path from its lift-off point to a Raibert foothold under task-space PD
(``tau = J_v^T F`` on hip roll, hip pitch and knee); the ankle keeps the foot level. Hip yaw
holds the foot's yaw: relative to the trunk (v1, v2: the joint at zero) or, with
``LocomotionGains.swing_yaw_world`` 1, at the commanded heading in the world
(:func:`swing_hip_yaw_target`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.locomotion.records import Command, LocomotionGains, State

#: Shortest swing duration used in the path's time scaling (s): guards ``1 - duty -> 0``.
MIN_SWING_S = 1e-3
#: Largest hip-yaw angle (rad) the world-heading swing target asks for: inside the joint's
#: +-0.6 rad range (bonnie.xml) with room for the PD's overshoot.
SWING_YAW_LIMIT_RAD = 0.4
#: Largest ``LocomotionGains.swing_clearance``: the horizontal motion keeps at least a fifth of
#: the swing (its peak speed 7.5 times the mean step speed there, against 1.5 without).
MAX_SWING_CLEARANCE = 0.4
#: Smallest non-zero ``LocomotionGains.swing_clearance``: the rise and the descent take at least
#: a twentieth of the swing each (their peak vertical speed ``1.5 h / (c T)``: at 0.05, 0.06 m
#: and a 0.2 s swing, 9 m/s, already beyond what the swing PD tracks; a smaller c asks more).
MIN_SWING_CLEARANCE = 0.05


@njit
def swing_hip_yaw_target(gains: LocomotionGains, command: Command, heading_rad: float,
                         R_body_to_world: NDArray[np.float64],
                         omega_world: NDArray[np.float64]) -> tuple[float, float]:
    """Target angle (rad) and rate (rad/s) of a swing leg's hip-yaw joint.

    The foot's world yaw is the trunk's plus the hip-yaw angle (to first order in the trunk's
    roll and pitch). ``gains.swing_yaw_world`` blends between two targets: 0 holds the joint at
    zero (the foot turns with the trunk; v1, v2), 1 holds the foot at the commanded heading
    (the walking direction, the yaw-rate command integrated): ``q* = wrap(heading -
    yaw_trunk)``, clipped to +-:data:`SWING_YAW_LIMIT_RAD`, and ``qd* = wz_command - omega_z``
    (0 while clipped, where the target does not move). The trunk's yaw offset
    (``command.yaw_offset_rad``, a policy action) is left out, so that a change of it never
    steps the target under a swinging leg.

    Why the world target: in single support the trunk yaws about the stance hip by +-0.2 rad
    (the sole's torsional friction, about 3 N m, cannot stop it), and the stance hip-yaw joint
    follows. Held at zero relative to the trunk, that leg snapped back at lift-off with up to
    9 N m, whose reaction kicked the trunk the other way: a yaw limit cycle. A foot held at the
    heading leaves the ground at about the angle it stood at, and lands facing the way the
    robot walks. Measured with the scripted gait under the v3 environment's mass and motor
    randomization (16 seeds each, stepping in place, 0.3 m/s forward, 0.2 m/s lateral,
    0.6 rad/s yaw): 16 and 20 falls of 64 on two seed sets against 35 and 34 at 0; the trunk's
    mean yaw-rate error grew from about 0.6 to 0.7 rad/s (README, "the swing foot holds the
    heading").
    """
    w = gains.swing_yaw_world
    if w == 0.0:  # v1, v2: the joint at zero; no trigonometry on their hot path
        return 0.0, 0.0
    error = heading_rad - math.atan2(R_body_to_world[1, 0], R_body_to_world[0, 0])
    error = math.atan2(math.sin(error), math.cos(error))
    if error > SWING_YAW_LIMIT_RAD:
        return w * SWING_YAW_LIMIT_RAD, 0.0
    if error < -SWING_YAW_LIMIT_RAD:
        return -w * SWING_YAW_LIMIT_RAD, 0.0
    return w * error, w * (command.velocity_command[2] - omega_world[2])


@njit
def raibert_foothold(p_hip_world_m: NDArray[np.float64], v_com_world_mps: NDArray[np.float64],
                     v_command_world: NDArray[np.float64], stance_time_s: float, gain_s: float,
                     offset_world_m: NDArray[np.float64], ground_z_m: float,
                     out: NDArray[np.float64]) -> None:
    """Touch-down point (m, world) for a swing foot, at the ground height ``ground_z_m``.

    ``p = p_hip + v T_stance / 2 + k (v - v_cmd) + offset`` in the horizontal plane: the neutral
    point half a stance ahead, plus a step into the direction of a velocity error (Raibert,
    *Legged Robots That Balance*, 1986). ``gain_s`` is ``k`` (s).
    """
    for i in range(2):
        out[i] = (p_hip_world_m[i] + 0.5 * stance_time_s * v_com_world_mps[i]
                  + gain_s * (v_com_world_mps[i] - v_command_world[i]) + offset_world_m[i])
    out[2] = ground_z_m


@njit
def swing_path(p_liftoff_world_m: NDArray[np.float64], p_touchdown_world_m: NDArray[np.float64],
               progress: float, height_m: float, duration_s: float, clearance: float,
               position: NDArray[np.float64], velocity: NDArray[np.float64]) -> None:
    """Position (m) and velocity (m/s) of the foot along its swing, world frame.

    ``x`` is the swing's progress in [0, 1] and ``c = clearance`` in
    [0, :data:`MAX_SWING_CLEARANCE`]. The foot moves along the straight line from lift-off to
    touch-down by a smoothstep ``s(u) = 3 u^2 - 2 u^3`` of ``u = (x - c) / (1 - 2 c)`` (clipped
    to [0, 1]; zero velocity at both ends), and rises above that line by ``height b(x)``:

    - ``c = 0`` (v1-v4): ``b = sin(pi x)``; the foot is below half its height over the first and
      last sixth of the swing, when it has already moved 7 % of the way (and has 7 % left);
    - ``c > 0``: ``b`` is a smoothstep from 0 to 1 over ``x`` in [0, c], 1 in between, and a
      smoothstep back to 0 over [1 - c, 1]: the foot lifts straight up, crosses at full height
      and comes straight down, so that a riser anywhere between its two ends is cleared by the
      whole swing height (blind stepping up: README, "the steps falls").
    """
    x = min(max(progress, 0.0), 1.0)
    scale = 1.0 - 2.0 * clearance
    u = min(max((x - clearance) / scale, 0.0), 1.0)
    s = u * u * (3.0 - 2.0 * u)
    ds = 6.0 * u * (1.0 - u) / (scale * duration_s)
    for i in range(3):
        delta = p_touchdown_world_m[i] - p_liftoff_world_m[i]
        position[i] = p_liftoff_world_m[i] + s * delta
        velocity[i] = ds * delta
    if clearance == 0.0:
        position[2] += height_m * math.sin(math.pi * x)
        velocity[2] += height_m * math.pi * math.cos(math.pi * x) / duration_s
        return
    ramp = min(x, 1.0 - x) / clearance  # the rise (or, mirrored, the descent) in [0, 1]
    if ramp >= 1.0:
        position[2] += height_m
        return
    sign = 1.0 if x < 0.5 else -1.0
    position[2] += height_m * ramp * ramp * (3.0 - 2.0 * ramp)
    velocity[2] += sign * height_m * 6.0 * ramp * (1.0 - ramp) / (clearance * duration_s)


@njit
def foot_velocity(side: int, state: State, omega_world: NDArray[np.float64],
                  p_foot_world_m: NDArray[np.float64], jacobian_world: NDArray[np.float64],
                  out: NDArray[np.float64]) -> None:
    """World velocity (m/s) of sole point ``side``: the base's, plus ``omega x (p_foot -
    p_base)``, plus the leg's ``J_v qd`` (``jacobian_world`` its (6, 5) world Jacobian)."""
    p_base = state.p_base_world_m
    rx = p_foot_world_m[0] - p_base[0]
    ry = p_foot_world_m[1] - p_base[1]
    rz = p_foot_world_m[2] - p_base[2]
    out[0] = state.v_base_world_mps[0] + (omega_world[1] * rz - omega_world[2] * ry)
    out[1] = state.v_base_world_mps[1] + (omega_world[2] * rx - omega_world[0] * rz)
    out[2] = state.v_base_world_mps[2] + (omega_world[0] * ry - omega_world[1] * rx)
    qd = state.qd_radps
    for i in range(3):
        for j in range(5):
            out[i] += jacobian_world[i, j] * qd[5 * side + j]


@njit
def swing_torques(side: int, gains: LocomotionGains, command: Command, state: State,
                  heading_rad: float, progress: float, pitch_rad: float,
                  p_hip_offset_base_m: NDArray[np.float64], p_liftoff_world_m: NDArray[np.float64],
                  p_foot_world_m: NDArray[np.float64], jacobian_world: NDArray[np.float64],
                  omega_world: NDArray[np.float64], v_command_world: NDArray[np.float64],
                  ground_z_m: float, torque: NDArray[np.float64]) -> None:
    """Torques of swing leg ``side`` (0 right, 1 left) into ``torque[5 side : 5 side + 5]``.

    The foot lands at the height ``ground_z_m`` (m, world): the ground it expects.

    ``pitch_rad`` is the trunk's pitch in the heading frame; the ankle holds the foot level by
    cancelling it with hip pitch and knee. Hip yaw: a PD to :func:`swing_hip_yaw_target`. The
    sole's velocity is the base's plus ``omega x (p_foot - p_base)`` plus the leg's ``J qd``.
    """
    ch, sh = math.cos(heading_rad), math.sin(heading_rad)
    R, p_base = state.R_body_to_world, state.p_base_world_m
    j0 = 5 * side
    p_hip = np.empty(3)
    for i in range(3):
        p_hip[i] = p_base[i] + (R[i, 0] * p_hip_offset_base_m[0] + R[i, 1] * p_hip_offset_base_m[1]
                                + R[i, 2] * p_hip_offset_base_m[2])
    ox = command.foothold_offset_m[0]
    oy = command.foothold_offset_m[1] * (1.0 if side else -1.0)
    offset = np.array([ch * ox - sh * oy, sh * ox + ch * oy])
    stance_time = command.duty * command.period_s
    swing_time = max((1.0 - command.duty) * command.period_s, MIN_SWING_S)
    target = np.empty(3)
    raibert_foothold(p_hip, state.v_com_world_mps, v_command_world, stance_time,
                     gains.raibert_gain_s, offset, ground_z_m, target)
    p_ref, v_ref = np.empty(3), np.empty(3)
    swing_path(p_liftoff_world_m, target, progress, command.swing_height_m, swing_time,
               gains.swing_clearance, p_ref, v_ref)
    v_foot = np.empty(3)
    foot_velocity(side, state, omega_world, p_foot_world_m, jacobian_world, v_foot)
    force = np.empty(3)
    for i in range(3):
        force[i] = (gains.swing_kp_n_per_m * (p_ref[i] - p_foot_world_m[i])
                    + gains.swing_kd_ns_per_m * (v_ref[i] - v_foot[i]))
    force[2] += gains.swing_gravity_n
    for j in range(1, 4):
        torque[j0 + j] = (force[0] * jacobian_world[0, j] + force[1] * jacobian_world[1, j]
                          + force[2] * jacobian_world[2, j])
    q, qd = state.q_rad, state.qd_radps
    q_yaw, qd_yaw = swing_hip_yaw_target(gains, command, heading_rad, R, omega_world)
    torque[j0] = -gains.hip_yaw_kp * (q[j0] - q_yaw) - gains.hip_yaw_kd * (qd[j0] - qd_yaw)
    ankle_level = -(pitch_rad + q[j0 + 2] + q[j0 + 3])
    torque[j0 + 4] = gains.swing_ankle_kp * (ankle_level - q[j0 + 4]) \
        - gains.swing_ankle_kd * qd[j0 + 4]
