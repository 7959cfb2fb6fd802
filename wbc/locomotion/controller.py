"""``LocomotionController``: the action layer a trained policy drives, on a robot or in the
simulator alike.

Each control tick it takes what the robot measures (:class:`~wbc.locomotion.State`) and the
policy step's :class:`~wbc.locomotion.Command`, and returns the ten joint torques
(:func:`wbc.locomotion.tick.control_tick`). With the ``native`` solver the whole tick is one
compiled call; any other WBC backend runs between the tick's two compiled halves
(:func:`~wbc.locomotion.tick.prepare` and :func:`~wbc.locomotion.tick.finish`), so the action
layer is the same code whatever the solver.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc import kernels
from wbc._checks import as_array, as_scalar
from wbc.config import WBCConfig
from wbc.controller import SingleRigidBodyWBC
from wbc.exceptions import InvalidInput
from wbc.locomotion import tick
from wbc.locomotion.records import (
    Command,
    LocomotionGains,
    Memory,
    Outputs,
    State,
    new_memory,
    new_outputs,
)
from wbc.locomotion.robot import JOINT_NAMES, RobotDescription
from wbc.result import WBCStatus
from wbc.solvers import NATIVE

#: Physical ranges a :class:`Command` is held to (the ends included).
COMMAND_LIMITS: dict[str, tuple[float, float]] = {
    "a_com_feedforward_mps2": (-20.0, 20.0),
    "roll_rad": (-0.5, 0.5),
    "pitch_rad": (-0.5, 0.5),
    "yaw_offset_rad": (-math.pi, math.pi),
    "period_s": (0.1, 2.0),
    "duty": (0.5, 1.0),
    "foothold_offset_m": (-0.3, 0.3),
    "swing_height_m": (0.0, 0.2),
    "velocity_command": (-5.0, 5.0),
}
_VECTOR_SIZES = {"a_com_feedforward_mps2": 3, "foothold_offset_m": 2, "velocity_command": 3}


def make_command(**fields: Any) -> Command:
    """A checked :class:`Command`: each field converted to floats and held to
    :data:`COMMAND_LIMITS`; unknown or missing fields raise :class:`wbc.InvalidInput`."""
    unknown = set(fields) - set(Command._fields)
    missing = set(Command._fields) - set(fields)
    if unknown or missing:
        raise InvalidInput(f"command: unknown fields {sorted(unknown)}, missing {sorted(missing)}")
    values: dict[str, Any] = {}
    for name in Command._fields:
        low, high = COMMAND_LIMITS[name]
        if name in _VECTOR_SIZES:
            value: Any = as_array(name, fields[name], (_VECTOR_SIZES[name],)).copy()
            inside = bool(((value >= low) & (value <= high)).all())
        else:
            value = as_scalar(name, fields[name])
            inside = low <= value <= high
        if not inside:
            raise InvalidInput(f"{name}: {np.round(value, 6).tolist()} is outside "
                               f"[{low}, {high}]")
        values[name] = value
    return Command(**values)


def make_state(*, R_body_to_world: ArrayLike, gyro_body_radps: ArrayLike, q_rad: ArrayLike,
               qd_radps: ArrayLike, p_base_world_m: ArrayLike, v_base_world_mps: ArrayLike,
               p_com_world_m: ArrayLike, v_com_world_mps: ArrayLike) -> State:
    """A checked :class:`State` of new float arrays (shapes and finiteness; see its fields)."""
    n = len(JOINT_NAMES)
    return State(
        as_array("R_body_to_world", R_body_to_world, (3, 3)).copy(),
        as_array("gyro_body_radps", gyro_body_radps, (3,)).copy(),
        as_array("q_rad", q_rad, (n,)).copy(), as_array("qd_radps", qd_radps, (n,)).copy(),
        as_array("p_base_world_m", p_base_world_m, (3,)).copy(),
        as_array("v_base_world_mps", v_base_world_mps, (3,)).copy(),
        as_array("p_com_world_m", p_com_world_m, (3,)).copy(),
        as_array("v_com_world_mps", v_com_world_mps, (3,)).copy())


class LocomotionController:
    """The action layer: gait, WBC reference, the seed's QP, stance and swing legs, limits.

    Parameters
    ----------
    robot
        The robot's dimensions and limits.
    wbc_config
        The WBC's configuration (mass, inertia, gains, bounds, solver).
    gains
        Gains outside the QP.

    Notes
    -----
    Safety: :meth:`step` raises :class:`wbc.InvalidInput` for a non-finite state and
    ``FloatingPointError`` for a non-finite torque; in both cases :attr:`torque` holds zeros,
    never NaN. A failed QP sends the static-support wrench and counts as a fallback
    (:attr:`last_solved` is False), as :class:`wbc.SingleRigidBodyWBC` does.
    """

    def __init__(self, robot: RobotDescription, wbc_config: WBCConfig | None = None,
                 gains: LocomotionGains | None = None) -> None:
        if not isinstance(robot, RobotDescription):
            raise InvalidInput(f"robot: expected a RobotDescription, got {type(robot).__name__}")
        self.robot = robot
        self.config = WBCConfig() if wbc_config is None else wbc_config
        self.gains = check_gains(LocomotionGains() if gains is None else gains)
        self.wbc = SingleRigidBodyWBC(self.config)
        #: Whether a tick is one compiled call (the ``native`` solver).
        self.native = self.config.solver == NATIVE
        self.robot_record = robot.record()
        self.wbc_constants = kernels.pack_config(self.config)
        self.memory: Memory = new_memory()
        self.outputs: Outputs = new_outputs()
        #: The last tick's joint torques (N m, :data:`JOINT_NAMES` order).
        self.torque = np.zeros(len(JOINT_NAMES))
        self._a, self._hessian, self._linear = np.empty((6, 8)), np.empty((8, 8)), np.empty(8)
        # The records as plain tuples for tick.control_tick_from_tuples (see there why), and
        # the last command and state seen, whose tuples are kept while they are the same object.
        self._flat = (tuple(self.robot_record), tuple(self.gains), tuple(self.wbc_constants),
                      tuple(self.memory), tuple(self.outputs))
        self._last: tuple[Any, tuple, Any, tuple] = (None, (), None, ())
        self.last_message = ""
        self.reset()

    def reset(self, heading_rad: float = 0.0, phase: float = 0.0) -> None:
        """Start again: heading (rad, world yaw), gait phase in [0, 1), both feet in stance,
        no previous wrench."""
        m = self.memory
        m.heading_rad[0], m.phase[0] = as_scalar("heading_rad", heading_rad), \
            as_scalar("phase", phase) % 1.0
        m.was_stance[:] = 1.0
        m.liftoff_world_m[:] = 0.0
        m.u_prev[:] = 0.0
        o = self.outputs
        o.contact[:] = 1.0
        o.progress[:] = 0.0
        o.status[0] = 1.0
        o.residual_n[0] = 0.0
        o.u[:] = 0.0
        self.wbc.reset()
        self.torque[:] = 0.0
        self.last_message = ""

    @property
    def heading_rad(self) -> float:
        """Commanded heading (rad, world yaw), integrated from the yaw-rate command."""
        return float(self.memory.heading_rad[0])

    @property
    def phase(self) -> float:
        """Gait phase of the right leg, [0, 1)."""
        return float(self.memory.phase[0])

    @property
    def contact(self) -> tuple[bool, bool]:
        """The last tick's contact schedule ``(right_in_stance, left_in_stance)``."""
        return bool(self.outputs.contact[0]), bool(self.outputs.contact[1])

    @property
    def last_solved(self) -> bool:
        """Whether the last tick's QP was solved (False: the fallback wrench was sent)."""
        return self.outputs.status[0] == 1.0

    @property
    def last_residual_n(self) -> float:
        """``|A u - b_d|`` (N) of the last tick."""
        return float(self.outputs.residual_n[0])

    @property
    def last_u(self) -> NDArray[np.float64]:
        """A copy of the last tick's wrenches ``u`` (8,), N and N m."""
        return self.outputs.u.copy()

    def step(self, state: State, command: Command, dt_s: float) -> NDArray[np.float64]:
        """Joint torques (N m) for one control tick of ``dt_s`` seconds (:attr:`torque`).

        Raises
        ------
        wbc.InvalidInput
            If the state is not finite (zeros are in :attr:`torque`).
        FloatingPointError
            If a torque came out non-finite (zeros are in :attr:`torque`).
        """
        if self.native:
            last_command, command_tuple, last_state, state_tuple = self._last
            if command is not last_command or state is not last_state:
                command_tuple = tuple(command) if command is not last_command else command_tuple
                state_tuple = tuple(state) if state is not last_state else state_tuple
                self._last = (command, command_tuple, state, state_tuple)
            robot, gains, wbc, memory, outputs = self._flat
            code = tick.control_tick_from_tuples(robot, gains, wbc, command_tuple, memory,
                                                 state_tuple, dt_s, outputs, self.torque)
        else:
            code = self._step_with_backend(state, command, dt_s)
        if code == kernels.INVALID_INPUT:
            self.torque[:] = 0.0
            raise InvalidInput("state: the measured state is not finite")
        if code == tick.NON_FINITE_TORQUE:
            raise FloatingPointError("non-finite joint torque (zero sent)")
        return self.torque

    def _step_with_backend(self, state: State, command: Command, dt_s: float) -> int:
        """:meth:`step` for a backend outside the compiled code: prepare, solve, finish."""
        o = self.outputs
        code = tick.prepare(self.robot_record, self.gains, self.wbc_constants, command, self.memory,
                            state, dt_s, o, self._a, self._hessian, self._linear)
        if code != 1:
            o.status[0] = code
            return code
        u, status, self.last_message = self.wbc.solve_assembled(
            self._hessian, self._linear, self.contact, state.p_com_world_m, o.p_foot_world_m)
        o.u[:] = u
        np.dot(self._a, u, out=o.residual)
        np.subtract(o.residual, o.b_d, out=o.residual)
        self.torque[:] = 0.0
        solved = 1 if status is WBCStatus.SOLVED else kernels.REJECTED
        return tick.finish(self.robot_record, self.gains, command, self.memory, state, o,
                           solved, self.torque)


def check_gains(gains: LocomotionGains) -> LocomotionGains:
    """``gains`` with every field a finite float (non-negative, but for the optional ankle
    pitch terms), or :class:`wbc.InvalidInput` naming the field."""
    if not isinstance(gains, LocomotionGains):
        raise InvalidInput(f"gains: expected LocomotionGains, got {type(gains).__name__}")
    values = {}
    for name in LocomotionGains._fields:
        signed = name.startswith("ankle_k")
        values[name] = as_scalar(name, getattr(gains, name), minimum=None if signed else 0.0)
    if not 0.0 <= values["cop_edge_fraction"] <= 1.0:
        raise InvalidInput(f"cop_edge_fraction: must be in [0, 1], got "
                           f"{values['cop_edge_fraction']}")
    return LocomotionGains(**values)
