"""Checks of everything a caller hands to :class:`bonnie_env.BonnieEnv`, and their ranges.

Each check raises ``ValueError`` naming the field before the environment changes any state:
a number that is NaN, inf, complex, a string, a bool, too large for a float, or outside its
physical range never reaches the simulator. The ranges are wide enough for any experiment on
a 14 kg biped and narrow enough that every product the simulator forms stays finite.

=========================  ================================  =====================================
argument                   accepted                          why the bound
=========================  ================================  =====================================
``policy_hz``              1 .. 1000 Hz                      the WBC needs whole ticks per step
``control_hz``             10 .. 10000 Hz
``sim_hz``                 100 .. 100000 Hz                  MuJoCo's timestep ``1 / sim_hz``
command ``vx``             -2 .. 2 m/s                       a running pace for 0.44 m legs
command ``vy``             -1 .. 1 m/s
command ``wz``             -4 .. 4 rad/s                     more than a turn per 1.6 s
``command_resample_s``     0.02 .. 1e6 s
``command_rate_limit``     each 0 < r <= 100 (m/s^2, rad/s^2)
``push_interval_s``        0 < low <= high <= 1e6 s
``push_impulse_ns``        0 .. 100 N s                      about 7 m/s on the 14 kg robot
``push_duration_s``        0.001 .. 1 s
``friction_range``         0 < low <= high <= 10             a sole's Coulomb coefficient
``mass_scale_range``       0.1 <= low <= high <= 10          factor on the trunk's mass
``motor_strength_range``   0 < low <= high <= 10             factor on each motor's gear
``observation_noise``      0 .. 100                          factor on the per-group noise
``action_latency_steps``   integer 0 .. 1000
``reward_weights``         finite, ``|w| <= 1e6``
``width``, ``height``      integer 1 .. 8192 pixels
``gains``                  a ``LocomotionGains`` of finite numbers, ``|g| <= 1e6``
``wbc_config``             a ``wbc.WBCConfig`` (which checks its own ranges)
``action_layer``           a name of ``wbc.locomotion.ACTION_LAYERS`` or an ``ActionLayer``
``compiled_loop``          a bool
``state_source``           ``"true"`` or ``"estimated"``
``sensor_noise``           a ``SensorNoise``: noises >= 0, 0..32 encoder bits, 0..100 ticks
``estimator_config``       an ``EstimatorConfig`` (which ``check_config`` checks)
``apply_impulse``          each component -100 .. 100 N s
action                     11 finite real numbers            clipped to [-1, 1] afterwards
=========================  ================================  =====================================
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bonnie_env.sensors import check_noise
from bonnie_env.terrain import TerrainParameters, check_terrain
from wbc import WBCConfig
from wbc.estimation import check_config
from wbc.exceptions import InvalidInput
from wbc.locomotion import LocomotionGains, action_layer

#: Physical ranges of a velocity command ``[vx, vy, wz]`` (m/s, m/s, rad/s, heading frame).
COMMAND_LIMITS: dict[str, tuple[float, float]] = {
    "vx": (-2.0, 2.0), "vy": (-1.0, 1.0), "wz": (-4.0, 4.0),
}


def real(name: str, value: Any, low: float = -math.inf, high: float = math.inf,
         *, low_open: bool = False) -> float:
    """``value`` as a finite float within ``[low, high]`` (``(low, high]`` with ``low_open``).

    Raises
    ------
    ValueError
        For a bool, a string, a complex number, NaN, inf, a number too large for a float, or a
        value outside the range.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: expected a real number, got {value!r} "
                         f"({type(value).__name__})")
    try:
        number = float(value)
    except OverflowError:
        raise ValueError(f"{name}: {value!r} is too large for a float") from None
    if not math.isfinite(number):
        raise ValueError(f"{name}: must be finite, got {number}")
    if number < low or number > high or (low_open and number == low):
        left = "(" if low_open else "["
        raise ValueError(f"{name}: must be in {left}{low:g}, {high:g}], got {number:g}")
    return number


def integer(name: str, value: Any, low: int, high: int) -> int:
    """``value`` as an int in ``[low, high]``; a float, a bool or a string raises."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name}: expected an integer, got {value!r} ({type(value).__name__})")
    if not low <= int(value) <= high:
        raise ValueError(f"{name}: must be in [{low}, {high}], got {value}")
    return int(value)


def interval(name: str, value: Any, low: float, high: float, *,
             low_open: bool = False) -> tuple[float, float]:
    """A ``(lo, hi)`` pair of finite numbers with ``low <= lo <= hi <= high``."""
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"{name}: expected a pair (low, high), got {value!r}")
    lo = real(f"{name}[0]", value[0], low, high, low_open=low_open)
    hi = real(f"{name}[1]", value[1], low, high, low_open=low_open)
    if lo > hi:
        raise ValueError(f"{name}: low {lo:g} is above high {hi:g}")
    return lo, hi


def real_array(name: str, value: Any, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``value`` as a float64 array of ``shape`` with finite real entries.

    Unlike ``np.asarray(value, dtype=float)`` this refuses strings (``"0.5"`` would parse),
    complex numbers (the imaginary part would be dropped), bools and Python ints beyond
    float range (``OverflowError``).
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as error:
        raise ValueError(f"{name}: not an array of numbers ({error})") from None
    if raw.dtype.kind == "O":
        items = raw.ravel().tolist()
        for item in items:  # Python ints too large for int64 land here
            real(name, item)
        raw = np.array(items, dtype=float).reshape(raw.shape)
    elif raw.dtype.kind not in "iuf":
        raise ValueError(f"{name}: expected real numbers, got dtype {raw.dtype}")
    array = raw.astype(float)
    if array.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: contains NaN or inf (or numbers beyond float range): "
                         f"{raw.tolist()}")
    return array


def command(value: Any, name: str = "command") -> NDArray[np.float64]:
    """A velocity command ``[vx, vy, wz]`` inside :data:`COMMAND_LIMITS`."""
    array = real_array(name, value, (3,))
    for (key, (low, high)), number in zip(COMMAND_LIMITS.items(), array.tolist(), strict=True):
        real(f"{name}.{key}", number, low, high)
    return array


def command_ranges(value: Mapping[str, Any] | None) -> dict[str, tuple[float, float]]:
    """The ranges commands are drawn from, each inside :data:`COMMAND_LIMITS`."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"command_ranges: expected a mapping, got {type(value).__name__}")
    unknown = set(value) - set(COMMAND_LIMITS)
    if unknown:
        raise ValueError(f"command_ranges: unknown keys {sorted(unknown)}; known: "
                         f"{sorted(COMMAND_LIMITS)}")
    return {key: interval(f"command_ranges[{key!r}]", pair, *COMMAND_LIMITS[key])
            for key, pair in value.items()}


def env_arguments(arguments: Mapping[str, Any]) -> None:
    """Check an environment's keyword arguments (the table above): those of
    :class:`bonnie_env.BonnieEnv`, or :class:`bonnie_env.BonnieJointEnv`'s, which has no
    ``gains``, ``wbc_config`` or ``action_layer``."""
    a = arguments
    real("policy_hz", a["policy_hz"], 1.0, 1000.0)
    real("control_hz", a["control_hz"], 10.0, 10000.0)
    real("sim_hz", a["sim_hz"], 100.0, 100000.0)
    command_ranges(a["command_ranges"])
    real("command_resample_s", a["command_resample_s"], 0.02, 1e6)
    if a["command_rate_limit"] is not None:
        rates = real_array("command_rate_limit", a["command_rate_limit"], (3,))
        for i, rate in enumerate(rates.tolist()):
            real(f"command_rate_limit[{i}]", rate, 0.0, 100.0, low_open=True)
    if a["push_interval_s"] is not None:
        interval("push_interval_s", a["push_interval_s"], 0.0, 1e6, low_open=True)
    real("push_impulse_ns", a["push_impulse_ns"], 0.0, 100.0)
    real("push_duration_s", a["push_duration_s"], 0.001, 1.0)
    interval("friction_range", a["friction_range"], 0.0, 10.0, low_open=True)
    interval("mass_scale_range", a["mass_scale_range"], 0.1, 10.0)
    interval("motor_strength_range", a["motor_strength_range"], 0.0, 10.0, low_open=True)
    real("observation_noise", a["observation_noise"], 0.0, 100.0)
    integer("action_latency_steps", a["action_latency_steps"], 0, 1000)
    weights = a["reward_weights"] or {}
    if not isinstance(weights, Mapping):
        raise ValueError(f"reward_weights: expected a mapping, got {type(weights).__name__}")
    for term, weight in weights.items():
        real(f"reward_weights[{term!r}]", weight, -1e6, 1e6)
    integer("width", a["width"], 1, 8192)
    integer("height", a["height"], 1, 8192)
    gains = a.get("gains")
    if gains is not None:
        if not isinstance(gains, LocomotionGains):
            raise ValueError(f"gains: expected a LocomotionGains, got {type(gains).__name__}")
        for name in LocomotionGains._fields:
            real(f"gains.{name}", getattr(gains, name), -1e6, 1e6)
    if a["state_source"] not in ("true", "estimated"):
        raise ValueError(f"state_source: expected 'true' or 'estimated', got "
                         f"{a['state_source']!r}")
    if a["state_source"] != "estimated":
        for name in ("sensor_noise", "estimator_config"):
            if a[name] is not None:
                raise ValueError(f"{name}: only used with state_source='estimated'")
    if a["sensor_noise"] is not None:
        check_noise(a["sensor_noise"])
    if a["estimator_config"] is not None:
        try:
            check_config(a["estimator_config"])
        except InvalidInput as error:
            raise ValueError(f"estimator_config: {error}") from None
    check_terrain(a["terrain"])
    real("difficulty", a["difficulty"], 0.0, 1.0)
    if a["terrain_parameters"] is not None and not isinstance(a["terrain_parameters"],
                                                              TerrainParameters):
        raise ValueError(f"terrain_parameters: expected a TerrainParameters, got "
                         f"{type(a['terrain_parameters']).__name__}")
    if not isinstance(a["compiled_loop"], bool):
        raise ValueError(f"compiled_loop: expected a bool, got {a['compiled_loop']!r}")
    if "action_layer" in a:
        action_layer(a["action_layer"])  # a ValueError naming the known layers
    if a.get("wbc_config") is not None and not isinstance(a["wbc_config"], WBCConfig):
        raise ValueError(f"wbc_config: expected a wbc.WBCConfig, got "
                         f"{type(a['wbc_config']).__name__}")


def impulse(value: Any) -> NDArray[np.float64]:
    """A push ``[px, py, pz]`` (N s, world), each component within ``push_impulse_ns``'s
    100 N s."""
    array = real_array("impulse_world_ns", value, (3,))
    for i, component in enumerate(array.tolist()):
        real(f"impulse_world_ns[{i}]", component, -100.0, 100.0)
    return array


def action(value: Any, size: int) -> NDArray[np.float64]:
    """A policy action: ``size`` finite real numbers (not yet clipped)."""
    return real_array("action", value, (size,))


#: The ``MjModel.opt`` fields whose values decide whether ``mj_step`` can end in ``mju_error``
#: (an unknown ``solver`` does; so do ``enableflags`` that need another integrator).
_LOOP_OPTIONS = ("solver", "integrator", "cone", "jacobian", "enableflags", "disableflags",
                 "timestep")


def loop_options(model: Any) -> tuple[Any, ...]:
    """The simulator options the compiled loop was built and checked with.

    :class:`bonnie_env.BonnieEnv` runs its compiled loop only while these equal their values
    at construction. MuJoCo ends the process on ``mju_error`` when called from compiled code
    (``bonnie_env.mujoco_c``); a changed option sends the step through the Python loop, where
    the bindings turn such an error into ``mujoco.FatalError``.
    """
    opt = model.opt
    return tuple(getattr(opt, name) for name in _LOOP_OPTIONS)
