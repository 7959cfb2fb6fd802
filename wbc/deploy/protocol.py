"""The messages between the controller and the simulator, as bytes on a localhost UDP link.

Every message is one datagram: a header (magic ``b"BNWB"``, version, kind, status bits,
episode, sequence number, time) and a fixed block of little-endian float64s. One module
writes and reads both directions, so the two processes cannot disagree on a layout.

Why UDP, measured on this 2-core machine under load (3000 round trips between two processes,
0.5 ms apart): a UDP ping-pong took 23 us at the median, 159 us at p99; shared memory polled
with a sequence counter took 5 us at the median but 11 ms at p99, because two spinning
processes on two shared cores get preempted. A blocking socket sleeps in the kernel instead,
and a robot SDK speaks UDP too (so a real robot's link is the same kind of thing).

========  =====================  ==================================================
kind      direction              payload (float64)
========  =====================  ==================================================
SENSOR    simulator -> control   R (9, row major), gyro (3), accel (3), q (10), qd (10)
TORQUE    control -> simulator   joint torques (10), N m; ``sequence`` answers a SENSOR
DAMP      control -> simulator   kd (1), N m s/rad: the drivers' damping mode
RESET     control -> simulator   seed (1), velocity command (3): start an episode (``episode``
                                 its number); the command only for the tracking figures
STARTED   simulator -> control   base position (3), m, world: the episode's known start
STOP      control -> simulator   none: end the session; the simulator answers STATS
STATS     simulator -> control   a JSON document (bytes) instead of floats
========  =====================  ==================================================

``status`` carries :mod:`wbc.deploy.robot_interface`'s bits and, on SENSOR, the soles'
contact (:data:`CONTACT_RIGHT`, :data:`CONTACT_LEFT`).
"""

from __future__ import annotations

import json
import struct
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from wbc.deploy.robot_interface import RobotSample
from wbc.exceptions import InvalidInput

MAGIC = b"BNWB"
VERSION = 1
#: Message kinds.
SENSOR, TORQUE, DAMP, RESET, STARTED, STOP, STATS = range(1, 8)
#: Contact bits of a SENSOR message's status (above the robot's status bits).
CONTACT_RIGHT, CONTACT_LEFT = 256, 512
#: Floats of each kind's payload (STATS carries JSON).
PAYLOAD = {SENSOR: 35, TORQUE: 10, DAMP: 1, RESET: 4, STARTED: 3, STOP: 0}
_HEADER = struct.Struct("<4sBBHIQd")
#: The largest datagram either side sends (bytes).
MAX_SIZE = 65000


class Message(NamedTuple):
    """A decoded message: header fields and its payload (float64 array, or JSON for STATS)."""

    kind: int
    status: int
    episode: int
    sequence: int
    time_s: float
    payload: Any


def encode(kind: int, payload: NDArray[np.float64] | None = None, *, status: int = 0,
           episode: int = 0, sequence: int = 0, time_s: float = 0.0) -> bytes:
    """One datagram of ``kind`` with ``payload`` (its :data:`PAYLOAD` floats)."""
    header = _HEADER.pack(MAGIC, VERSION, kind, status, episode, sequence, time_s)
    size = PAYLOAD[kind]
    values = np.zeros(0) if payload is None else np.asarray(payload, dtype="<f8").reshape(-1)
    if values.shape[0] != size:
        raise InvalidInput(f"message kind {kind}: expected {size} floats, got {values.shape[0]}")
    return header + values.tobytes()


def encode_stats(stats: dict[str, Any]) -> bytes:
    """A STATS datagram carrying ``stats`` as JSON."""
    return _HEADER.pack(MAGIC, VERSION, STATS, 0, 0, 0, 0.0) + json.dumps(stats).encode()


def decode(data: bytes) -> Message:
    """The :class:`Message` in ``data``; :class:`wbc.InvalidInput` for a datagram of another
    protocol, version or size."""
    if len(data) < _HEADER.size:
        raise InvalidInput(f"message: {len(data)} bytes, shorter than the header")
    magic, version, kind, status, episode, sequence, time_s = _HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise InvalidInput(f"message: not a version-{VERSION} Bonnie message "
                           f"({magic!r}, version {version})")
    body = data[_HEADER.size:]
    if kind == STATS:
        return Message(kind, status, episode, sequence, time_s, json.loads(body.decode()))
    if kind not in PAYLOAD:
        raise InvalidInput(f"message: unknown kind {kind}")
    if len(body) != 8 * PAYLOAD[kind]:
        raise InvalidInput(f"message kind {kind}: {len(body)} payload bytes, expected "
                           f"{8 * PAYLOAD[kind]}")
    return Message(kind, status, episode, sequence, time_s,
                   np.frombuffer(body, dtype="<f8"))


def encode_sample(sample: RobotSample, episode: int) -> bytes:
    """A SENSOR datagram of ``sample`` (contact in the status bits)."""
    r = sample.reading
    payload = np.concatenate([r.R_body_to_world.reshape(-1), r.gyro_body_radps,
                              r.accel_body_mps2, r.q_rad, r.qd_radps])
    status = (sample.status | (CONTACT_RIGHT if sample.contact[0] else 0)
              | (CONTACT_LEFT if sample.contact[1] else 0))
    return encode(SENSOR, payload, status=status, episode=episode, sequence=sample.sequence,
                  time_s=sample.time_s)


def decode_sample(message: Message, sample: RobotSample) -> None:
    """Fill ``sample`` in place from a SENSOR :class:`Message`."""
    if message.kind != SENSOR:
        raise InvalidInput(f"message: expected a SENSOR message, got kind {message.kind}")
    values, r = message.payload, sample.reading
    r.R_body_to_world[:, :] = values[0:9].reshape(3, 3)
    r.gyro_body_radps[:] = values[9:12]
    r.accel_body_mps2[:] = values[12:15]
    r.q_rad[:] = values[15:25]
    r.qd_radps[:] = values[25:35]
    sample.contact = (bool(message.status & CONTACT_RIGHT), bool(message.status & CONTACT_LEFT))
    sample.status = message.status & ~(CONTACT_RIGHT | CONTACT_LEFT)
    sample.time_s = message.time_s
    sample.sequence = message.sequence
