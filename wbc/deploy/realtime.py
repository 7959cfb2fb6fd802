"""Real-time scheduling for a control process: ``SCHED_FIFO`` and locked memory.

A robot's control loop does not share its core on equal terms with whatever else runs: under
Linux's default scheduler (CFS) a busy neighbour, here a training run, delays a 500 Hz tick by
milliseconds. Control stacks on Linux (ros2_control, the PREEMPT_RT examples, legged robots'
SDKs) therefore run their loop thread under ``SCHED_FIFO``, which preempts every normal
process, and lock their memory so that a page fault never lands mid-tick. Measured on this
2-core machine with a training run beside it, 10 s of the shipped policy through the process
boundary: under CFS the simulator missed 12.7 % of its 1 ms deadlines and 14.3 % of torques
came back late; both processes under ``SCHED_FIFO`` 80, 0.12 % and 0.24 %
(``benchmarks/realtime_loop.py --rt-priority 80``).

Only the standard library: :mod:`os` for the scheduler, :mod:`ctypes` for ``mlockall``.
Without the privilege (``CAP_SYS_NICE``, ``CAP_IPC_LOCK``, or root) nothing changes and the
returned sentence says so: the loop then runs, as before, under the normal scheduler.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import os
import resource

from wbc.exceptions import InvalidInput

#: What :func:`enter_realtime` says when asked for nothing.
NORMAL_SCHEDULING = "normal scheduling (no --rt-priority)"
#: ``mlockall`` flags (``<sys/mman.h>``): the pages mapped now, and those mapped later.
_MCL_CURRENT, _MCL_FUTURE = 1, 2


def check_priority(priority: int) -> int:
    """``priority`` if it is 0 (normal scheduling) or a valid ``SCHED_FIFO`` priority (1-99 on
    Linux); :class:`~wbc.exceptions.InvalidInput` otherwise."""
    if isinstance(priority, bool) or not isinstance(priority, int):
        raise InvalidInput(f"rt priority: expected an integer, got {priority!r}")
    if priority == 0:
        return 0
    if not hasattr(os, "SCHED_FIFO"):
        raise InvalidInput("rt priority: this platform has no SCHED_FIFO (Linux only)")
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(
        os.SCHED_FIFO)
    if not low <= priority <= high:
        raise InvalidInput(f"rt priority: expected 0 (off) or {low}..{high}, got {priority}")
    return priority


def add_priority_argument(parser: argparse.ArgumentParser, what: str = "the loop") -> None:
    """Add ``--rt-priority`` (default 0) to ``parser``, checked by :func:`check_priority` while
    the command line is parsed: a bad value is a usage error naming the valid range."""

    def priority(text: str) -> int:
        try:
            return check_priority(int(text))
        except (ValueError, InvalidInput) as error:
            raise argparse.ArgumentTypeError(str(error)) from None

    parser.add_argument("--rt-priority", type=priority, default=0,
                        help=f"run {what} under SCHED_FIFO at this priority (1-99; needs root or "
                             "CAP_SYS_NICE; default 0: normal scheduling)")


def _lock_memory() -> str:
    """Lock the process's pages, now and later; a sentence saying what happened. Future
    pages are locked only where no finite ``RLIMIT_MEMLOCK`` could make a later allocation
    fail (root, or an unlimited limit)."""
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if os.geteuid() != 0 and soft != resource.RLIM_INFINITY:
        return f"memory not locked (RLIMIT_MEMLOCK {soft} bytes: run as root or raise it)"
    libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        return f"memory not locked ({os.strerror(ctypes.get_errno())})"
    return "memory locked"


def enter_realtime(priority: int, *, lock_memory: bool = True) -> str:
    """Run the calling thread under ``SCHED_FIFO`` at ``priority`` (0: leave it as it is) and
    lock the process's memory; returns a sentence for the log saying what was obtained.

    Threads created afterwards inherit the policy, so call this before starting any that must
    not run at real-time priority. A missing privilege is not an error: the sentence says
    that the normal scheduler is kept.

    Raises
    ------
    InvalidInput
        If ``priority`` is not 0 or a valid ``SCHED_FIFO`` priority.
    """
    priority = check_priority(priority)
    if priority == 0:
        return NORMAL_SCHEDULING
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        return (f"SCHED_FIFO {priority} not permitted (needs root or CAP_SYS_NICE): normal "
                "scheduling kept")
    memory = _lock_memory() if lock_memory else "memory not locked (not asked)"
    return f"SCHED_FIFO priority {priority}, {memory}"


def scheduling() -> str:
    """The calling thread's scheduling policy and priority, as a short sentence."""
    policy = os.sched_getscheduler(0)
    name = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH",
                                        "SCHED_IDLE") if hasattr(os, n)}.get(policy, str(policy))
    return f"{name} priority {os.sched_getparam(0).sched_priority}"
