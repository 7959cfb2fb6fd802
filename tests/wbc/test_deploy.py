"""wbc.deploy without a simulator: the wire format, torque checks, and the controller's
reactions to a link that falls silent or reports a fall (a plain socket plays the robot)."""

from __future__ import annotations

import json
import pathlib
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

import wbc
from wbc import InvalidInput
from wbc.deploy import (
    DAMPING,
    FALLEN,
    LIMP,
    PolicyRunner,
    Robot,
    RobotSample,
    check_torques,
    protocol,
)
from wbc.deploy.control_loop import run_episode
from wbc.deploy.realtime import check_priority, enter_realtime, scheduling
from wbc.deploy.timing import PeriodRecorder
from wbc.deploy.udp_robot import UdpRobot
from wbc.locomotion import RobotDescription

DESCRIPTION = pathlib.Path(wbc.__file__).resolve().parent.parent / "models" / \
    "bonnie_description.json"


class ZeroPolicy:
    """The scripted stepping gait: a zero action."""

    def predict(self, observation):
        assert observation.dtype == np.float32
        return np.zeros(11, np.float32), None


@pytest.fixture(scope="module")
def description() -> RobotDescription:
    with open(DESCRIPTION) as file:
        return RobotDescription.from_dict(json.load(file))


def _random_sample(rng: np.random.Generator) -> RobotSample:
    sample = RobotSample()
    for array in sample.reading:
        array[...] = rng.normal(size=array.shape)
    sample.contact, sample.time_s, sample.sequence = (True, False), 12.345, 2**40 + 7
    sample.status = FALLEN | DAMPING
    return sample


def test_a_sample_survives_the_wire_bit_for_bit() -> None:
    sample = _random_sample(np.random.default_rng(0))
    data = protocol.encode_sample(sample, episode=3)
    message = protocol.decode(data)
    assert (message.kind, message.episode) == (protocol.SENSOR, 3)
    copy = RobotSample()
    protocol.decode_sample(message, copy)
    for mine, theirs in zip(copy.reading, sample.reading, strict=True):
        np.testing.assert_array_equal(mine, theirs)
    assert (copy.contact, copy.time_s, copy.sequence, copy.status) == (
        (True, False), 12.345, 2**40 + 7, FALLEN | DAMPING)
    assert copy.status_names() == ["fallen", "damping"]


def test_foreign_or_malformed_datagrams_are_refused() -> None:
    good = protocol.encode(protocol.TORQUE, np.arange(10.0), sequence=5)
    assert protocol.decode(good).payload.tolist() == list(range(10))
    with pytest.raises(InvalidInput, match="Bonnie"):
        protocol.decode(b"XXXX" + good[4:])
    with pytest.raises(InvalidInput, match="payload bytes"):
        protocol.decode(good[:-8])
    with pytest.raises(InvalidInput, match="header"):
        protocol.decode(good[:5])
    with pytest.raises(InvalidInput, match="expected 10 floats"):
        protocol.encode(protocol.TORQUE, np.zeros(9))
    stats = protocol.decode(protocol.encode_stats({"late": 3}))
    assert stats.kind == protocol.STATS and stats.payload == {"late": 3}


def test_no_nan_reaches_a_motor() -> None:
    with pytest.raises(InvalidInput, match="not finite"):
        check_torques(np.array([0.0] * 9 + [np.nan]))
    with pytest.raises(InvalidInput, match="shape"):
        check_torques(np.zeros(9))
    robot_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    robot_side.bind(("127.0.0.1", 0))
    robot_side.settimeout(0.2)
    client = UdpRobot(robot_side.getsockname()[1])
    client.start()
    assert isinstance(client, Robot)
    with pytest.raises(InvalidInput):
        client.write_torques(np.full(10, np.inf), 1)
    client.write_torques(np.ones(10), 1)  # a good one does arrive: the socket works
    message = protocol.decode(robot_side.recv(protocol.MAX_SIZE))
    assert message.kind == protocol.TORQUE and message.payload.tolist() == [1.0] * 10
    with pytest.raises(socket.timeout):
        robot_side.recv(protocol.MAX_SIZE)  # and the bad one never did
    client.stop()
    robot_side.close()


def _fake_link() -> tuple[socket.socket, UdpRobot, tuple]:
    """A socket standing in for the simulator, a started client, and the client's address
    (which the fake learns from a first datagram)."""
    fake = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fake.bind(("127.0.0.1", 0))
    fake.settimeout(2.0)
    client = UdpRobot(fake.getsockname()[1])
    client.start()
    client._send(b"hello")
    _, peer = fake.recvfrom(protocol.MAX_SIZE)
    return fake, client, peer


def _fake_robot(samples: int, status: int = 0):
    """A fake simulator that has sent ``samples`` samples of episode 1, and its client."""
    fake, client, peer = _fake_link()
    client.episode = 1
    sample = RobotSample()
    rng = np.random.default_rng(1)
    for k in range(samples):
        sample.reading.q_rad[:] = 0.0
        sample.reading.gyro_body_radps[:] = 1e-3 * rng.normal(size=3)  # a live IMU's noise
        sample.time_s, sample.sequence, sample.status = 0.002 * k, k, status
        fake.sendto(protocol.encode_sample(sample, episode=1), peer)
    return fake, client


def test_a_silent_link_sends_the_motors_to_damping(description) -> None:
    runner = PolicyRunner(description, ZeroPolicy())
    runner.warm_up()  # compiled code loaded: the wait below is the link's
    runner.reset([0.0, 0.0, 0.536])
    fake, client = _fake_robot(samples=1)
    recorder = PeriodRecorder(runner.control_dt)
    began = time.monotonic()
    result = run_episode(client, runner, seconds=10.0, timeout_s=0.02, recorder=recorder)
    waited = time.monotonic() - began
    assert result.reason == "sensor timeout" and result.damped and not result.fell
    assert "no fresh sensor sample for 20 ms" in result.message and "damping" in result.message
    assert result.ticks == 1 and recorder.ticks == 1
    assert 0.02 <= waited < 1.0
    kinds = [protocol.decode(fake.recv(protocol.MAX_SIZE)) for _ in range(2)]
    assert kinds[0].kind == protocol.TORQUE and kinds[0].sequence == 0  # answers sample 0
    assert np.isfinite(kinds[0].payload).all()
    assert kinds[1].kind == protocol.DAMP and kinds[1].payload[0] > 0.0
    client.stop()
    fake.close()


def test_an_episode_starts_standing_and_ramps_to_the_operators_command(description) -> None:
    """``python -m wbc.deploy`` starts each episode with the command at zero, approached at the
    rate limit (as training's commands are): one policy step later it is 0.02 s x 1 m/s^2,
    forward, not the 0.5 m/s asked for."""
    from wbc.deploy.__main__ import begin_episode

    runner = PolicyRunner(description, ZeroPolicy())
    begin_episode(runner, np.array([0.0, 0.0, 0.536]), (0.5, 0.0, 0.4))
    np.testing.assert_array_equal(runner.velocity.current, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(runner.velocity.target, [0.5, 0.0, 0.4])
    sample = RobotSample()
    sample.reading.q_rad[:] = description.q_stand_rad
    sample.reading.R_body_to_world[:, :] = np.eye(3)
    sample.contact = (True, True)
    for tick in range(runner.ticks_per_policy_step + 1):  # two policy steps' first ticks
        sample.time_s = tick * runner.control_dt
        runner.step(sample)
    assert 0.0 < runner.velocity.current[0] <= 2 * 0.02 * 1.0 + 1e-12
    assert 0.0 < runner.velocity.current[2] <= 2 * 0.02 * 2.0 + 1e-12


def test_a_reported_fall_ends_the_episode_without_a_tick(description) -> None:
    runner = PolicyRunner(description, ZeroPolicy())
    runner.reset([0.0, 0.0, 0.536])
    fake, client = _fake_robot(samples=3, status=FALLEN | LIMP)
    time.sleep(0.05)
    result = run_episode(client, runner, seconds=10.0)
    assert result.fell and result.reason == "fall" and not result.damped
    assert result.ticks == 0 and runner.ticks == 0
    assert client.skipped == 2  # the newest of three waiting samples was the one read
    client.stop()
    fake.close()


def test_a_bad_policy_action_is_refused(description) -> None:
    class NaNPolicy:
        def predict(self, observation):
            return np.full(11, np.nan, np.float32), None

    runner = PolicyRunner(description, NaNPolicy())
    runner.reset([0.0, 0.0, 0.536])
    with pytest.raises(InvalidInput, match="policy"):
        runner.step(RobotSample())
    with pytest.raises(InvalidInput, match="predict"):
        PolicyRunner(description, object())  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match="divide"):
        PolicyRunner(description, ZeroPolicy(), policy_hz=30.0)
    with pytest.raises(InvalidInput, match=r"action_layer: expected one of \['v1', 'v2', "
                       r"'v3', 'v4', 'v5'\]"):
        PolicyRunner(description, ZeroPolicy(), action_layer="v0")
    v3 = PolicyRunner(description, ZeroPolicy(), action_layer="v3")
    assert v3.action_layer.actions.to_physical(np.full(11, -1.0))[2] == -5.0  # v3's space


def test_a_missed_sample_is_integrated_over_the_ticks_that_passed(description) -> None:
    """Samples 2 ms apart, then one 6 ms later: the gait clock moves by the time that passed,
    and the policy acts on the robot's clock (every 20 ms), not every tenth sample."""
    calls = []

    class CountingPolicy(ZeroPolicy):
        def predict(self, observation):
            calls.append(runner.ticks)
            return super().predict(observation)

    runner = PolicyRunner(description, CountingPolicy())
    runner.reset([0.0, 0.0, 0.536])
    sample = RobotSample()
    sample.reading.q_rad[:] = description.q_stand_rad
    rng = np.random.default_rng(2)
    times = [0.002 * k for k in range(5)] + [0.002 * k for k in range(7, 25)]
    phases = []
    for t in times:
        sample.reading.gyro_body_radps[:] = 1e-3 * rng.normal(size=3)
        sample.time_s = t
        runner.step(sample)
        phases.append(runner.controller.phase)
    assert runner.skipped_ticks == 2 and runner.ticks == len(times)
    assert calls == [0, 8, 18]  # robot ticks 0, 10 and 20 are samples 0, 8 and 18
    steps = np.diff(phases)
    np.testing.assert_allclose(steps[4], 3 * steps[3], rtol=1e-9)  # 6 ms against 2 ms


def test_the_sample_that_follows_started_is_not_lost() -> None:
    """A simulator in lockstep sends an episode's first sample right after STARTED and waits
    for its torques: a client that dropped it while it waited for STARTED would stall."""
    fake, client, peer = _fake_link()
    sample = RobotSample()
    sample.time_s, sample.sequence = 0.0, 7
    # Both wait in the client's socket before it first looks: one batch, STARTED first.
    fake.sendto(protocol.encode(protocol.STARTED, np.array([0.0, 0.0, 0.536]), episode=1), peer)
    fake.sendto(protocol.encode_sample(sample, episode=1), peer)
    time.sleep(0.05)
    start = client.start_episode(0)  # episode 1
    assert np.allclose(start, [0.0, 0.0, 0.536])
    assert protocol.decode(fake.recvfrom(protocol.MAX_SIZE)[0]).kind == protocol.RESET
    read = client.read(0.01)  # nothing more comes: it must be the one kept
    assert read is not None and read.sequence == 7 and client.skipped == 0
    assert client.read(0.01) is None  # and it is read once
    client.stop()
    fake.close()


@pytest.mark.parametrize("priority", [-1, 100, 1.5, True, "80"])
def test_a_bad_realtime_priority_is_refused(priority) -> None:
    with pytest.raises(InvalidInput, match="rt priority"):
        check_priority(priority)


def test_realtime_scheduling_is_entered_where_permitted() -> None:
    """In a child process (the policy is per thread and inherited): SCHED_FIFO and locked
    memory as root, a sentence saying so and the normal scheduler otherwise; 0 changes
    nothing."""
    assert check_priority(0) == 0 and check_priority(99) == 99
    before = scheduling()
    assert enter_realtime(0) == "normal scheduling (no --rt-priority)" and scheduling() == before
    code = ("from wbc.deploy.realtime import enter_realtime, scheduling; "
            "print(enter_realtime(10)); print(scheduling())")
    lines = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, cwd=pathlib.Path(__file__).resolve().parents[2]
                           ).stdout.splitlines()
    # What it says it obtained is what the scheduler reports (root on this machine: both).
    if "not permitted" in lines[0]:  # no CAP_SYS_NICE
        assert lines[1] == "SCHED_OTHER priority 0"
    else:
        assert lines[0].startswith("SCHED_FIFO priority 10, memory")
        assert lines[1] == "SCHED_FIFO priority 10"


def test_a_sample_sent_again_is_answered_again_and_not_counted_skipped() -> None:
    """A simulator in lockstep sends an unanswered sample again: two copies in one batch are
    one sample, and a copy of one already answered means the answer was lost: it is sent
    again."""
    fake, client, peer = _fake_link()
    client.episode = 1
    sample = RobotSample()
    sample.time_s, sample.sequence = 0.0, 3
    for _ in range(2):
        fake.sendto(protocol.encode_sample(sample, episode=1), peer)
    time.sleep(0.05)
    read = client.read(0.1)
    assert read is not None and read.sequence == 3 and client.skipped == 0
    client.write_torques(np.full(10, 0.5), 3)
    first = protocol.decode(fake.recvfrom(protocol.MAX_SIZE)[0])
    fake.sendto(protocol.encode_sample(sample, episode=1), peer)  # "no torques came"
    assert client.read(0.05) is None  # not a fresh sample ...
    again = protocol.decode(fake.recvfrom(protocol.MAX_SIZE)[0])  # ... but answered again
    assert first.kind == again.kind == protocol.TORQUE and again.sequence == 3
    assert np.array_equal(again.payload, np.full(10, 0.5))
    client.stop()
    fake.close()
