"""MuJoCo's C stepping functions, callable from numba-compiled code.

The compiled control loop (:func:`bonnie_env.tick.control_loop`) runs a whole policy step (ten
control ticks, twenty physics steps) in one call, so no Python runs between the physics steps.
It calls ``mj_step1``, ``mj_step2`` and ``mj_step`` of the very library the ``mujoco`` Python
package has loaded (the ``libmujoco`` in its folder; ``dlopen`` hands back the same copy) with
the ``mjModel*`` and ``mjData*`` behind ``MjModel._address`` and ``MjData._address``. The
pointers are passed as 64-bit integers, which the C ABI passes exactly as pointers on the 64-bit
platforms MuJoCo supports.

One difference from the Python calls: the bindings turn a MuJoCo *error* (``mju_error``: a
model that cannot be simulated, an exhausted memory arena) into ``mujoco.FatalError``; called
from compiled code, MuJoCo's default handler prints it and ends the process. Errors are not
reachable with the shipped model (bad states raise MuJoCo *warnings*, which the environment
checks after every step and reports as unstable), but a user model with a too small
``<size memory>`` would hit it; ``BonnieEnv._compiled_loop = None`` selects the Python loop.

:data:`AVAILABLE` is False when numba is disabled, or the library or the addresses cannot be
found (another ``mujoco`` build); the environment then steps from Python, with the same result.
"""

from __future__ import annotations

import glob
import os
import struct

import mujoco

from wbc._jit import COMPILED

AVAILABLE = False
mj_step = mj_step1 = mj_step2 = None

_LIBRARY = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__),
                                         f"libmujoco.so.{mujoco.__version__}")))
if COMPILED and _LIBRARY and struct.calcsize("P") == 8 and hasattr(mujoco.MjData, "_address"):
    import llvmlite.binding
    from numba import types
    from numba.core.types import ExternalFunction

    llvmlite.binding.load_library_permanently(_LIBRARY[0])
    _SIGNATURE = types.void(types.uint64, types.uint64)
    mj_step = ExternalFunction("mj_step", _SIGNATURE)
    mj_step1 = ExternalFunction("mj_step1", _SIGNATURE)
    mj_step2 = ExternalFunction("mj_step2", _SIGNATURE)
    AVAILABLE = True
