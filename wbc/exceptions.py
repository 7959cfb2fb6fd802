"""Exceptions raised by the ``wbc`` package.

Errors are raised, never asserted, so that they survive ``python -O`` on the robot.
"""

from __future__ import annotations


class WBCError(Exception):
    """Base class of every error the ``wbc`` package raises on purpose."""


class InvalidInput(WBCError, ValueError):
    """An input (state, reference, contact, configuration) is malformed.

    Raised for NaN or inf values, wrong shapes, a matrix that is not a rotation, bounds out of
    order, or a configuration that would make the QP ill-posed. The message names the offending
    field and, where it applies, the expected and received shapes.
    """


class SolverNotAvailable(WBCError, ValueError):
    """The requested QP backend is not installed, or its name is unknown."""


class SolverFailure(WBCError, RuntimeError):
    """A QP backend raised, returned no solution, or returned a non-finite or infeasible one.

    The controller catches this itself and answers with its safe fallback wrench; backends raise
    it so that every failure takes the same path regardless of which backend is in use.
    """


class SensorFailure(WBCError, RuntimeError):
    """A sensor has been bad for too long to estimate the state (e.g. a dead or frozen IMU):
    the controller must go to its safe state."""
