"""Dynamics backends behind one interface (:class:`DynamicsBackend`), chosen by name.

``make_backend("pointmass", aircraft, n=...)`` builds a backend. The JSBSim backend is
imported lazily so the point-mass path never loads JSBSim.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any, Callable, Mapping

from harness.config import AircraftConfig, ConfigError, load_aircraft
from harness.dynamics.base import INITIAL_FIELDS, STATE_FIELDS, BackendState, Divergence, DynamicsBackend

#: name -> "module:Class"; register a new backend by adding a line (or call register_backend).
BACKENDS: dict[str, str | type[DynamicsBackend]] = {
    "pointmass": "harness.dynamics.pointmass:PointMassBackend",
    "jsbsim": "harness.dynamics.jsbsim_backend:JSBSimBackend",
}


#: The keyword options each built-in backend takes through ``[env] backend_options``: its constructor's
#: keywords less those the env config passes itself (:data:`SET_BY_ENV`). Kept as data so that checking a
#: config never imports JSBSim; ``tests/test_badinput_train.py`` compares them with the constructors.
BACKEND_OPTIONS: dict[str, tuple[str, ...]] = {
    "pointmass": ("integrator", "substep_s"),
    "jsbsim": ("autopilot", "dt_s", "index_offset", "n_workers", "reuse_exec", "verbose"),
}
#: Constructor keywords the env config sets itself (:meth:`harness.envs.config.EnvConfig.backend_kwargs`,
#: :func:`make_backend`), each with where to set it instead of ``backend_options``.
SET_BY_ENV: dict[str, str] = {
    "aircraft": "[env] aircraft",
    "n": "n_envs (the number of aircraft)",
    "agent_dt_s": "[env] agent_dt_s",
    "disturbance": "[env.disturbance]",
    "twin": "[env] twin",
    "episode_parameters": "[env.randomize]",
}


def backend_option_names(name: str) -> tuple[str, ...] | None:
    """The ``backend_options`` keys backend ``name`` accepts, sorted; ``None`` when it takes any
    (``**options``) or the name is not registered (:func:`backend_class` reports that)."""
    target = BACKENDS.get(name)
    if isinstance(target, type):  # registered as a class: read its constructor
        params = inspect.signature(target.__init__).parameters
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
            return None
        return tuple(sorted(k for k in list(params)[1:] if k not in SET_BY_ENV))
    return BACKEND_OPTIONS.get(name)


def check_backend_options(name: str, options: Mapping[str, Any]) -> None:
    """Refuse a ``backend_options`` key backend ``name`` does not take, naming the key, backend and allowed keys."""
    allowed = backend_option_names(name)
    if allowed is None:
        return
    for key in options:
        if key in SET_BY_ENV:
            raise ConfigError(
                f"backend_options key {key!r} is set by the env config itself, not through backend_options; "
                f"remove it and use {SET_BY_ENV[key]} instead"
            )
        if key not in allowed:
            raise ConfigError(
                f"backend_options key {key!r} is not an option of the {name!r} backend; allowed keys: "
                f"{list(allowed)}; remove it or fix its spelling"
            )


def check_substep(substep_s: Any, agent_dt_s: float, where: str) -> float:
    """The point mass's integrator substep in seconds: in ``(0, agent_dt_s]``, else a :class:`ConfigError`
    naming ``where`` it was set (``[env] backend_options``, ``aircraft 'f16' [pointmass]``).

    A substep longer than the agent step would silently run as one substep of the agent step.
    """
    ok = isinstance(substep_s, (int, float)) and not isinstance(substep_s, bool) and 0 < substep_s <= agent_dt_s
    if not ok:
        raise ConfigError(
            f"{where}: substep_s={substep_s!r} is not allowed: the integrator substep must be in "
            f"(0, {agent_dt_s:g}] s, at most the agent step agent_dt_s={agent_dt_s:g} s (a longer one would run as "
            f"one {agent_dt_s:g} s step); set substep_s <= {agent_dt_s:g} there"
        )
    return float(substep_s)


def register_backend(name: str, target: str | type[DynamicsBackend]) -> None:
    """Register a backend class (or ``"module:Class"`` path) under ``name``."""
    BACKENDS[name] = target


def backend_class(name: str) -> type[DynamicsBackend]:
    """Resolve a backend name to its class, with an error listing the known names."""
    if name not in BACKENDS:
        raise ConfigError(
            f"unknown dynamics backend {name!r}; available: {sorted(BACKENDS)}; pass dynamics= one of those"
        )
    target = BACKENDS[name]
    if isinstance(target, str):
        mod, cls = target.split(":")
        return getattr(importlib.import_module(mod), cls)
    return target


def make_backend(
    name: str, aircraft: AircraftConfig | str, n: int = 1, agent_dt_s: float = 1.0, **options: Any
) -> DynamicsBackend:
    """Build backend ``name`` for ``n`` aircraft of ``aircraft`` (a config or an aircraft name)."""
    ac = load_aircraft(aircraft) if isinstance(aircraft, str) else aircraft
    # Concrete backends take (aircraft, n=, agent_dt_s=, **options); the abstract base's
    # __init__(n, agent_dt_s) is not their constructor signature.
    cls: Callable[..., DynamicsBackend] = backend_class(name)
    return cls(ac, n=n, agent_dt_s=agent_dt_s, **options)


__all__ = [
    "BACKENDS",
    "BACKEND_OPTIONS",
    "INITIAL_FIELDS",
    "STATE_FIELDS",
    "BackendState",
    "Divergence",
    "DynamicsBackend",
    "backend_class",
    "backend_option_names",
    "check_backend_options",
    "check_substep",
    "make_backend",
    "register_backend",
]
