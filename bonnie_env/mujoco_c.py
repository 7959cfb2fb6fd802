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
from compiled code, MuJoCo's default handler prints it and ends the process (a SubprocVecEnv
worker dies without a Python error). No handler can be installed from here that would return
to Python: MuJoCo's error callback must not return, and an exception thrown through the
compiled frames would abort. So errors are prevented instead. Bad states, NaN or huge forces,
torques and timesteps raise MuJoCo *warnings*, not errors (tried: NaN and 1e300 in qpos,
ctrl and xfrc_applied, zero and negative masses, negative and NaN timesteps); the environment
checks warnings after every step and reports them as unstable. What did raise an error was
a changed ``model.opt``: an unknown ``solver``, ``enableflags`` that need another integrator.
The environment therefore runs the compiled loop only while the options of
:func:`bonnie_env.validation.loop_options` are those it was built with, and steps from Python
(where the error is a ``mujoco.FatalError``) otherwise. The model's sizes (``<size memory>``)
are the shipped file's; ``BonnieEnv._compiled_loop = None`` selects the Python loop for any
other experiment.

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
