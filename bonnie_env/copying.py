"""Copies and pickles of a Bonnie environment (:class:`bonnie_env.task.BonnieTask`'s
subclasses): rebuilt, never shared.

An env holds raw addresses of its ``MjModel`` and ``MjData`` (the compiled loop's arguments)
and numpy views into their memory. Copying those copies pointers to the original's memory: the
copy would step the original, and in another process it would crash. So a copy is built the
way the original was, from its constructor arguments (:class:`BonnieEnv` keeps them), and then
given the original's state:

- the model fields an episode randomizes (friction, trunk mass and inertia, motor gears, the
  terrain's height field) and
  the simulator options (``model.opt``: a changed gravity or solver too), then MuJoCo's
  derived constants (``mj_setConst``);
- the whole ``MjData`` (``mj_copyData`` from a pickled copy, so contacts, warnings and warm
  starts come along);
- the plain attributes of the env, of its command, push and randomization processes and of its
  controller (episode clock, command, pushes, random generator, action queue, the action
  layer's memory and outputs), copied into the new env's own arrays where it has them, so that
  its views and compiled-call tuples keep pointing at its own memory.

The copy continues exactly as the original would (the tests hold it to bit-for-bit equal
observations). An external QP backend's warm start (OSQP, DAQP through its Python interface,
...) is not copied; the copy's first tick sets it up again. A live viewer or renderer is not
copied either: the copy opens its own when it renders.
"""

from __future__ import annotations

import collections
import copy
import dataclasses
from typing import Any

import mujoco
import numpy as np

#: The env's parts with episode state of their own (commands, pushes, randomization draws,
#: the estimator, the terrain).
_PARTS = ("commands", "pushes", "randomization", "estimator", "terrain")
#: Attributes that the constructor rebuilds and that must not be taken from the original
#: (MuJoCo memory, views of it, compiled-call argument tuples, constants).
_REBUILT_ENV = frozenset({
    "_init_kwargs", "robot", "model", "data", "controller", "renderer", "description",
    "_true_state", "_true_state_tuple", "_estimation", "sensor_noise",
    "_compiled_loop", "_compiled_halves", "_model_address", "_data_address", "_xfrc_base",
    "_state_tuple", "_totals_tuple", "_loop_options", "observation_space", "action_space",
    "_joint_dofs", "_touch", "robot_record", "_robot_tuple", "_pd_tuple",
    "_loop_context", "_estimation_context", "_tick_context", "_readout", "_warnings",
    "action_layer",  # rebuilt from the arguments: the same shared layer, not a copy
    *_PARTS,  # the parts are copied part by part, below
})
_REBUILT_CONTROLLER = frozenset({
    "_robot", "_config", "_gains", "wbc", "_robot_record", "_wbc_constants", "_context", "_last",
    "_a", "_hessian", "_linear",
})
_RANDOMIZED_MODEL_FIELDS = ("geom_friction", "body_mass", "body_inertia", "actuator_gear",
                            "hfield_data")
_PLAIN = (bool, int, float, str, type(None), np.ndarray, np.generic, np.random.Generator,
          collections.deque, dict, list)


def _plain_state(obj: Any, rebuilt: frozenset[str]) -> dict[str, Any]:
    """The attributes of ``obj`` that carry state and hold no MuJoCo memory."""
    return {name: value for name, value in vars(obj).items()
            if name not in rebuilt and (isinstance(value, _PLAIN)
                                        or dataclasses.is_dataclass(value)
                                        or _is_array_tuple(value) or _is_number_tuple(value))}


def _is_number_tuple(value: Any) -> bool:
    """A tuple of plain numbers, such as a randomization range."""
    return isinstance(value, tuple) and all(
        isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in value)


def _options(model: Any) -> dict[str, Any]:
    """The simulator options ``model.opt`` (timestep, gravity, solver, flags, ...): what a
    user may have changed after construction."""
    opt = model.opt
    out = {}
    for name in dir(opt):
        if name.startswith("_"):
            continue
        value = getattr(opt, name)
        if isinstance(value, (int, float, np.ndarray)) and not callable(value):
            out[name] = np.array(value) if isinstance(value, np.ndarray) else value
    return out


def _is_array_tuple(value: Any) -> bool:
    return isinstance(value, tuple) and bool(value) and all(
        isinstance(v, np.ndarray) for v in value)


def _assign(obj: Any, name: str, value: Any) -> None:
    """Set ``obj.name`` to ``value``, writing into ``obj``'s own array where it has one: other
    attributes (and compiled-call argument tuples) may hold views of it."""
    current = getattr(obj, name, None)
    if (isinstance(current, np.ndarray) and isinstance(value, np.ndarray)
            and current.shape == value.shape and current.flags.writeable):
        current[...] = value
    elif _is_array_tuple(current) and _is_array_tuple(value) and len(current) == len(value):
        for mine, theirs in zip(current, value, strict=True):
            mine[...] = theirs
    else:
        setattr(obj, name, value)


def reduce(env: Any) -> tuple[Any, ...]:
    """``__reduce__`` of a :class:`bonnie_env.task.BonnieTask`: rebuild from arguments, then
    restore state."""
    # A joint-space env has no controller: its action layer's state is its own attributes.
    controller = getattr(env, "controller", None)
    state = {
        "env": _plain_state(env, _REBUILT_ENV),
        "controller": {} if controller is None else _plain_state(controller,
                                                                 _REBUILT_CONTROLLER),
        "parts": {part: _plain_state(getattr(env, part), frozenset({"robot", "config"}))
                  for part in _PARTS if hasattr(env, part)},
        "u_prev": None if controller is None else controller.wbc.u_prev,
        "model": {field: getattr(env.model, field).copy() for field in _RANDOMIZED_MODEL_FIELDS},
        "options": _options(env.model),
        # MjData pickles by value (MuJoCo's bindings copy its buffers).
        "data": env.data,
    }
    return (restore, (type(env), env._init_kwargs, state))


def restore(cls: type, kwargs: dict[str, Any], state: dict[str, Any]) -> Any:
    """Build ``cls(**kwargs)`` and give it ``state`` (see :func:`reduce`).

    ``state`` is copied first: ``copy.copy`` hands over the original's own objects (its random
    generator, its action queue), and a copy must not share them.
    """
    state = copy.deepcopy(state)
    env = cls(**kwargs)
    for field, value in state["model"].items():
        getattr(env.model, field)[...] = value
    for name, value in state["options"].items():
        if isinstance(value, np.ndarray):
            getattr(env.model.opt, name)[...] = value
        else:
            setattr(env.model.opt, name, value)
    # Derived constants (subtree masses) follow the randomized masses, as in reset; mj_setConst
    # rewrites qpos, so the data is copied after it.
    mujoco.mj_setConst(env.model, env.data)
    mujoco.mj_copyData(env.data, env.model, state["data"])
    for name, value in state["env"].items():
        _assign(env, name, value)
    for part, values in state["parts"].items():
        for name, value in values.items():
            _assign(getattr(env, part), name, value)
    controller = getattr(env, "controller", None)
    if controller is not None:
        for name, value in state["controller"].items():
            _assign(controller, name, value)
        controller.wbc.reset(u_prev=state["u_prev"])
    return env
