"""The simulator's client on the controller's side: a :class:`wbc.deploy.Robot` over UDP.

The simulator process (``python -m bonnie_env.sim_server``) sends a SENSOR datagram every
control tick and applies the TORQUE datagrams it gets back (:mod:`wbc.deploy.protocol`). This
class is what a real robot's SDK would be, plus what only a simulator offers: starting an
episode (:meth:`UdpRobot.start_episode`) and ending the session with its timing figures
(:meth:`UdpRobot.close_session`).
"""

from __future__ import annotations

import select
import socket
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wbc.deploy import protocol
from wbc.deploy.robot_interface import (
    DAMPING_NMS_PER_RAD,
    RobotSample,
    check_damping,
    check_torques,
)
from wbc.exceptions import InvalidInput


class UdpRobot:
    """The simulator at ``host:port``, seen as a robot.

    Parameters
    ----------
    port
        The simulator's UDP port.
    host
        Its address (localhost).

    Attributes
    ----------
    skipped
        Samples that arrived but were never returned by :meth:`read`, because a newer one had
        come by then (the controller fell behind).
    """

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.address = (host, int(port))
        self.sample = RobotSample()
        self.skipped = 0
        self.episode = 0
        self._socket: socket.socket | None = None
        self._last_sequence = -1
        #: Datagrams that came after a request's answer in the same batch (the first sample
        #: of an episode follows its STARTED at once), kept for :meth:`read`.
        self._pending: list[protocol.Message] = []
        #: The last torques sent and the sample they answered, sent again when that sample
        #: comes again (its answer was lost).
        self._answer: bytes | None = None
        self._answered_sequence = -1

    # -- Robot ---------------------------------------------------------------------------------
    def start(self) -> None:
        """Open the link (the simulator learns our address from the first datagram)."""
        if self._socket is None:
            self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._socket.bind(("127.0.0.1", 0))
            self._socket.setblocking(False)

    def stop(self) -> None:
        """Damping, then close the link."""
        if self._socket is not None:
            self.damp()
            self._socket.close()
            self._socket = None

    def read(self, timeout_s: float) -> RobotSample | None:
        """The newest SENSOR sample of the current episode not read before, waiting up to
        ``timeout_s``; None if none came (older unread ones count in :attr:`skipped`)."""
        deadline = time.monotonic() + timeout_s
        fresh = None
        while True:
            for message in self._drain():
                if message.kind != protocol.SENSOR or message.episode != self.episode:
                    continue
                if message.sequence == self._answered_sequence and self._answer is not None:
                    # A sample sent again (a simulator in lockstep waits for its torques):
                    # our answer was lost, so it goes again.
                    self._send(self._answer)
                elif message.sequence > self._last_sequence and (
                        fresh is None or message.sequence != fresh.sequence):
                    if fresh is not None:
                        self.skipped += 1
                    fresh = message
            if fresh is not None:
                protocol.decode_sample(fresh, self.sample)
                self._last_sequence = fresh.sequence
                return self.sample
            left = deadline - time.monotonic()
            if left <= 0.0 or not self._wait(left):
                return None

    def write_torques(self, torque_nm: NDArray[np.float64], sequence: int) -> None:
        """Send torques (10,) answering sample ``sequence``; non-finite ones raise, unsent."""
        torque = check_torques(torque_nm)
        self._answer = protocol.encode(protocol.TORQUE, torque, episode=self.episode,
                                       sequence=sequence)
        self._answered_sequence = sequence
        self._send(self._answer)

    def damp(self, kd_nms_per_rad: float = DAMPING_NMS_PER_RAD) -> None:
        """Ask the simulated drivers for damping, ``tau = -kd qd`` (N m s/rad)."""
        kd = check_damping(kd_nms_per_rad)
        self._send(protocol.encode(protocol.DAMP, np.array([kd]), episode=self.episode))

    # -- simulator only ------------------------------------------------------------------------
    def start_episode(self, seed: int, command: NDArray[np.float64] | None = None,
                      timeout_s: float = 5.0) -> NDArray[np.float64]:
        """Reset the simulation (episode ``seed``'s randomization and sensor biases); returns
        the base's start position (m, world), as the environment knows it at reset.
        ``command`` ``[vx, vy, wz]`` is told to the simulator for its tracking figures only.

        Raises
        ------
        TimeoutError
            If the simulator did not answer within ``timeout_s``.
        """
        self.episode += 1
        self._last_sequence = -1
        self._answer, self._answered_sequence = None, -1
        told = np.zeros(3) if command is None else np.asarray(command, dtype=float)
        request = protocol.encode(protocol.RESET, np.array([float(seed), *told]),
                                  episode=self.episode)
        answer = self._request(request, protocol.STARTED, timeout_s, resend_s=0.2)
        return np.array(answer.payload)

    def close_session(self, timeout_s: float = 2.0) -> dict[str, Any]:
        """Stop the simulator; returns its figures (a dict, from its STATS answer)."""
        answer = self._request(protocol.encode(protocol.STOP), protocol.STATS, timeout_s,
                               resend_s=0.5)
        return dict(answer.payload)

    # -- the link ------------------------------------------------------------------------------
    def _request(self, request: bytes, kind: int, timeout_s: float,
                 resend_s: float) -> protocol.Message:
        """Send ``request`` (again every ``resend_s``: a datagram may be lost) until an answer
        of ``kind`` for this episode comes."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self._send(request)
            resend = min(deadline, time.monotonic() + resend_s)
            while time.monotonic() < resend:
                messages = self._drain()
                for i, message in enumerate(messages):
                    if message.kind == kind and (kind == protocol.STATS
                                                 or message.episode == self.episode):
                        self._pending.extend(messages[i + 1:])
                        return message
                self._wait(max(0.0, resend - time.monotonic()))
        raise TimeoutError(f"simulator at {self.address[0]}:{self.address[1]}: no answer to "
                           f"the request within {timeout_s:.1f} s")

    def _send(self, data: bytes) -> None:
        if self._socket is None:
            raise InvalidInput("UdpRobot: call start() first")
        try:
            self._socket.sendto(data, self.address)
        except ConnectionRefusedError:
            pass  # nobody listens (the simulator is gone): the read timeout says so

    def _wait(self, timeout_s: float) -> bool:
        """Whether a datagram came within ``timeout_s``."""
        if self._socket is None:
            raise InvalidInput("UdpRobot: call start() first")
        readable, _, _ = select.select([self._socket], [], [], timeout_s)
        return bool(readable)

    def _drain(self) -> list[protocol.Message]:
        """Every datagram waiting, decoded (foreign ones dropped), after those kept
        pending."""
        messages, self._pending = self._pending, []
        while True:
            try:
                data = self._socket.recv(protocol.MAX_SIZE)  # type: ignore[union-attr]
            except (BlockingIOError, ConnectionRefusedError):
                return messages
            try:
                messages.append(protocol.decode(data))
            except InvalidInput:
                continue
