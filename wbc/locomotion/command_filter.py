"""The velocity command a joystick gives, approached at a rate limit.

A step from 0.8 to -0.3 m/s is not something a 14 kg biped can follow (such steps caused most
falls of the first policy), so the command in force moves towards the one asked for by at most
``rate_limit`` per second. The simulator's command process and the robot's runner call the same
:func:`approach`, so the policy sees the same command on both.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc._checks import as_array
from wbc.exceptions import InvalidInput

#: Default largest change per second of ``vx`` (m/s^2), ``vy`` (m/s^2) and ``wz`` (rad/s^2).
COMMAND_RATE_LIMIT: tuple[float, float, float] = (1.0, 1.0, 2.0)


def approach(current: NDArray[np.float64], target: NDArray[np.float64],
             rate_limit: NDArray[np.float64], dt_s: float) -> NDArray[np.float64]:
    """``current`` moved towards ``target`` by at most ``rate_limit dt_s`` per entry (a new
    array); ``rate_limit`` (3,) per second, in the command's units."""
    limit = rate_limit * dt_s
    # minimum(maximum()) is np.clip's arithmetic at a third of its cost on three numbers.
    return current + np.minimum(np.maximum(target - current, -limit), limit)


class VelocityCommand:
    """The command in force, ``[vx, vy, wz]`` (m/s, m/s, rad/s, heading frame), and the one it
    approaches.

    Parameters
    ----------
    rate_limit
        (3,) positive rates (per second), or None to switch in one step.

    Attributes
    ----------
    current
        The command in force (3,). A new array whenever it changes (a command record built
        from the old one keeps it).
    target
        The command asked for (3,).
    """

    def __init__(self, rate_limit: ArrayLike | None = COMMAND_RATE_LIMIT) -> None:
        if rate_limit is None:
            self.rate_limit = None
        else:
            self.rate_limit = as_array("rate_limit", rate_limit, (3,))
            if not (self.rate_limit > 0.0).all():
                raise InvalidInput(f"rate_limit: expected three positive rates, got "
                                   f"{self.rate_limit}")
        self.current = np.zeros(3)
        self.target = np.zeros(3)

    def reset(self, command: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Start at ``command``, in force at once."""
        self.target = as_array("command", command, (3,))
        self.current = self.target.copy()

    def set(self, command: ArrayLike, ramp: bool = True) -> None:
        """Ask for ``command``: approached at the rate limit with ``ramp``, else in force at the
        next policy step."""
        self.target = as_array("command", command, (3,))
        if not ramp or self.rate_limit is None:
            self.current = self.target.copy()

    def advance(self, dt_s: float) -> None:
        """One policy step of ``dt_s`` seconds later."""
        if self.rate_limit is None:
            self.current = self.target
        elif not np.array_equal(self.current, self.target):
            self.current = approach(self.current, self.target, self.rate_limit, dt_s)
