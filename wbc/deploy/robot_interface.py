"""What the controller needs from a robot: read its sensors, write its motors.

:class:`Robot` is the contract a real robot's SDK implements (and the simulator's client,
:class:`wbc.deploy.udp_robot.UdpRobot`, does): a sample of the IMU and encoders
(:class:`wbc.estimation.SensorReading`) with the soles' contact and a timestamp, joint torques
out in :data:`wbc.locomotion.JOINT_NAMES` order, and the motor drivers' damping mode, the safe
state the controller falls back to.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from wbc.estimation import SensorReading, new_reading
from wbc.exceptions import InvalidInput
from wbc.locomotion import JOINT_NAMES

#: Bits of :attr:`RobotSample.status`: what the robot reports besides its sensors.
FALLEN = 1  # the robot (or the simulator) detected a fall
LIMP = 2  # the motors are limp: no torque came for longer than the robot holds the last one
DAMPING = 4  # the motor drivers are in damping mode (the controller's safe state)
#: Names of the status bits, for messages.
STATUS_NAMES = {FALLEN: "fallen", LIMP: "limp", DAMPING: "damping"}

#: Damping of the safe state (N m s/rad per joint): enough to sink slowly rather than fall
#: freely, far below what makes the ankle chatter at a 1 kHz motor loop.
DAMPING_NMS_PER_RAD = 2.0


@dataclass
class RobotSample:
    """One sample of the robot's sensors (filled in place by a :class:`Robot`).

    Attributes
    ----------
    reading
        IMU and encoders (:class:`wbc.estimation.SensorReading`, base frame, joint order of
        :data:`wbc.locomotion.JOINT_NAMES`).
    contact
        ``(right, left)``: whether each sole touches the ground.
    time_s
        The robot's clock when it measured (s); for the simulator, simulated time since the
        episode began.
    sequence
        The sample's number, counting up within a session; a torque answering it carries it.
    status
        Bits of :data:`FALLEN`, :data:`LIMP`, :data:`DAMPING`.
    """

    reading: SensorReading = field(default_factory=new_reading)
    contact: tuple[bool, bool] = (True, True)
    time_s: float = 0.0
    sequence: int = 0
    status: int = 0

    def status_names(self) -> list[str]:
        """Names of the status bits that are set."""
        return [name for bit, name in STATUS_NAMES.items() if self.status & bit]


@runtime_checkable
class Robot(Protocol):
    """A robot's motors and sensors, as the controller's loop drives them.

    The loop calls :meth:`start` once, then per control tick :meth:`read` and
    :meth:`write_torques`; on any failure :meth:`damp`, and :meth:`stop` at the end.
    """

    def start(self) -> None:
        """Connect and enable the motors (torque mode, zero torque until the first write)."""

    def stop(self) -> None:
        """Put the motors in damping mode and disconnect."""

    def read(self, timeout_s: float) -> RobotSample | None:
        """The newest sensor sample not read before, waiting at most ``timeout_s`` (s); None
        if none came. Older unread samples are skipped (counted by the implementation)."""

    def write_torques(self, torque_nm: NDArray[np.float64], sequence: int) -> None:
        """Send joint torques (10,) (N m, :data:`JOINT_NAMES` order) answering sample
        ``sequence``. Raises :class:`wbc.InvalidInput` for a wrong shape or a non-finite
        entry (nothing is sent): never NaN to a motor."""

    def damp(self, kd_nms_per_rad: float = DAMPING_NMS_PER_RAD) -> None:
        """Switch the motor drivers to damping, ``tau = -kd qd`` on each joint, computed by
        the drivers themselves so that it holds whatever the link does."""


def check_torques(torque_nm: NDArray[np.float64]) -> NDArray[np.float64]:
    """``torque_nm`` as a float64 (10,) array of finite values, or :class:`wbc.InvalidInput`."""
    torque = np.asarray(torque_nm, dtype=float)
    if torque.shape != (len(JOINT_NAMES),):
        raise InvalidInput(f"torque_nm: expected shape ({len(JOINT_NAMES)},), got "
                           f"{torque.shape}")
    if not np.isfinite(torque).all():
        raise InvalidInput(f"torque_nm: not finite ({torque.tolist()}); nothing sent")
    return torque


def check_damping(kd_nms_per_rad: float) -> float:
    """``kd_nms_per_rad`` as a finite float >= 0 (N m s/rad), or :class:`wbc.InvalidInput`."""
    kd = float(kd_nms_per_rad)
    if not (np.isfinite(kd) and kd >= 0.0):
        raise InvalidInput(f"kd_nms_per_rad: expected a finite number >= 0, got {kd_nms_per_rad!r}")
    return kd
