"""``LocomotionController``: the action layer a trained policy drives, on a robot or in the
simulator alike.

Each control tick it takes what the robot measures (:class:`~wbc.locomotion.State`) and the
policy step's :class:`~wbc.locomotion.Command`, and returns the ten joint torques
(:func:`wbc.locomotion.tick.control_tick`). With the ``native`` solver the whole tick is one
compiled call, and with ``daqp`` too where DAQP's C solver is bound
(:mod:`wbc.solvers.daqp_c`); any other WBC backend runs between the tick's two compiled halves
(:func:`~wbc.locomotion.tick.prepare` and :func:`~wbc.locomotion.tick.finish`), so the action
layer is the same code whatever the solver.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc import kernels
from wbc._checks import as_array, as_scalar, check_record_array
from wbc.config import WBCConfig
from wbc.controller import SingleRigidBodyWBC
from wbc.exceptions import InvalidInput
from wbc.locomotion import ground, tick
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
from wbc.locomotion.swing import MAX_SWING_CLEARANCE, MIN_SWING_CLEARANCE
from wbc.locomotion.wbc_config import default_wbc_config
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
               p_com_world_m: ArrayLike, v_com_world_mps: ArrayLike,
               foot_contact: ArrayLike = (0.0, 0.0)) -> State:
    """A checked :class:`State` of new float arrays (shapes and finiteness; see its fields;
    ``foot_contact`` defaults to "no foot sensors")."""
    n = len(JOINT_NAMES)
    return State(
        as_array("R_body_to_world", R_body_to_world, (3, 3)).copy(),
        as_array("gyro_body_radps", gyro_body_radps, (3,)).copy(),
        as_array("q_rad", q_rad, (n,)).copy(), as_array("qd_radps", qd_radps, (n,)).copy(),
        as_array("p_base_world_m", p_base_world_m, (3,)).copy(),
        as_array("v_base_world_mps", v_base_world_mps, (3,)).copy(),
        as_array("p_com_world_m", p_com_world_m, (3,)).copy(),
        as_array("v_com_world_mps", v_com_world_mps, (3,)).copy(),
        as_array("foot_contact", foot_contact, (2,)).copy())


class LocomotionController:
    """The action layer: gait, WBC reference, the seed's QP, stance and swing legs, limits.

    Parameters
    ----------
    robot
        The robot's dimensions and limits.
    wbc_config
        The WBC's configuration (mass, inertia, gains, bounds, solver); default
        :func:`wbc.locomotion.default_wbc_config` of ``robot``.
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
        self._robot = robot
        self._config = default_wbc_config(robot) if wbc_config is None else wbc_config
        self._gains = check_gains(LocomotionGains() if gains is None else gains)
        self.wbc = SingleRigidBodyWBC(self._config)
        self._robot_record = robot.record()
        self._wbc_constants = kernels.pack_config(self._config)
        self._memory: Memory = new_memory()
        self._outputs: Outputs = new_outputs()
        self._torque = np.zeros(len(JOINT_NAMES))
        # The QP's A, P and q for a backend outside the compiled code (tick.prepare_in).
        self._a, self._hessian, self._linear = np.empty((6, 8)), np.empty((8, 8)), np.empty(8)
        # The last command and state seen, checked once and kept while they are the same
        # object: the command as a plain tuple (tick.records says why), the state inside the
        # tick's context with the other records (tick.TickContext: one reference per call).
        self._last: tuple[Any, tuple, Any, Any] = (None, (), None, None)
        self._compiled = kernels.compiled_solver(self._config) is not None
        self.last_message = ""
        self.reset()

    # The records the compiled tick reads: fixed for the controller's lifetime (a changed gain
    # or configuration is a new controller), so no path can run on a stale copy.
    robot = property(lambda self: self._robot, doc="The robot's description.")
    config = property(lambda self: self._config, doc="The WBC's configuration.")
    gains = property(lambda self: self._gains, doc="Gains outside the QP.")
    robot_record = property(lambda self: self._robot_record, doc="The robot, as compiled.")
    wbc_constants = property(lambda self: self._wbc_constants, doc="The WBC, as compiled.")
    memory = property(lambda self: self._memory, doc="Memory across ticks (updated in place).")
    outputs = property(lambda self: self._outputs, doc="The last tick's outputs (in place).")
    torque = property(lambda self: self._torque,
                      doc="The last tick's joint torques (N m, JOINT_NAMES order; in place).")

    @property
    def native(self) -> bool:
        """Whether the WBC's solver is the project's own (``native``)."""
        return self._config.solver == NATIVE

    @property
    def compiled(self) -> bool:
        """Whether a tick is one compiled call: the ``native`` solver, or DAQP's C solver
        (:func:`wbc.kernels.compiled_solver`); False: the solver runs from Python between the
        tick's compiled halves."""
        return self._compiled

    def reset(self, heading_rad: float = 0.0, phase: float = 0.0,
              ground_height_m: float = 0.0) -> None:
        """Start again: heading (rad, world yaw), gait phase in [0, 1), both feet in stance on
        ground at ``ground_height_m`` (m, world z), no previous wrench."""
        m = self._memory
        m.heading_rad[0], m.phase[0] = as_scalar("heading_rad", heading_rad), \
            as_scalar("phase", phase) % 1.0
        m.ground_z_m[:] = as_scalar("ground_height_m", ground_height_m)
        m.was_stance[:] = 1.0
        m.liftoff_world_m[:] = 0.0
        m.u_prev[:] = 0.0
        o = self._outputs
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
    def ground_height_m(self) -> float:
        """Height of the ground under the robot (m, world z) as the feet have felt it."""
        return float(ground.mean_ground_height(self.memory.ground_z_m))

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

        ``state`` and ``command`` are checked (shapes, dtypes) the first time each object is
        seen; keep filling the same :class:`State` in place, as a robot loop does.

        Raises
        ------
        wbc.InvalidInput
            If the state is not finite, or the command or time step is invalid (zeros are in
            :attr:`torque`, the memory is untouched).
        FloatingPointError
            If a torque came out non-finite (zeros are in :attr:`torque`).
        """
        last_command, command_tuple, last_state, context = self._last
        if command is not last_command or state is not last_state:
            if command is not last_command:
                command_tuple = tuple(check_command_record(command))
            if state is not last_state:
                context = tick.new_tick_context(
                    self._robot_record, self._gains, self._wbc_constants, self._memory,
                    check_state_record(state), self._outputs, self.torque, self._a,
                    self._hessian, self._linear)
            self._last = (command, command_tuple, state, context)
        if self._compiled:
            code = tick.control_tick_in(context, command_tuple, dt_s)
        else:
            code = self._step_with_backend(context, state, command_tuple, dt_s)
        if code >= 0 or code not in _REFUSALS:  # solved, or a fallback wrench was sent
            return self.torque
        if code == kernels.INVALID_INPUT:
            self.torque[:] = 0.0
            raise InvalidInput("state: the measured state is not finite")
        if code == tick.INVALID_COMMAND:
            self.torque[:] = 0.0
            raise InvalidInput(f"command: not finite, or period <= 0, duty outside [0.5, 1] or "
                               f"dt_s <= 0 (dt_s {dt_s}, period {command.period_s}, duty "
                               f"{command.duty})")
        if code == tick.NON_FINITE_TORQUE:
            raise FloatingPointError("non-finite joint torque (zero sent)")
        return self.torque

    def _step_with_backend(self, context: Any, state: State, command: tuple,
                           dt_s: float) -> int:
        """:meth:`step` for a backend outside the compiled code: prepare, solve, finish."""
        self.torque[:] = 0.0
        code = tick.prepare_in(context, command, dt_s)
        o = self._outputs
        if code != 1:
            o.status[0] = code
            return code
        u, status, self.last_message = self.wbc.solve_assembled(
            self._hessian, self._linear, self.contact, state.p_com_world_m, o.p_foot_world_m)
        solved = 1 if status is WBCStatus.SOLVED else kernels.REJECTED
        return tick.finish_in(context, command, u, solved)


#: Return codes of a tick that sent zeros instead of the action layer's torques.
_REFUSALS = frozenset({kernels.INVALID_INPUT, tick.INVALID_COMMAND, tick.NON_FINITE_TORQUE})

_STATE_SHAPES = {"R_body_to_world": (3, 3), "gyro_body_radps": (3,),
                 "q_rad": (len(JOINT_NAMES),), "qd_radps": (len(JOINT_NAMES),),
                 "p_base_world_m": (3,), "v_base_world_mps": (3,), "p_com_world_m": (3,),
                 "v_com_world_mps": (3,), "foot_contact": (2,)}


def check_state_record(state: State) -> State:
    """``state`` if it is a :class:`State` of arrays the tick can read, else
    :class:`wbc.InvalidInput` naming the field (values are the tick's to check)."""
    if not isinstance(state, State):
        raise InvalidInput(f"state: expected a State, got {type(state).__name__}")
    for name, shape in _STATE_SHAPES.items():
        check_record_array(name, getattr(state, name), shape)
    return state


def check_command_record(command: Command) -> Command:
    """``command`` if it is a :class:`Command` of float fields and arrays of the right sizes,
    else :class:`wbc.InvalidInput` naming the field (ranges are :func:`make_command`'s)."""
    if not isinstance(command, Command):
        raise InvalidInput(f"command: expected a Command, got {type(command).__name__}")
    for name in Command._fields:
        value = getattr(command, name)
        if name in _VECTOR_SIZES:
            check_record_array(name, value, (_VECTOR_SIZES[name],))
        elif not isinstance(value, (float, np.floating)) or isinstance(value, np.float32):
            raise InvalidInput(f"{name}: expected a float, got {type(value).__name__}")
    return command


def check_gains(gains: LocomotionGains) -> LocomotionGains:
    """``gains`` with every field a finite float (non-negative, but for the optional ankle
    pitch terms), or :class:`wbc.InvalidInput` naming the field."""
    if not isinstance(gains, LocomotionGains):
        raise InvalidInput(f"gains: expected LocomotionGains, got {type(gains).__name__}")
    values = {}
    for name in LocomotionGains._fields:
        signed = name.startswith("ankle_k")
        values[name] = as_scalar(name, getattr(gains, name), minimum=None if signed else 0.0)
    for name in ("cop_edge_fraction", "swing_yaw_world"):
        if not 0.0 <= values[name] <= 1.0:
            raise InvalidInput(f"{name}: must be in [0, 1], got {values[name]}")
    clearance = values["swing_clearance"]
    if clearance > MAX_SWING_CLEARANCE or 0.0 < clearance < MIN_SWING_CLEARANCE:
        raise InvalidInput(f"swing_clearance: must be 0 or in [{MIN_SWING_CLEARANCE}, "
                           f"{MAX_SWING_CLEARANCE}], got {clearance}")
    return LocomotionGains(**values)
