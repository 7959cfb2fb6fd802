"""The reward: one small function per term, its weight beside it, all in this file.

After each policy step :func:`inputs` gathers what the terms need into a :class:`RewardInputs`
(the simulation's side measured by the compiled :func:`measure`, which the environment calls
through :func:`bonnie_env.readout.measure_in`); each term is then a plain
function of it, and :data:`TERMS` maps its name to its default weight and function. The
environment multiplies each raw term by its weight (override with the ``reward_weights``
keyword), reports every weighted term in ``info`` as ``reward_<name>``, and returns their sum.
Adding a term is one function and one line of :data:`TERMS`, in this file (and a field of
:class:`RewardInputs`, filled in :func:`inputs`, if it needs a new quantity).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wbc.jit import njit
from wbc.locomotion.records import RobotRecord, State
from wbc.locomotion.swing import foot_velocity
from wbc.locomotion.tick import legs_in_world, omega_world

#: Widths of the tracking kernels: speed error (m/s) and yaw-rate error (rad/s) at which the
#: reward has fallen to 1/e.
LIN_VEL_SIGMA_MPS = 0.25
ANG_VEL_SIGMA_RADPS = 0.5
#: A foot whose touch sensor reads more than this (N) is on the ground.
CONTACT_THRESHOLD_N = 5.0


class RewardInputs(NamedTuple):
    """What the terms are computed from, after a policy step.

    Attributes
    ----------
    command
        (3,) the velocity command the step ran with: vx, vy (m/s, heading frame), wz (rad/s).
    velocity_heading
        (3,) the CoM's forward and lateral speed (m/s, heading frame) and the yaw rate (rad/s).
    gravity_body
        (3,) unit gravity direction in the base frame.
    com_height_m, height_target_m
        CoM height and its target (m).
    power_w
        Mechanical power of the joints over the step, ``sum |tau qdot|`` averaged (W).
    action_rate
        ``|a - a_prev|^2`` of the normalised action.
    foot_slip_sq_mps2
        Squared horizontal speed of the feet on the ground ((m/s)^2).
    wbc_residual
        ``|A u - b_d|`` over the step's ticks, relative to the robot's weight.
    fall
        1.0 if the step ended in a fall.
    """

    command: Sequence[float]
    velocity_heading: Sequence[float]
    gravity_body: Sequence[float]
    com_height_m: float
    height_target_m: float
    power_w: float
    action_rate: float
    foot_slip_sq_mps2: float
    wbc_residual: float
    fall: float


def tracking_lin_vel(x: RewardInputs) -> float:
    """``exp(-|v_cmd - v|^2 / sigma^2)`` on the heading-frame horizontal velocity, in (0, 1]."""
    ex = x.command[0] - x.velocity_heading[0]
    ey = x.command[1] - x.velocity_heading[1]
    return math.exp(-(ex * ex + ey * ey) / LIN_VEL_SIGMA_MPS ** 2)


def tracking_ang_vel(x: RewardInputs) -> float:
    """``exp(-(w_cmd - w)^2 / sigma^2)`` on the yaw rate, in (0, 1]."""
    return math.exp(-((x.command[2] - x.velocity_heading[2]) ** 2) / ANG_VEL_SIGMA_RADPS ** 2)


def alive(x: RewardInputs) -> float:
    """1 for every step survived."""
    del x
    return 1.0


def upright(x: RewardInputs) -> float:
    """``|g_xy|^2`` of the unit gravity direction in the base frame: 0 when level."""
    return float(x.gravity_body[0] ** 2 + x.gravity_body[1] ** 2)


def height(x: RewardInputs) -> float:
    """Squared CoM height error (m^2)."""
    return (x.com_height_m - x.height_target_m) ** 2


def energy(x: RewardInputs) -> float:
    """Mechanical power drawn (W)."""
    return x.power_w


def action_rate(x: RewardInputs) -> float:
    """``|a - a_prev|^2`` of the normalised action."""
    return x.action_rate


def foot_slip(x: RewardInputs) -> float:
    """Squared horizontal speed of the feet that touch the ground ((m/s)^2)."""
    return x.foot_slip_sq_mps2


def wbc_residual(x: RewardInputs) -> float:
    """How far the QP fell short of the desired motion, relative to the weight."""
    return x.wbc_residual


def fall(x: RewardInputs) -> float:
    """1 on the step that falls."""
    return x.fall


class Term(NamedTuple):
    """A reward term: its default weight (the sign makes it a reward or a penalty) and its
    function."""

    weight: float
    function: Callable[[RewardInputs], float]


#: The reward's terms, by name.
TERMS: dict[str, Term] = {
    "tracking_lin_vel": Term(1.0, tracking_lin_vel),
    "tracking_ang_vel": Term(0.5, tracking_ang_vel),
    "alive": Term(0.5, alive),
    "upright": Term(-1.0, upright),
    "height": Term(-10.0, height),
    "energy": Term(-2e-4, energy),
    "action_rate": Term(-0.02, action_rate),
    "foot_slip": Term(-0.2, foot_slip),
    "wbc_residual": Term(-0.2, wbc_residual),
    "fall": Term(-10.0, fall),
}
#: Default weights, by name.
DEFAULT_WEIGHTS: dict[str, float] = {name: term.weight for name, term in TERMS.items()}


def inputs(step_command: NDArray[np.float64], velocity_heading: NDArray[np.float64],
           gravity_body: NDArray[np.float64], foot_slip_sq_mps2: float, com_height_m: float,
           height_target_m: float, power_w: float, action: NDArray[np.float64],
           previous_action: NDArray[np.float64], wbc_residual: float,
           fell: bool) -> RewardInputs:
    """What the terms are computed from, after a policy step (see :class:`RewardInputs`): the
    simulation's side as :func:`measure` measured it, and the step's own quantities."""
    delta = action - previous_action
    # The terms index these: Python floats cost a tenth of numpy scalars per operation.
    return RewardInputs(step_command.tolist(), velocity_heading.tolist(), gravity_body.tolist(),
                        com_height_m, height_target_m, power_w, float(delta @ delta),
                        foot_slip_sq_mps2, wbc_residual, float(fell))


def weighted_terms(x: RewardInputs, weights: dict[str, float]) -> dict[str, float]:
    """Each term named in ``weights`` times its weight, in the order of :data:`TERMS` (an
    environment without a WBC has no ``wbc_residual``)."""
    return {name: weights[name] * term.function(x) for name, term in TERMS.items()
            if name in weights}


@njit
def measure(robot: RobotRecord, state: State, heading_rad: float,
            foot_contact: NDArray[np.float64],
            p_foot_world_m: NDArray[np.float64], jacobian_world: NDArray[np.float64],
            velocity_heading: NDArray[np.float64], gravity_body: NDArray[np.float64]) -> float:
    """The simulation's side of :class:`RewardInputs`, at the simulator's true ``state``: the
    heading-frame CoM velocity and yaw rate into ``velocity_heading``, gravity in the base
    frame into ``gravity_body``; returns the squared horizontal speed of the feet on the ground
    (``foot_contact``). The legs' kinematics at ``state`` go to ``p_foot_world_m`` and
    ``jacobian_world`` (:func:`wbc.locomotion.tick.legs_in_world`). Called from Python through
    :func:`bonnie_env.readout.measure_in`."""
    legs_in_world(robot, state, p_foot_world_m, jacobian_world)
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    R, v = state.R_body_to_world, state.v_com_world_mps
    omega = np.empty(3)
    omega_world(state, omega)
    velocity_heading[0] = c * v[0] + s * v[1]
    velocity_heading[1] = -s * v[0] + c * v[1]
    velocity_heading[2] = omega[2]
    for i in range(3):
        gravity_body[i] = -R[2, i]
    slip = 0.0
    v_foot = np.empty(3)
    for side in range(2):
        if foot_contact[side] != 0.0:
            foot_velocity(side, state, omega, p_foot_world_m[side], jacobian_world[side], v_foot)
            slip += v_foot[0] * v_foot[0] + v_foot[1] * v_foot[1]
    return slip
