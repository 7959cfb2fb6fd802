"""The robot-side tick alone: sensor state in, ten joint torques out, the QP included.

``wbc.locomotion.LocomotionController.step`` (the call a robot's Python control loop makes),
over 10^5 ticks of states recorded from a simulated walk (swing phases, touch-downs, pushes),
each timed alone. As on a robot, the sensor values are written into one :class:`State` in place
(not timed) and the command changes every ten ticks (a 50 Hz policy over a 500 Hz tick). For
comparison: the compiled tick called with NamedTuple arguments (numba then types every record
in Python, which is why ``step`` passes them as one ``TickContext``), and the mean cost of a
tick inside a compiled loop (what the environment's loop, or a compiled robot loop, pays: no
Python call).
Then the state estimator alone (``StateEstimator.step`` on the readings the walk produced) and
the whole robot-side tick (estimator, its estimate into the action layer's state, action layer
with its QP), as two Python calls and as one (``wbc.estimation.EstimatedController``).
The floor is numpy's 8x8 ``np.linalg.solve``, timed in the same run between blocks of ticks.
Prints median, p99.9 and max, and the medians over the floor. The machine is shared: absolute
times drift, ratios hold.

    python benchmarks/locomotion_tick.py [--ticks 100000] [--rt-priority 80] [--solver daqp]

``--solver daqp`` times the same ticks with DAQP's C solver inside the compiled tick
(:mod:`wbc.solvers.daqp_c`) instead of the native one.

``--rt-priority`` times the ticks under ``SCHED_FIFO`` with locked memory
(:mod:`wbc.deploy.realtime`), as a robot's control thread runs, paced at 500 Hz (one sample per
2 ms period, sleeping between): the max then measures the code, not the neighbours the
scheduler lets in. Pacing is what a control loop does, and it is needed: Linux throttles
real-time threads that never sleep (50 ms of every second, ``sched_rt_runtime_us``), which
an unpaced loop would time as 50-100 ms ticks. Paced, 10^5 ticks take about 7 minutes; use
``--ticks 20000``.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import time

import numpy as np

import bonnie_env  # noqa: F401  (registers the environments)
from bonnie_env.env import BonnieEnv
from bonnie_env.scripted import ScriptedController
from wbc.deploy.realtime import add_priority_argument, enter_realtime
from wbc.estimation import EstimatedController, SensorReading, StateEstimator
from wbc.jit import njit
from wbc.locomotion import LocomotionController, command_from_action
from wbc.locomotion.records import State
from wbc.locomotion.tick import control_tick, control_tick_from_tuples
from wbc.solvers import daqp_c


@njit
def _compiled_ticks(count: int, stacked: tuple, live: tuple, arguments: tuple, commands: tuple,
                    outputs: tuple, torque: np.ndarray) -> None:
    """``count`` ticks in compiled code, each recorded state copied in as a robot's sensors
    would be (the eight fields of ``State``, stacked over the recording)."""
    robot, gains, wbc, memory = arguments
    n = stacked[0].shape[0]
    for k in range(count):
        i = k % n
        live[0][:, :] = stacked[0][i]
        live[1][:] = stacked[1][i]
        live[2][:] = stacked[2][i]
        live[3][:] = stacked[3][i]
        live[4][:] = stacked[4][i]
        live[5][:] = stacked[5][i]
        live[6][:] = stacked[6][i]
        live[7][:] = stacked[7][i]
        control_tick_from_tuples(robot, gains, wbc, commands[(k // 10) % len(commands)], memory,
                                 live, 0.002, outputs, torque)


def recorded_states(count: int) -> tuple[list[State], list, BonnieEnv, list, list]:
    """``count`` copies of the action layer's input along a pushed scripted walk, with the
    commands, and the IMU-and-encoder readings and foot contacts a robot would have had."""
    env = BonnieEnv(push_interval_s=(0.5, 1.0), push_impulse_ns=2.0)
    obs, _ = env.reset(seed=0)
    policy = ScriptedController("walk")
    accel = env.model.sensor("imu_acc")
    states, commands, readings, contacts = [], [], [], []
    while len(states) < count:
        obs, _, terminated, _, _ = env.step(policy.predict(obs)[0])
        if terminated:
            obs, _ = env.reset(seed=len(states))
        state = State(*(np.array(field) for field in env.state))
        states.append(state)
        commands.append(command_from_action(policy.predict(obs)[0].astype(float),
                                            env.commands.current))
        readings.append(SensorReading(
            state.R_body_to_world, state.gyro_body_radps,
            np.array(env.data.sensordata[accel.adr[0]:accel.adr[0] + 3]), state.q_rad,
            state.qd_radps))
        contacts.append(env.robot.foot_contact_forces() > 5.0)
    return states, commands, env, readings, contacts


def floor_us(repeats: int = 2000) -> float:
    """Median time of one 8x8 ``np.linalg.solve`` (us)."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(8, 8)) + 8 * np.eye(8)
    b = rng.normal(size=8)
    times = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter_ns()
        np.linalg.solve(a, b)
        times[i] = time.perf_counter_ns() - start
    return float(np.median(times)) / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=100_000)
    add_priority_argument(parser, "the timed loop")
    parser.add_argument("--solver", choices=("native", "daqp"), default="native",
                        help="the compiled tick's QP solver (daqp: DAQP's C solver)")
    args = parser.parse_args()
    states, commands, env, readings, contacts = recorded_states(2000)
    controller = env.controller
    if args.solver != controller.config.solver:
        controller = LocomotionController(
            controller.robot, dataclasses.replace(controller.config, solver=args.solver),
            controller.gains)
        if not controller.compiled:
            raise SystemExit(f"--solver {args.solver}: not compiled here ({daqp_c.REASON})")
    c = controller
    live = State(*(np.array(field) for field in states[0]))  # the robot's sensor buffers

    def load(k: int) -> tuple[State, object]:
        for mine, recorded in zip(live, states[k % len(states)], strict=True):
            mine[...] = recorded
        return live, commands[(k // 10) % len(commands)]

    for i in range(200):  # warm-up (compiled code loaded, caches hot)
        controller.step(*load(i), 0.002)
    scheduled = enter_realtime(args.rt_priority)  # after the simulated walk, before the timing
    period_ns = 2_000_000 if args.rt_priority else 0
    due = [time.perf_counter_ns()]

    def pace() -> None:
        """Sleep to the next 2 ms period (when paced), as a 500 Hz loop waits for its sample."""
        if period_ns:
            due[0] += period_ns
            delay = due[0] - time.perf_counter_ns()
            if delay > 0:
                time.sleep(delay / 1e9)
            else:
                due[0] = time.perf_counter_ns()
    api, kernel, floors = np.empty(args.ticks), np.empty(args.ticks), []
    block = 5000
    # A robot's loop keeps the collector out of its deadline (gc.freeze after start-up, or no
    # allocation per tick); timed ticks are the controller's own cost.
    gc.collect()
    gc.disable()
    for start_tick in range(0, args.ticks, block):
        floors.append(floor_us(400))
        for k in range(start_tick, min(start_tick + block, args.ticks)):
            state, command = load(k)
            pace()
            t0 = time.perf_counter_ns()
            controller.step(state, command, 0.002)
            t1 = time.perf_counter_ns()
            control_tick(c.robot_record, c.gains, c.wbc_constants, command, c.memory, state, 0.002,
                         c.outputs, c.torque)
            t2 = time.perf_counter_ns()
            api[k], kernel[k] = (t1 - t0) / 1e3, (t2 - t1) / 1e3
    # The estimator alone, then the whole robot-side tick: estimator, action layer, QP.
    estimator = StateEstimator(env.description)
    estimator.reset(states[0].p_base_world_m)
    reading = SensorReading(*(np.array(field) for field in readings[0]))
    estimator.step(reading, contacts[0], 0.002)  # warm-up: compiled code loaded
    estimator.write_state(reading, live)
    estimator.reset(states[0].p_base_world_m)
    one_call = EstimatedController(StateEstimator(env.description), controller)
    one_call.estimator.reset(states[0].p_base_world_m)
    one_call.step(reading, contacts[0], commands[0], 0.002)  # warm-up
    estimation, full, joined = (np.empty(args.ticks) for _ in range(3))
    for k in range(args.ticks):
        for mine, recorded in zip(reading, readings[k % len(readings)], strict=True):
            mine[...] = recorded
        command = commands[(k // 10) % len(commands)]
        pace()
        t0 = time.perf_counter_ns()
        estimator.step(reading, contacts[k % len(contacts)], 0.002)
        t1 = time.perf_counter_ns()
        estimator.write_state(reading, live)
        controller.step(live, command, 0.002)
        t2 = time.perf_counter_ns()
        one_call.step(reading, contacts[k % len(contacts)], command, 0.002)
        t3 = time.perf_counter_ns()
        estimation[k], full[k], joined[k] = (t1 - t0) / 1e3, (t2 - t0) / 1e3, (t3 - t2) / 1e3
    robot, gains, wbc, memory, outputs = (tuple(c.robot_record), tuple(c.gains),
                                          tuple(c.wbc_constants), tuple(c.memory),
                                          tuple(c.outputs))
    stacked = tuple(np.ascontiguousarray([state[f] for state in states]) for f in range(8))
    few = tuple(tuple(command) for command in commands[:20])
    live_tuple = tuple(live)
    _compiled_ticks(10, stacked, live_tuple, (robot, gains, wbc, memory), few, outputs, c.torque)
    start = time.perf_counter_ns()
    _compiled_ticks(args.ticks, stacked, live_tuple, (robot, gains, wbc, memory), few, outputs,
                    c.torque)
    compiled_mean = (time.perf_counter_ns() - start) / 1e3 / args.ticks
    gc.enable()
    floor = float(np.median(floors))
    print(f"{args.ticks} ticks; floor np.linalg.solve 8x8: {floor:.2f} us (median of "
          f"{len(floors)} blocks); {scheduled}")
    print(f"{'':34s} {'median':>8s} {'p99.9':>8s} {'max':>8s} {'median/floor':>13s}")
    for name, times in (("LocomotionController.step (API)", api),
                        ("control_tick, NamedTuple arguments", kernel),
                        ("StateEstimator.step (API)", estimation),
                        ("estimator + action layer, two calls", full),
                        ("EstimatedController.step (one call)", joined)):
        median, p999, worst = np.median(times), np.percentile(times, 99.9), times.max()
        print(f"{name:34s} {median:7.1f}u {p999:7.1f}u {worst:7.1f}u {median / floor:12.2f}x")
    print(f"{'tick in a compiled loop (mean)':34s} {compiled_mean:7.1f}u {'':8s} {'':8s} "
          f"{compiled_mean / floor:12.2f}x")


if __name__ == "__main__":
    main()
