"""The simulator's process and the controller across the process boundary: the shipped policy
walks a few seconds, in lockstep and in real time; lockstep waits for a slow controller;
pausing the simulator sends the controller to damping; a silent controller makes the simulator
hold its torques, then go limp."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bonnie_env.robot import model_dir
from wbc.deploy import LIMP, PolicyRunner
from wbc.deploy.control_loop import run_episode
from wbc.deploy.udp_robot import UdpRobot
from wbc.locomotion import RobotDescription

pytest.importorskip("onnxruntime")
REPO = Path(__file__).resolve().parents[2]
POLICY = model_dir() / "policies" / "walk_v1" / "policy.onnx"
#: The shipped policy (v4 layer, BonnieWalk-v6; trained on estimated state with sensor noise and
#: latency).
SHIPPED = model_dir() / "policies" / "walk" / "policy.onnx"
DESCRIPTION = model_dir() / "bonnie_description.json"


class Simulator:
    """``python -m bonnie_env.sim_server`` in a subprocess, its output collected."""

    def __init__(self, *args: str) -> None:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        self.process = subprocess.Popen(
            [sys.executable, "-m", "bonnie_env.sim_server", "--port", "0", *args], cwd=REPO,
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        first = self.process.stdout.readline()
        assert "listening on" in first, first + self.process.stdout.read()
        self.port = int(first.rsplit(":", 1)[1])
        self.lines: list[str] = []
        threading.Thread(target=self._collect, daemon=True).start()

    def _collect(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line)

    def wait_for(self, pattern: str, timeout_s: float = 5.0) -> re.Match[str]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in self.lines:
                found = re.search(pattern, line)
                if found:
                    return found
            time.sleep(0.02)
        raise AssertionError(f"no line matching {pattern!r} in {self.lines}")

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGCONT)
            self.process.kill()
        self.process.wait()


@pytest.fixture
def simulator():
    made: list[Simulator] = []

    def make(*args: str) -> Simulator:
        made.append(Simulator(*args))
        return made[-1]

    yield make
    for sim in made:
        sim.close()


@pytest.fixture(scope="module")
def runner() -> PolicyRunner:
    from wbc.locomotion.onnx_policy import OnnxPolicy

    with open(DESCRIPTION) as file:
        description = RobotDescription.from_dict(json.load(file))
    runner = PolicyRunner(description, OnnxPolicy(POLICY), action_layer="v1")
    runner.warm_up()
    return runner


def _walk_through_the_boundary(simulator, *simulator_args: str, timeout_ms: float = 200.0,
                               controller_args: tuple[str, ...] = ("--action-layer", "v1"),
                               policy: Path = POLICY,
                               ) -> tuple[subprocess.CompletedProcess, dict]:
    """3 s of ``policy`` walking in the controller's own process (python -m wbc.deploy)
    against a new simulator process; its exit and its JSON report. The controller's sensor
    timeout is loose (0.2 s): CI machines are shared, and this is about walking."""
    sim = simulator(*simulator_args)
    # Outside the checkout: a failed run must not leave its report in the user's runs/.
    folder = tempfile.TemporaryDirectory(prefix="test_boundary_")
    out_file = Path(folder.name) / "boundary.json"
    result = subprocess.run(
        [sys.executable, "-m", "wbc.deploy", "--onnx", str(policy), "--description",
         str(DESCRIPTION), "--port", str(sim.port), "--seconds", "3",
         "--timeout-ms", str(timeout_ms), "--json", str(out_file), *controller_args],
        cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True, text=True, timeout=600)  # compiling the kernels comes first
    assert result.returncode == 0, result.stdout + result.stderr
    out = json.loads(out_file.read_text())
    folder.cleanup()
    sim.close()  # its report is in ``out``; a second run gets the machine to itself
    return result, out


def _assert_walked(result: subprocess.CompletedProcess, out: dict) -> None:
    episode, simulated = out["episodes"][0], out["simulator"]
    assert not episode["fell"] and not episode["damped"] and episode["seconds"] >= 3.0 - 1e-9, (
        result.stdout)
    assert out["forbidden_imports"] == []
    assert simulated["falls"] == 0 and simulated["limp_events"] == 0
    assert simulated["period"]["ticks"] >= 3000
    tracking = simulated["episodes"][0]
    assert tracking["vx_error_mps"] < 0.25  # walked towards 0.5 m/s (standing: 0.5)
    assert "imported mujoco, gymnasium, torch, SB3 or bonnie_env: none" in result.stdout


def test_the_shipped_policy_walks_through_the_process_boundary(simulator) -> None:
    """The controller's own process for 3 s of walking against a simulator in lockstep, whose
    closed loop does not depend on the machine's load: it stays up, moves forward, answers
    every sample, and imports no simulator or learning package. The shipped policy as it
    would run on a robot: its own layer, read from the ONNX file (v4), on the estimator, with
    the simulator's sensor noise and latency."""
    # The sensor timeout is a real-time reaction; in lockstep a starved simulator only slows
    # the loop down, so the controller may wait long (2 s).
    result, out = _walk_through_the_boundary(simulator, "--lockstep", timeout_ms=2000.0,
                                             controller_args=(), policy=SHIPPED)
    assert "action layer v4" in result.stdout, result.stdout
    _assert_walked(result, out)
    simulated = out["simulator"]
    assert simulated["lockstep"] and simulated["resyncs"] == 0
    # Every sample answered before its physics step went on: none late, none skipped.
    assert simulated["late_torques"] == 0 and out["skipped_samples"] == 0
    assert out["controller"]["ticks"] >= 1499  # of the 1500 samples in 3 s


#: A real-time run whose simulator missed more of its 1 ms deadlines than this (%) ran on a
#: machine too loaded to keep real time: late torques, not the controller, may have felled
#: it. The simulator's figure, not the controller's: the controller misses its 0.7 ms budget
#: on about 10 % of ticks even on an idle 2-core machine (two busy processes), the simulator
#: on < 1 % (0.6 % measured).
OVERLOADED_MISSED_PERCENT = 2.0


def _kept_real_time(simulated: dict) -> tuple[bool, str]:
    """Whether the simulator kept real time (no more than :data:`OVERLOADED_MISSED_PERCENT`
    of its deadlines missed, and never 20 ms behind: a resync means its own process was held
    off the CPU that long), and the figures saying so."""
    missed, resyncs = simulated["period"]["missed_percent"], simulated["resyncs"]
    figures = f"{missed:.1f} % of the simulator's deadlines missed, {resyncs} resyncs"
    return missed <= OVERLOADED_MISSED_PERCENT and resyncs == 0, figures


def test_a_policy_walks_in_real_time(simulator) -> None:
    """A walk with the simulator keeping real time (1 kHz, 0.7 ms for the torques): the
    first (v1) policy on exact sensors, so that a fall here is the timing's, not noise's. A
    fall, limp or damping on a machine too loaded to keep real time (:func:`_kept_real_time`)
    gets one more run; a second overloaded one skips, naming the figures: the lockstep test
    above has already checked the boundary, and a loaded machine cannot say anything about
    real time. A fall on a machine that kept time fails."""
    # Both loops under SCHED_FIFO where permitted (root or CAP_SYS_NICE), as on a robot: with a
    # training run beside it, 0.1 % of the simulator's deadlines missed instead of 13 %.
    for attempt in range(2):
        result, out = _walk_through_the_boundary(
            simulator, "--no-noise", "--rt-priority", "80",
            controller_args=("--action-layer", "v1", "--rt-priority", "80"))
        episode, simulated = out["episodes"][0], out["simulator"]
        walked = not (episode["fell"] or episode["damped"] or simulated["falls"]
                      or simulated["limp_events"])
        kept, figures = _kept_real_time(simulated)
        if walked or kept:
            break
        print(f"overloaded: {figures}, and the robot fell, went limp or damped "
              f"(run {attempt + 1})")
    else:
        pytest.skip(f"the machine could not keep real time in two runs: {figures}")
    _assert_walked(result, out)
    assert not simulated["lockstep"]
    for obtained in (out["realtime"], simulated["realtime"]):  # as asked, or said why not
        assert obtained.startswith("SCHED_FIFO priority 80, ") or "not permitted" in obtained
    assert out["controller"]["ticks"] >= 1000  # of the 1500 samples in 3 s


def _slow_controller(sim: Simulator, samples: int, think_s: float) -> dict:
    """Answer ``samples`` samples with zero torques, each ``think_s`` after it came (longer
    than the simulator's torque wait); the simulator's figures."""
    robot = UdpRobot(sim.port)
    robot.start()
    robot.start_episode(0)
    for _ in range(samples):
        sample = robot.read(1.0)
        assert sample is not None
        time.sleep(think_s)
        robot.write_torques(np.zeros(10), sample.sequence)
    stats = robot.close_session()
    robot.stop()
    return stats


def test_lockstep_waits_for_a_slow_controller_and_real_time_does_not(simulator) -> None:
    """A controller taking 3 ms per sample (the simulator's torque wait is 0.7 ms): in lockstep
    every torque is waited for and the clock follows; in real time most are late."""
    lockstep = _slow_controller(simulator("--lockstep", "--no-noise"), 60, 0.003)
    assert lockstep["lockstep"] and lockstep["samples"] >= 60
    assert lockstep["late_torques"] == 0 and lockstep["resyncs"] == 0
    real_time = _slow_controller(simulator("--no-noise"), 60, 0.003)
    assert not real_time["lockstep"]
    assert real_time["late_torques"] >= 30  # of the >= 60 samples, each answered 3 ms late


def test_a_paused_simulator_sends_the_controller_to_damping(simulator, runner) -> None:
    # In lockstep, so that a loaded machine's late torques cannot end the episode before the
    # pause, and with a 0.2 s timeout, so that a simulator starved by a loaded machine does
    # not either: the pause (seconds) is what starves the controller of samples.
    sim = simulator("--lockstep")
    robot = UdpRobot(sim.port)
    robot.start()
    runner.reset(robot.start_episode(0), velocity_command=(0.3, 0.0, 0.0))
    results, ended = [], []

    def run() -> None:
        results.append(run_episode(robot, runner, seconds=30.0, timeout_s=0.2))
        ended.append(time.monotonic())

    thread = threading.Thread(target=run)
    thread.start()
    time.sleep(1.0)
    sim.process.send_signal(signal.SIGSTOP)
    paused = time.monotonic()
    thread.join(timeout=10.0)
    assert results, "the controller did not react"
    result = results[0]
    assert result.reason == "sensor timeout" and result.damped and not result.fell
    assert "no fresh sensor sample for 200 ms" in result.message
    # It ended because of the pause, soon after it (0.2 s, and a loaded machine's delays: up
    # to 2.8 s measured with 7 busy processes on 2 cores), after walking some of the 1 s
    # before it.
    assert paused < ended[0] < paused + 5.0
    assert 0.1 < result.seconds < 2.0 and result.ticks > 50
    sim.process.send_signal(signal.SIGCONT)  # it finds the DAMP request waiting
    sim.wait_for(r"damping \(kd 2 N m s/rad\).*as the controller asked")
    robot.stop()


def test_a_silent_controller_makes_the_simulator_hold_then_go_limp(simulator, runner) -> None:
    sim = simulator()
    robot = UdpRobot(sim.port)
    robot.start()
    runner.reset(robot.start_episode(0), velocity_command=(0.0, 0.0, 0.0))
    # A loose sensor timeout: this is about the simulator's reaction to silence, and a loaded
    # machine may hold the simulator's process off the CPU for more than 20 ms.
    result = run_episode(robot, runner, seconds=0.5, timeout_s=0.5)  # then goes silent
    assert result.reason == "" and result.seconds >= 0.5 - 1e-9
    limp = sim.wait_for(r"no torques for 50 ms \(held the last ones\): limp \(zero torque\) "
                        r"at t=([0-9.]+) s")
    held = float(limp.group(1)) - result.seconds
    # Held about 50 ms of the simulator's time after the last torque it got; that torque may
    # have come up to a few ticks before the controller's episode ended (a loaded machine
    # delivers late), hence the margin below 50 ms.
    assert 0.03 <= held < 0.5, held
    time.sleep(0.1)
    sample = robot.read(0.5)
    assert sample is not None and sample.status & LIMP and sample.status_names() == ["limp"]
    assert np.isfinite(sample.reading.q_rad).all()
    robot.stop()


def test_a_bad_realtime_priority_stops_the_simulator_at_once() -> None:
    result = subprocess.run([sys.executable, "-m", "bonnie_env.sim_server", "--rt-priority",
                             "200"], cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "rt priority: expected 0 (off) or 1..99, got 200" in (
        result.stderr)


def test_a_silent_controller_in_lockstep_goes_limp_after_one_wait(simulator, runner) -> None:
    """In lockstep the hold counts simulated time, which a silent link stops (2 ms a second):
    a whole lockstep wait (1 s) without torques is the silence, and the motors go limp at
    once, in simulated time, and within seconds of wall time."""
    sim = simulator("--lockstep")
    robot = UdpRobot(sim.port)
    robot.start()
    runner.reset(robot.start_episode(0), velocity_command=(0.0, 0.0, 0.0))
    result = run_episode(robot, runner, seconds=0.3, timeout_s=2.0)  # then goes silent
    silent = time.monotonic()
    assert result.reason == "" and result.seconds >= 0.3 - 1e-9
    limp = sim.wait_for(r"no torques within a lockstep wait \(1000 ms\): limp \(zero torque\) "
                        r"at t=([0-9.]+) s", timeout_s=10.0)
    assert time.monotonic() - silent < 5.0
    assert 0.0 <= float(limp.group(1)) - result.seconds <= 0.01  # 1-2 samples after the last
    sample = robot.read(2.0)  # limp samples are not waited for: they come at the real-time pace
    assert sample is not None and sample.status & LIMP
    robot.stop()
