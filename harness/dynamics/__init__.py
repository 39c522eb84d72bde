"""Dynamics backends behind one interface (:class:`DynamicsBackend`), chosen by name.

``make_backend("pointmass", aircraft, n=...)`` builds a backend. The JSBSim backend is
imported lazily so the point-mass path never loads JSBSim.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable

from harness.config import AircraftConfig, ConfigError, load_aircraft
from harness.dynamics.base import INITIAL_FIELDS, STATE_FIELDS, BackendState, Divergence, DynamicsBackend

#: name -> "module:Class"; register a new backend by adding a line (or call register_backend).
BACKENDS: dict[str, str | type[DynamicsBackend]] = {
    "pointmass": "harness.dynamics.pointmass:PointMassBackend",
    "jsbsim": "harness.dynamics.jsbsim_backend:JSBSimBackend",
}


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
    "INITIAL_FIELDS",
    "STATE_FIELDS",
    "BackendState",
    "Divergence",
    "DynamicsBackend",
    "backend_class",
    "make_backend",
    "register_backend",
]
