"""What an environment reads off the simulation after a policy step, compiled, from one reference.

After each step the environment builds the policy's observation
(:func:`wbc.locomotion.observation.observe`, on the action layer's state: the estimator's or
the simulator's) and measures what the reward needs (:func:`bonnie_env.rewards.measure`, on
the simulator's true state). Both read the robot's record and a state, which a call from
Python would hand to numba as some 40 arrays, each typed and unboxed per call: measured here,
45 us for the observation alone, more than its arithmetic. A :data:`Readout` holds them once,
as one reference (:func:`wbc.jit.reference_record`), and :func:`observe_in` and
:func:`measure_in` take it with the few values that change per step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bonnie_env import rewards
from bonnie_env.loop import sense_contact
from wbc.jit import njit, reference_record
from wbc.locomotion.observation import observe
from wbc.locomotion.records import RobotRecord, State

#: The records and buffers of :func:`observe_in` and :func:`measure_in`, as one reference:
#: ``robot`` (:class:`wbc.locomotion.RobotRecord`), ``state`` (the action layer's
#: :class:`wbc.locomotion.State`), ``true_state`` (the simulator's, views of ``MjData``),
#: ``q_stand_rad`` (10,) the standing joint angles (rad), ``touch`` (2,) the soles' touch
#: readings (N, a view of ``sensordata``), ``contact_threshold_n`` (N), and the outputs:
#: ``foot_contact`` (2,) the sensed contact flags, ``p_foot_world_m`` (2, 3) and
#: ``jacobian_world`` (2, 6, 5) the legs' kinematics, ``velocity_heading`` (3,) and
#: ``gravity_body`` (3,) (:func:`bonnie_env.rewards.measure`).
Readout = reference_record(
    "Readout", ("robot", "state", "true_state", "q_stand_rad", "touch", "contact_threshold_n",
                "foot_contact", "p_foot_world_m", "jacobian_world", "velocity_heading",
                "gravity_body"), __name__,
    "An environment's observation and reward measurements, as one reference (readout.Readout).")


@njit
def new_readout(robot: tuple, state: tuple, true_state: tuple, q_stand_rad: NDArray[np.float64],
                touch: NDArray[np.float64], contact_threshold_n: float,
                foot_contact: NDArray[np.float64], p_foot_world_m: NDArray[np.float64],
                jacobian_world: NDArray[np.float64], velocity_heading: NDArray[np.float64],
                gravity_body: NDArray[np.float64]) -> Readout:
    """A :data:`Readout` of these arrays (not copied); the records come as plain tuples of
    their fields (:func:`wbc.locomotion.tick.records`)."""
    return Readout(RobotRecord(*robot), State(*state), State(*true_state), q_stand_rad, touch,
                   contact_threshold_n, foot_contact, p_foot_world_m, jacobian_world,
                   velocity_heading, gravity_body)


@njit
def sense_feet(readout: Readout) -> None:
    """The feet's contact flags from the touch sensors into ``readout.foot_contact``
    (:func:`bonnie_env.loop.sense_contact`)."""
    sense_contact(readout.touch, readout.contact_threshold_n, readout.foot_contact)


@njit
def observe_in(readout: Readout, heading_rad: float, phase: float, ground_height_m: float,
               command: NDArray[np.float64], last_action: NDArray[np.float64],
               out: NDArray[np.float64]) -> int:
    """Sense the feet (:func:`sense_feet`), then the observation of the action layer's state
    into ``out`` (:func:`wbc.locomotion.observation.observe`, noise-free); returns the number
    of entries written. The legs' kinematics stay in the readout."""
    r = readout
    sense_feet(r)
    return observe(r.robot, r.state, r.q_stand_rad, r.foot_contact, heading_rad, phase,
                   ground_height_m, command, last_action, r.p_foot_world_m, r.jacobian_world,
                   out)


@njit
def measure_in(readout: Readout, heading_rad: float) -> float:
    """:func:`bonnie_env.rewards.measure` at the simulator's true state, with the feet's
    contact of the last :func:`sense_feet`: ``velocity_heading`` and ``gravity_body`` into the
    readout; returns the feet's squared slip speed ((m/s)^2)."""
    r = readout
    return rewards.measure(r.robot, r.true_state, heading_rad, r.foot_contact,
                           r.p_foot_world_m, r.jacobian_world, r.velocity_heading,
                           r.gravity_body)
