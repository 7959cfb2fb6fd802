"""MuJoCo's C stepping functions, callable from numba-compiled code.

The compiled control loop (:func:`bonnie_env.loop.control_loop`) runs a whole policy step (ten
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
are the shipped file's; ``BonnieEnv(compiled_loop=False)`` selects the Python loop for any
other experiment.

:data:`AVAILABLE` is False, with the reason in :data:`REASON`, when numba is disabled, or the
library or the addresses cannot be found, or the library cannot be shown to be the one the Python
package runs (another ``mujoco`` build, or a second ``libmujoco`` in the process); the environment
then steps from Python, with the same result, and warns once. At load the binding checks that
the library's ``mj_versionString`` is the package's and that the ``mj_step`` numba will call is
that library's own symbol.

Platforms: Linux wheels of ``mujoco`` (x86-64 and aarch64), which ship ``libmujoco.so.<version>``
beside the package. Elsewhere (macOS, Windows) the environment runs the Python loop.
"""

from __future__ import annotations

import ctypes
import glob
import os
import struct

import mujoco

from wbc.jit import COMPILED

AVAILABLE = False
#: Why the compiled loop is unavailable ("" when it is available).
REASON = ""
mj_step = mj_step1 = mj_step2 = None

_LIBRARY = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__),
                                         f"libmujoco.so.{mujoco.__version__}")))


def _binding_problem(path: str) -> str:
    """Why the library at ``path`` must not be called from compiled code ("" if it may be)."""
    import llvmlite.binding

    library = ctypes.CDLL(path)  # the same handle the package's extension holds (dlopen)
    library.mj_versionString.restype = ctypes.c_char_p
    version = library.mj_versionString().decode()
    if version != mujoco.mj_versionString():
        return f"{path} is MuJoCo {version}, the Python package {mujoco.mj_versionString()}"
    llvmlite.binding.load_library_permanently(path)
    own = ctypes.cast(library.mj_step, ctypes.c_void_p).value
    if llvmlite.binding.address_of_symbol("mj_step") != own:
        return f"mj_step resolves to another library than {path} (two MuJoCo builds loaded?)"
    return ""


if not COMPILED:
    REASON = "numba is disabled or missing"
elif not _LIBRARY:
    REASON = f"no libmujoco.so.{mujoco.__version__} beside the mujoco package (not a Linux wheel?)"
elif struct.calcsize("P") != 8 or not hasattr(mujoco.MjData, "_address"):
    REASON = "not a 64-bit platform, or MjData has no _address in this mujoco version"
else:
    try:
        REASON = _binding_problem(_LIBRARY[0])
    except (OSError, AttributeError, ValueError) as error:  # a library we cannot inspect
        REASON = f"cannot inspect {_LIBRARY[0]}: {error}"
    if not REASON:
        from numba import types
        from numba.core.types import ExternalFunction

        _SIGNATURE = types.void(types.uint64, types.uint64)
        mj_step = ExternalFunction("mj_step", _SIGNATURE)
        mj_step1 = ExternalFunction("mj_step1", _SIGNATURE)
        mj_step2 = ExternalFunction("mj_step2", _SIGNATURE)
        AVAILABLE = True
