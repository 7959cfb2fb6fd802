"""The simulator as a process of its own, standing in for the robot's hardware.

``python -m bonnie_env.sim_server`` runs MuJoCo in real time at 1 kHz and talks to the
controller's process over localhost UDP (:mod:`wbc.deploy.protocol`, which says why UDP and not
shared memory), as a robot's SDK would: every second physics step (500 Hz) it reads the MJCF's
IMU, encoders and touch sensors through :mod:`bonnie_env.sensors`' noise model and sends the
sample; the controller answers with joint torques. The physics follows the environment's tick
(``mj_step1``, sensors, torques, ``mj_step2``), and each physics step that takes a sample waits
up to ``torque_wait_s`` of its period for the torques answering it, so a controller that keeps
up drives the same closed loop as ``BonnieEnv(state_source="estimated")``.

Reactions to a late or silent link, each reported on stdout once when it starts:

- no torque for ``hold_s`` (50 ms): the last torques are held that long, then the motors go
  limp (zero torque, the joints' own damping only), and the samples carry the LIMP bit; fresh
  torques end it;
- a DAMP message: the drivers apply ``tau = -kd qd`` until the next torques;
- the process fell behind real time by more than ``resync_s`` (it was paused, or starved):
  it does not run physics faster to catch up; its clock starts again from now.

``lockstep=True`` (``--lockstep``) is the software-in-the-loop mode of PX4's and CARLA's
simulators: each sample's physics step waits for its torques for up to ``lockstep_wait_s``
(1 s) instead of ``torque_wait_s``, and the clock follows the wait instead of counting it as a
missed deadline. The physics then no longer depends on how loaded the machine is: the same
seeds give the same closed loop as an ideal controller. Tests use it to check the process
boundary on shared CI machines; real-time figures come from the default mode.

A fall (:meth:`bonnie_env.robot.BonnieModel.fallen`) sets FALLEN on every later sample of the
episode; a RESET message starts a new episode; STOP answers the session's timing figures
(STATS) and ends the process, as does a silent link for ``silence_exit_s``.
"""

from __future__ import annotations

import argparse
import select
import socket
import sys
import time
from typing import Any

import mujoco
import numpy as np

from bonnie_env.randomization import DomainRandomization
from bonnie_env.rewards import CONTACT_THRESHOLD_N
from bonnie_env.robot import BonnieModel
from bonnie_env.sensors import (
    DRAWS_PER_TICK,
    NO_NOISE,
    SensorMemory,
    SensorNoise,
    SensorViews,
    check_noise,
    new_sensor_memory,
    reset_sensor_memory,
    sample_sensors,
    sensor_views,
)
from wbc.deploy import protocol
from wbc.deploy.realtime import NORMAL_SCHEDULING, add_priority_argument, enter_realtime
from wbc.deploy.robot_interface import DAMPING, FALLEN, LIMP, RobotSample
from wbc.deploy.timing import PeriodRecorder
from wbc.estimation.records import SensorReading
from wbc.jit import njit

#: The walking task's per-episode randomization (``BonnieWalk-v1``'s ranges).
WALK_RANDOMIZATION = {"friction_range": (0.7, 1.2), "mass_scale_range": (0.9, 1.1),
                      "motor_strength_range": (0.9, 1.1)}
_TORQUE, _DAMP = 0, 1
#: In lockstep, a sample still unanswered is sent again this often (s): UDP may drop it, and
#: the controller ignores a sequence number it has already read.
_LOCKSTEP_RESEND_S = 0.005


@njit
def _sample(noise: tuple, views: tuple, memory: tuple, draws: np.ndarray, dt_s: float,
            reading: tuple) -> None:
    """:func:`bonnie_env.sensors.sample_sensors` with its records as plain tuples (numba
    types NamedTuples in Python: several us per call)."""
    sample_sensors(SensorNoise(*noise), SensorViews(*views), SensorMemory(*memory), draws, dt_s,
                   SensorReading(*reading))


def _say(text: str) -> None:
    print(f"sim: {text}", flush=True)


class SimServer:
    """MuJoCo paced in real time behind a UDP port.

    Parameters
    ----------
    port
        UDP port on 127.0.0.1 (0: any free one; :attr:`port` says which).
    sim_hz, control_hz
        Physics rate and sample rate (Hz); ``control_hz`` must divide ``sim_hz``.
    sensor_noise
        The sensor model (default: common hardware, :class:`bonnie_env.sensors.SensorNoise`).
    randomize
        Draw ``BonnieWalk-v1``'s friction, mass and motor factors at each reset.
    hold_s
        How long the last torques are held when none come (s), before going limp.
    torque_wait_s
        How long a sampling physics step waits for the torques that answer its sample (s);
        0 runs the link fully asynchronously (the torques then act one physics step later).
    resync_s
        Lag behind real time beyond which the clock restarts from now (s).
    silence_exit_s
        End the process after this long without any datagram from the controller, once one
        has been heard (s).
    lockstep
        Wait for every sample's torques (up to ``lockstep_wait_s``) and let the clock follow,
        instead of keeping real time (see the module's docstring).
    lockstep_wait_s
        In lockstep, how long a sample waits for its torques before the link counts as late
        (s); the hold-then-limp timer then counts the simulation's time, not the wall's.
    """

    def __init__(self, port: int = 0, *, sim_hz: float = 1000.0, control_hz: float = 500.0,
                 sensor_noise: SensorNoise | None = None, randomize: bool = False,
                 hold_s: float = 0.05, torque_wait_s: float = 0.0007, resync_s: float = 0.02,
                 silence_exit_s: float = 10.0, lockstep: bool = False,
                 lockstep_wait_s: float = 1.0) -> None:
        if sim_hz % control_hz:
            raise ValueError(f"rates must divide: sim_hz {sim_hz}, control_hz {control_hz}")
        for name, value in (("hold_s", hold_s), ("torque_wait_s", torque_wait_s),
                            ("resync_s", resync_s), ("silence_exit_s", silence_exit_s),
                            ("lockstep_wait_s", lockstep_wait_s)):
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
        if torque_wait_s >= 1.0 / sim_hz:
            raise ValueError(f"torque_wait_s: {torque_wait_s} s is not shorter than the physics "
                             f"step ({1.0 / sim_hz} s)")
        self.robot = BonnieModel()
        self.model, self.data = self.robot.model, self.robot.data
        self.model.opt.timestep = self.dt = 1.0 / sim_hz
        self.control_dt = 1.0 / control_hz
        self.substeps = round(sim_hz / control_hz)
        self.noise = check_noise(SensorNoise() if sensor_noise is None else sensor_noise)
        self.randomization = DomainRandomization(
            self.robot, **(WALK_RANDOMIZATION if randomize else
                           {name: (1.0, 1.0) for name in WALK_RANDOMIZATION}))
        self.hold_s, self.torque_wait_s = hold_s, torque_wait_s
        self.resync_s, self.silence_exit_s = resync_s, silence_exit_s
        self.lockstep, self.lockstep_wait_s = bool(lockstep), lockstep_wait_s
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.robot.stand_key)
        mujoco.mj_forward(self.model, self.data)
        self._stand_qpos = self.data.qpos.copy()
        self._memory = new_sensor_memory(self.noise)
        self._sample = RobotSample()
        self._flat = (tuple(self.noise), tuple(sensor_views(self.model, self.data)),
                      tuple(self._memory), tuple(self._sample.reading))
        self._touch = self.data.sensordata[self.robot.touch_slice]
        self._joint_qvel = self.robot.joint_qvel
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.bind(("127.0.0.1", int(port)))
        self._socket.setblocking(False)
        #: The UDP port it listens on.
        self.port = self._socket.getsockname()[1]
        self._peer: Any = None
        self._last_heard = time.monotonic()
        self.episode = 0
        self._running = False
        self._stopped = False
        self.periods = PeriodRecorder(self.dt)
        self.episodes: list[dict[str, Any]] = []
        #: The scheduling the process obtained (:func:`wbc.deploy.realtime.enter_realtime`).
        self.realtime = NORMAL_SCHEDULING
        self.counts = {"samples": 0, "late_torques": 0, "limp_events": 0, "resyncs": 0,
                       "falls": 0, "episodes_started": 0}

        self._warm_up()

    def _warm_up(self) -> None:
        """Run a sampling physics step once, unsent, so that the first real one does not wait
        for numba to load the compiled sensor model (165 ms here)."""
        self._reset(0, 0, np.zeros(3))
        self._mode = _DAMP
        mujoco.mj_step1(self.model, self.data)
        self._take_sample(time.monotonic())
        self._apply_torques()
        mujoco.mj_step2(self.model, self.data)
        self._running, self._tracking = False, None
        self.episodes.clear()
        for name in self.counts:
            self.counts[name] = 0

    # -- messages ------------------------------------------------------------------------------
    def _handle(self, data: bytes, sender: Any) -> None:
        try:
            message = protocol.decode(data)
        except Exception:  # noqa: BLE001  (a foreign datagram is dropped, never fatal)
            return
        self._peer, self._last_heard = sender, time.monotonic()
        if message.kind == protocol.TORQUE and message.episode == self.episode:
            self._torque[:] = message.payload
            if self._limp:
                _say(f"episode {self.episode}: torques again at t={self._time_s():.3f} s")
            self._mode, self._limp, self._torque_at = _TORQUE, False, time.monotonic()
            self._torque_sim_s = self._time_s()
            self._answered = message.sequence
        elif message.kind == protocol.DAMP:
            if self._mode != _DAMP and self._running:
                _say(f"episode {self.episode}: damping (kd {message.payload[0]:g} N m s/rad) "
                     f"at t={self._time_s():.3f} s, as the controller asked")
            self._mode, self._kd = _DAMP, float(message.payload[0])
        elif message.kind == protocol.RESET:
            if message.episode != self.episode or not self._running:
                self._reset(message.episode, int(message.payload[0]), message.payload[1:4])
            self._send(protocol.encode(protocol.STARTED, self.data.qpos[0:3],
                                       episode=self.episode))
        elif message.kind == protocol.STOP:
            self._send(protocol.encode_stats(self.stats()))
            self._stopped = True

    def _poll(self, timeout_s: float) -> None:
        """Handle every datagram waiting, waiting up to ``timeout_s`` for the first."""
        if timeout_s > 0.0:
            select.select([self._socket], [], [], timeout_s)
        while True:
            try:
                data, sender = self._socket.recvfrom(protocol.MAX_SIZE)
            except (BlockingIOError, ConnectionRefusedError):
                return
            self._handle(data, sender)

    def _send(self, data: bytes) -> None:
        if self._peer is not None:
            try:
                self._socket.sendto(data, self._peer)
            except ConnectionRefusedError:
                pass  # the controller is gone: the hold-then-limp timer reacts

    # -- episodes ------------------------------------------------------------------------------
    def _reset(self, episode: int, seed: int, command: np.ndarray) -> None:
        self._close_episode()
        m, d = self.model, self.data
        rng = np.random.default_rng(seed)
        self.randomization.apply(rng)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self._stand_qpos
        mujoco.mj_forward(m, d)
        reset_sensor_memory(self.noise, self._memory, rng)
        self._rng = rng
        self.episode, self._steps = episode, 0
        self._torque = np.zeros(10)
        self._mode, self._limp, self._fallen, self._kd = _TORQUE, False, False, 0.0
        self._torque_at, self._torque_sim_s = time.monotonic(), 0.0
        self._answered = -1
        self._start = time.monotonic()
        self._running = True
        self.counts["episodes_started"] += 1
        self._tracking = {"episode": episode, "seed": seed, "command": command.tolist(),
                          "samples": 0, "error_sum": np.zeros(3), "fall_s": None}
        self.periods.restart()

    def _time_s(self) -> float:
        return self._steps * self.dt

    # -- the real-time loop --------------------------------------------------------------------
    def serve(self) -> None:
        """Run until STOP or a silent link: idle until a RESET, then physics in real time."""
        _say(f"listening on 127.0.0.1:{self.port}")
        _say(self.realtime)
        while not self._stopped:
            if self._peer is not None and time.monotonic() - self._last_heard \
                    > self.silence_exit_s:
                _say(f"no datagram from the controller for {self.silence_exit_s:.0f} s: exiting")
                break
            if not self._running:
                self._poll(0.1)
                continue
            self._physics_step()
        self._socket.close()

    def _physics_step(self) -> None:
        """One paced physics step (a sample and the wait for its torques every
        ``substeps``)."""
        m, d = self.model, self.data
        deadline = self._start + self._steps * self.dt
        now = time.monotonic()
        if self.lockstep and now > deadline:
            # The wait for torques set the pace: the clock follows it, nothing was missed.
            self._start = now - self._steps * self.dt
            deadline = now
        elif now - deadline > self.resync_s:
            self.counts["resyncs"] += 1
            _say(f"episode {self.episode}: {1e3 * (now - deadline):.1f} ms behind real time at "
                 f"t={self._time_s():.3f} s: clock restarted (physics is never run faster)")
            self._start = now - self._steps * self.dt
            deadline = now
            self.periods.restart()
        elif deadline - now > 2e-4:  # sleep most of the wait; a sleep overshoots by ~0.1 ms
            self._poll(deadline - now - 2e-4)
        while time.monotonic() < deadline:
            pass
        began = time.monotonic()
        self._poll(0.0)
        if not self._running or self._stopped:  # a RESET or STOP came in
            return
        mujoco.mj_step1(m, d)
        waited_s = 0.0
        if self._steps % self.substeps == 0:
            episode = self.episode
            waited_s = self._take_sample(deadline)
            if self.episode != episode or self._stopped:
                # A RESET or STOP came while the sample waited for its torques (in lockstep,
                # at every episode's end): the new episode starts with its own first sample.
                return
        self._apply_torques()
        mujoco.mj_step2(m, d)
        self._steps += 1
        # In lockstep the wait for the controller is not the simulator's time: left out of its
        # busy time and its deadline.
        self.periods.record(began, time.monotonic() - (waited_s if self.lockstep else 0.0),
                            deadline + self.dt)

    def _take_sample(self, deadline: float) -> float:
        """Read the sensors, send the sample and wait for its torques (as long as the mode
        says); returns how long it waited (s)."""
        sample = self._sample
        _, views, memory, reading = self._flat
        _sample(self._flat[0], views, memory, self._rng.standard_normal(DRAWS_PER_TICK),
                self.control_dt, reading)
        sample.contact = (bool(self._touch[0] > CONTACT_THRESHOLD_N),
                          bool(self._touch[1] > CONTACT_THRESHOLD_N))
        self._track()
        if not self._fallen and self.robot.fallen():
            self._fallen = True
            self._tracking["fall_s"] = self._time_s()
            self.counts["falls"] += 1
            _say(f"episode {self.episode}: fall at t={self._time_s():.3f} s")
        sample.status = ((FALLEN if self._fallen else 0) | (LIMP if self._limp else 0)
                         | (DAMPING if self._mode == _DAMP else 0))
        sample.time_s = self._time_s()
        sample.sequence = self.counts["samples"]
        self.counts["samples"] += 1
        datagram = protocol.encode_sample(sample, self.episode)
        self._send(datagram)
        if self._mode != _TORQUE or self._limp:  # nothing to wait for on a damped or dead link
            return 0.0
        waiting = time.monotonic()
        until = (waiting + self.lockstep_wait_s if self.lockstep
                 else deadline + self.torque_wait_s)
        episode, resend = self.episode, time.monotonic() + _LOCKSTEP_RESEND_S
        while (self._answered != sample.sequence and self._mode == _TORQUE
               and self.episode == episode and not self._stopped):  # a RESET or STOP ends it
            now = time.monotonic()
            left = until - now
            if self.lockstep and now >= resend:  # a lost datagram must not stall the loop
                self._send(datagram)
                resend = now + _LOCKSTEP_RESEND_S
            # Drained even when the time is up: after a pause (SIGSTOP) the answer, or a DAMP,
            # may be waiting.
            self._poll(max(min(left, resend - now) if self.lockstep else left, 0.0))
            if left <= 0.0 and self._answered != sample.sequence:
                self.counts["late_torques"] += 1
                if self.lockstep:
                    # A whole lockstep wait without an answer: the link is silent, and the
                    # hold (counted in simulated time, 2 ms a second now) is over at once.
                    self._torque_sim_s = -np.inf
                break
        return time.monotonic() - waiting

    def _apply_torques(self) -> None:
        ctrl = self.data.ctrl
        if self._mode == _DAMP:
            ctrl[:] = -self._kd * self.data.qvel[self._joint_qvel]
            return
        # The drivers' hold timer: wall time, as on hardware; in lockstep the simulation's
        # time, which is the only clock the controller there keeps up with.
        age_s = (self._time_s() - self._torque_sim_s if self.lockstep
                 else time.monotonic() - self._torque_at)
        if age_s <= self.hold_s:
            ctrl[:] = self._torque
            return
        if not self._limp:
            self._limp = True
            self.counts["limp_events"] += 1
            silent = (f"no torques within a lockstep wait ({1e3 * self.lockstep_wait_s:.0f} ms)"
                      if self.lockstep else
                      f"no torques for {1e3 * self.hold_s:.0f} ms (held the last ones)")
            _say(f"episode {self.episode}: {silent}: limp (zero torque) at "
                 f"t={self._time_s():.3f} s")
        ctrl[:] = 0.0

    def _track(self) -> None:
        """Add this sample's tracking error: the true CoM velocity in the base's yaw frame
        (forward, lateral) and the base's yaw rate, against the command."""
        if self._fallen:
            return
        rotation = self.robot.base_rotation()
        yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
        c, s = np.cos(yaw), np.sin(yaw)
        v = self.robot.com_velocity()
        yaw_rate = rotation[2] @ self.data.qvel[3:6]  # the free joint turns in the base frame
        actual = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], yaw_rate])
        t = self._tracking
        t["error_sum"] += np.abs(actual - np.asarray(t["command"]))
        t["samples"] += 1

    def _close_episode(self) -> None:
        """Move the running episode's figures into :attr:`episodes`."""
        t = getattr(self, "_tracking", None)
        if t is None:
            return
        n = max(1, t["samples"])
        self.episodes.append({"episode": t["episode"], "seed": t["seed"],
                              "command": t["command"], "seconds": self._time_s(),
                              "fall_s": t["fall_s"],
                              "vx_error_mps": float(t["error_sum"][0] / n),
                              "vy_error_mps": float(t["error_sum"][1] / n),
                              "wz_error_radps": float(t["error_sum"][2] / n)})
        self._tracking = None

    def stats(self) -> dict[str, Any]:
        """The session's figures: physics-step period jitter and missed deadlines (a step that
        ended after the next one was due; in lockstep without the waits for the controller),
        the counts of samples, late torques (not back within ``torque_wait_s``, in lockstep
        ``lockstep_wait_s``; none is waited for, so none is late, while the link is limp or
        damped), limp events, resyncs, falls and episodes, and each episode's tracking errors
        (until a fall)."""
        self._close_episode()
        return {"period": self.periods.summary(), "lockstep": self.lockstep,
                "realtime": self.realtime, **self.counts, "episodes": self.episodes}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bonnie_env.sim_server",
                                     description="Bonnie's simulator behind a UDP port, in "
                                                 "real time (the controller: python -m "
                                                 "wbc.deploy).")
    parser.add_argument("--port", type=int, default=0, help="UDP port (default: any free one)")
    parser.add_argument("--randomize", action="store_true",
                        help="BonnieWalk-v1's friction, mass and motor randomization")
    parser.add_argument("--no-noise", action="store_true", help="exact sensors, no latency")
    parser.add_argument("--hold-ms", type=float, default=50.0,
                        help="hold the last torques this long, then limp (default 50)")
    parser.add_argument("--torque-wait-ms", type=float, default=0.7,
                        help="wait this long for a sample's torques (default 0.7)")
    parser.add_argument("--silence-exit-s", type=float, default=10.0,
                        help="exit after this long without a datagram (default 10)")
    add_priority_argument(parser, "the physics loop")
    parser.add_argument("--lockstep", action="store_true",
                        help="wait for every sample's torques (up to 1 s) instead of keeping "
                             "real time: results independent of the machine's load")
    args = parser.parse_args(argv)
    server = SimServer(args.port, sensor_noise=NO_NOISE if args.no_noise else None,
                       randomize=args.randomize, hold_s=args.hold_ms / 1e3,
                       torque_wait_s=args.torque_wait_ms / 1e3,
                       silence_exit_s=args.silence_exit_s, lockstep=args.lockstep)
    # After the model is loaded and the sensor model compiled (the constructor's warm-up);
    # serve() reports it after its first line.
    server.realtime = enter_realtime(args.rt_priority)
    try:
        server.serve()
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
