"""The dynamics backend interface: the one plug-in point between flight models and the env.

Every backend (the paper's 3-DoF point mass, JSBSim, a test stub) steps ``n`` aircraft
at once. The env above this interface never branches on the backend: it only

1. calls :meth:`DynamicsBackend.reset` with initial states (named SI fields),
2. calls :meth:`DynamicsBackend.step` with commanded thrust, bank angle and load factor,
3. reads named state fields (SI units) and the per-aircraft divergence codes.

Frame (see ``docs/assumptions.md``): a local tangent plane with ``north_m`` (x, forward
at the start), ``east_m`` (y, to the right) and ``altitude_m`` (z, above sea level, up).
Heading ``heading_rad`` is measured from north towards east (clockwise seen from above),
so a positive bank turns right. The flight-path angle ``flight_path_rad`` is positive
climbing.
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass, field
from typing import ClassVar, Mapping

import numpy as np

from harness.reasons import Reason

#: Named state fields every backend reports, all float64 arrays of shape (n,), SI units.
STATE_FIELDS: tuple[str, ...] = (
    "north_m",
    "east_m",
    "altitude_m",
    "airspeed_mps",
    "heading_rad",
    "flight_path_rad",
    "bank_rad",
    "load_factor",
    "thrust_n",
    "fuel_kg",
    "mass_kg",
)

#: Fields a caller must give to :meth:`DynamicsBackend.reset` (others take backend defaults:
#: bank 0, load factor 1 and thrust for level flight are the backend's choice to trim).
INITIAL_FIELDS: tuple[str, ...] = (*STATE_FIELDS[:6], "fuel_kg")


class Divergence(enum.IntEnum):
    """Why a backend flagged an aircraft; 0 means healthy.

    A flagged aircraft's state values are not to be trusted (they are replaced by the
    last finite values); the env ends its episode with :attr:`reason`: ``ground`` for
    :attr:`GROUND`, ``diverged`` for every other code, and keeps the code's name as the
    finer ``termination_detail``. Every backend flags hitting the ground (altitude below
    0 m) as :attr:`GROUND` and checks it before the envelope limits.
    """

    OK = 0
    NON_FINITE = 1  #: NaN or inf appeared in the state, or a command was not finite
    AIRSPEED = 2  #: airspeed left [airspeed_min_mps, airspeed_max_mps]
    FLIGHT_PATH = 3  #: |flight-path angle| exceeded the model's limit
    GROUND = 4  #: altitude below ground level (0 m)
    OVERLOAD = 5  #: measured load factor outside the structural limits
    SIM_ERROR = 6  #: the simulator itself failed (e.g. JSBSim run() returned False)

    @property
    def reason(self) -> Reason:
        """The episode's termination reason for this code (:data:`Reason.RUNNING` for ``OK``)."""
        if self is Divergence.OK:
            return Reason.RUNNING
        return Reason.GROUND if self is Divergence.GROUND else Reason.DIVERGED

    @property
    def detail(self) -> str:
        """The code's name as the env's ``termination_detail`` (``""`` for ``OK``)."""
        return "" if self is Divergence.OK else self.name.lower()


@dataclass
class BackendState:
    """Named state of n aircraft, SI units; one float64 array of shape (n,) per field."""

    fields: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f"unknown state field {name!r}; known fields: {', '.join(STATE_FIELDS)}") from None


class DynamicsBackend(abc.ABC):
    """Steps ``n`` aircraft by one agent step of ``agent_dt_s`` seconds.

    Subclasses set :attr:`name` and register themselves in
    :data:`harness.dynamics.BACKENDS`.
    """

    name: ClassVar[str] = "abstract"

    def __init__(self, n: int, agent_dt_s: float) -> None:
        if int(n) < 1:
            raise ValueError(f"number of aircraft n={n!r} must be >= 1")
        if not agent_dt_s > 0:
            raise ValueError(f"agent_dt_s={agent_dt_s!r} must be > 0 seconds")
        self.n = int(n)
        self.agent_dt_s = float(agent_dt_s)

    @abc.abstractmethod
    def reset(self, index: np.ndarray, initial: Mapping[str, np.ndarray]) -> None:
        """Re-initialise the aircraft at ``index`` (int array) from ``initial``.

        ``initial`` maps every name in :data:`INITIAL_FIELDS` to an array of
        ``len(index)`` values. The backend trims the aircraft for steady level flight
        (bank 0, load factor 1, thrust equal to drag) at that state.
        """

    @abc.abstractmethod
    def step(self, thrust_n: np.ndarray, bank_rad: np.ndarray, load_factor: np.ndarray) -> np.ndarray:
        """Advance all ``n`` aircraft by ``agent_dt_s`` under the held commands.

        Commands are (n,) float arrays. Returns the (n,) int8 array of
        :class:`Divergence` codes for this step (0 for healthy aircraft). Aircraft that
        were already diverged stay frozen until reset.
        """

    @abc.abstractmethod
    def get(self, name: str) -> np.ndarray:
        """Current values (n,) of one named state field from :data:`STATE_FIELDS`."""

    def state(self) -> BackendState:
        """All named fields (copies), for logging and tests."""
        return BackendState({k: np.array(self.get(k), dtype=np.float64) for k in STATE_FIELDS})

    def close(self) -> None:
        """Release simulator resources (no-op by default)."""
