"""The controller's real-time loop: a :class:`~wbc.deploy.Robot`'s samples through a
:class:`~wbc.deploy.PolicyRunner` to its motors, with a defined reaction to every failure.

The loop is paced by the robot: each tick waits for the next sensor sample. Reactions:

- no fresh sample within ``timeout_s`` (20 ms, ten ticks): the motors go to damping and the
  episode ends with the reason ``"sensor timeout"`` and a message naming the wait;
- the runner raises (an IMU that stayed bad, a refused state or action, a non-finite torque):
  damping, and the error's message as the reason;
- a sample reporting a fall: the episode ends (``fell``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from wbc.deploy.robot_interface import FALLEN, Robot
from wbc.deploy.runner import PolicyRunner
from wbc.deploy.timing import PeriodRecorder
from wbc.exceptions import InvalidInput, SensorFailure

#: The default bound on the wait for a sample (s): ten control ticks at 500 Hz.
SENSOR_TIMEOUT_S = 0.02
#: The default budget of a tick, sample in to torques out (s): what the simulator waits.
TICK_BUDGET_S = 0.0007


@dataclass
class EpisodeResult:
    """How an episode ended.

    Attributes
    ----------
    seconds
        The robot's time of the last sample handled (s).
    fell
        The robot reported a fall.
    reason
        ``""`` (ran its time), ``"fall"``, ``"sensor timeout"`` or the runner's error.
    message
        A sentence for the operator.
    ticks
        Samples handled.
    """

    seconds: float
    fell: bool
    reason: str
    message: str
    ticks: int

    @property
    def damped(self) -> bool:
        """Whether the episode ended in the safe state (damping)."""
        return self.reason not in ("", "fall")


def run_episode(robot: Robot, runner: PolicyRunner, seconds: float, *,
                timeout_s: float = SENSOR_TIMEOUT_S, budget_s: float = TICK_BUDGET_S,
                recorder: PeriodRecorder | None = None) -> EpisodeResult:
    """Run ``runner`` (already reset) on ``robot`` until the robot's clock reaches ``seconds``
    or a reaction ends it; each tick is recorded in ``recorder`` (due ``budget_s`` after its
    sample came)."""
    ticks, last_time = 0, 0.0
    while True:
        sample = robot.read(timeout_s)
        began = time.monotonic()
        if sample is None:
            robot.damp()
            message = (f"controller: no fresh sensor sample for {1e3 * timeout_s:.0f} ms (last "
                       f"at t={last_time:.3f} s): damping torques")
            return EpisodeResult(last_time, False, "sensor timeout", message, ticks)
        last_time = sample.time_s
        if sample.status & FALLEN:
            return EpisodeResult(last_time, True, "fall",
                                 f"controller: the robot reports a fall at t={last_time:.3f} s",
                                 ticks)
        if sample.time_s >= seconds:
            return EpisodeResult(last_time, False, "", "", ticks)
        try:
            torque = runner.step(sample)
            robot.write_torques(torque, sample.sequence)
        except (SensorFailure, InvalidInput, FloatingPointError) as error:
            robot.damp()
            message = (f"controller: {type(error).__name__}: {error} at t={last_time:.3f} s: "
                       "damping torques")
            return EpisodeResult(last_time, False, type(error).__name__, message, ticks)
        ticks += 1
        if recorder is not None:
            recorder.record(began, time.monotonic(), began + budget_s)
