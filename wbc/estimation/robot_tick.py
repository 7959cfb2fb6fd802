"""The whole robot-side tick in one compiled call: estimator, then the action layer.

``estimated_tick(estimator, controller, reading, contact, command, dt_s)`` is what a robot's
control loop runs between reading its sensors and writing its motors: the state estimator fuses
the IMU and the encoders (:class:`wbc.estimation.StateEstimator`), its estimate becomes the
action layer's :class:`wbc.locomotion.State`, and :class:`wbc.locomotion.LocomotionController`
turns it into joint torques, all inside one numba call (two Python calls would cost more
typing than the estimator's arithmetic). The records go in as one reference built once
(:data:`EstimatedTickContext`, :func:`wbc.jit.reference_record`): handed over as plain tuples,
their typing cost 12 us per tick, a third of the tick.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wbc.estimation.estimator import StateEstimator, check_reading
from wbc.estimation.kalman import IMU_FAILED, estimator_step, write_state
from wbc.estimation.records import Estimate, EstimatorConfig, EstimatorMemory, SensorReading
from wbc.exceptions import InvalidInput, SensorFailure
from wbc.jit import njit, reference_record
from wbc.kernels import INVALID_INPUT
from wbc.locomotion import tick
from wbc.locomotion.controller import LocomotionController, check_command_record
from wbc.locomotion.records import Command, State

#: The estimator's records (``config``, ``memory``, ``estimate``) and the action layer's
#: :data:`wbc.locomotion.tick.TickContext` (``tick``, its state the one the estimate fills),
#: as one reference.
EstimatedTickContext = reference_record(
    "EstimatedTickContext", ("config", "memory", "estimate", "tick"), __name__,
    "The estimator's and the action layer's records, as one reference "
    "(robot_tick.EstimatedTickContext).")


@njit
def _new_context(config: tuple, memory: tuple, estimate: tuple,
                 tick_context: tick.TickContext) -> EstimatedTickContext:
    """An :data:`EstimatedTickContext` (the estimator's records as plain tuples)."""
    return EstimatedTickContext(EstimatorConfig(*config), EstimatorMemory(*memory),
                                Estimate(*estimate), tick_context)


@njit
def _estimate_then_control(context: EstimatedTickContext, reading: tuple, command: tuple,
                           contact: NDArray[np.float64], dt_s: float) -> int:
    """Estimator step, ``write_state`` and the control tick (torques into the tick context's
    ``torque``); the reading and the command as plain tuples
    (:func:`wbc.locomotion.tick.records`). Returns the tick's code, or ``IMU_FAILED``."""
    c, t = context, context.tick
    sample = SensorReading(*reading)
    t.torque[:] = 0.0
    code = estimator_step(c.config, t.robot, c.memory, sample, contact, dt_s, c.estimate)
    if code != 1:
        return code
    write_state(c.memory, sample, c.estimate, t.state)
    return tick.control_tick(t.robot, t.gains, t.wbc, Command(*command), t.memory, t.state,
                             dt_s, t.outputs, t.torque)


class EstimatedController:
    """A :class:`StateEstimator` and a :class:`LocomotionController` run as one tick.

    Parameters
    ----------
    estimator, controller
        Built for the same robot. The state the controller reads is this object's
        :attr:`state`, filled from the estimate at every tick.
    """

    def __init__(self, estimator: StateEstimator, controller: LocomotionController) -> None:
        if not (isinstance(estimator, StateEstimator)
                and isinstance(controller, LocomotionController)):
            raise InvalidInput("estimator, controller: expected a StateEstimator and a "
                               "LocomotionController")
        if not controller.compiled:
            raise InvalidInput("controller: the one-call tick needs a compiled solver (native, "
                               "or daqp without solver_options where its C binding loads)")
        self.estimator, self.controller = estimator, controller
        #: The action layer's input, written from the estimate each tick.
        self.state = State(np.eye(3), np.zeros(3), np.zeros(10), np.zeros(10), np.zeros(3),
                           np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2))
        e = estimator
        if e.robot is not controller.robot:
            raise InvalidInput("estimator, controller: built for different robot descriptions")
        c = controller
        self._context = _new_context(
            tuple(e.config), tuple(e.memory), tuple(e.estimate),
            tick.new_tick_context(c.robot_record, c.gains, c.wbc_constants, c.memory,
                                  self.state, c.outputs, c.torque, np.empty((6, 8)),
                                  np.empty((8, 8)), np.empty(8)))
        # The contact flags the estimator fuses are the state's: the action layer detects
        # touch-downs and the ground's height from the same sensors.
        self._contact = self.state.foot_contact
        self._last: tuple = (None, (), None, ())

    def step(self, reading: SensorReading, contact: tuple[bool, bool],
             command: object, dt_s: float) -> NDArray[np.float64]:
        """Joint torques (N m) from one sensor sample; ``contact`` is the feet's contact
        (sensors or schedule), ``command`` the policy step's :class:`wbc.locomotion.Command`.

        Raises
        ------
        wbc.SensorFailure
            If the IMU has been bad too long (zeros are in the torque).
        wbc.InvalidInput, FloatingPointError
            As :meth:`LocomotionController.step`.
        """
        last_reading, reading_tuple, last_command, command_tuple = self._last
        if reading is not last_reading or command is not last_command:
            if reading is not last_reading:
                reading_tuple = tuple(check_reading(reading))
            if command is not last_command:
                command_tuple = tuple(check_command_record(command))  # type: ignore[arg-type]
            self._last = (reading, reading_tuple, command, command_tuple)
        self._contact[0] = 1.0 if contact[0] else 0.0
        self._contact[1] = 1.0 if contact[1] else 0.0
        torque = self.controller.torque
        code = _estimate_then_control(self._context, reading_tuple, command_tuple,
                                      self._contact, dt_s)
        if code == IMU_FAILED:
            raise SensorFailure("IMU bad for too many samples in a row (non-finite, dropped or "
                                "frozen)")
        if code == tick.INVALID_COMMAND or code == INVALID_INPUT:
            raise InvalidInput("state or command refused by the action layer (zeros sent)")
        if code == tick.NON_FINITE_TORQUE:
            raise FloatingPointError("non-finite joint torque (zero sent)")
        return torque
