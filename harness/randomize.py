"""Per-episode domain randomisation of the point-mass env (``[env.randomize]``, :class:`Randomization`).

With ``enabled = true`` every aircraft draws, at each of its resets, from the env's own mission
generator (the VecEnv's env i generator seeded ``seed + i``, the single env's ``np_random``):

* a steady wind: speed uniform in ``wind_mps`` (m/s), "from" direction uniform in
  ``wind_from_deg`` (degrees clockwise from north, meteorological as :class:`Disturbance`);
* a Dryden turbulence level from ``turbulence`` with ``turbulence_probabilities`` (the
  MIL-F-8785C model of :mod:`harness.disturbance`);
* the twin's spread, multiplicative factors uniform in their ranges: the bank and load-factor
  response time constants of the lagged twin (``[pointmass.twin]``), the zero-lift drag
  coefficient ``cd0``, the induced-drag factor ``induced_drag_k`` and the sea-level maximum
  thrust ``thrust_max_sl_n`` of the aircraft file;
* with ``reseed_turbulence`` (default) a fresh seed for the aircraft's turbulence stream.

Every reset draws the same numbers (eight uniforms, then one 63-bit seed) whatever the ranges,
so changing a range never shifts the rest of a run's random stream; the mission is drawn first,
so with randomisation on a seed's missions after the first differ from the calm run's.
Disabled (the default) nothing is drawn and the env runs exactly its calm code path.

The shear, its reference altitude and the seed of ``[env.disturbance]`` still apply; its own
``wind_mps``, ``wind_from_deg`` and ``turbulence`` must stay calm (the draws replace them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from harness.config import require
from harness.disturbance import TURBULENCE_LEVELS, TurbulenceLevel

#: Uniforms drawn per aircraft and reset (columns of :meth:`Randomization.draw`'s input).
N_UNIFORMS = 8
#: Upper bound (exclusive) of the turbulence-stream seeds drawn at reset.
SEED_BOUND = 2**63
#: Multiplicative ranges and what they scale (for messages and docs).
SCALE_FIELDS: dict[str, str] = {
    "bank_time_constant_scale": "the lagged twin's bank_time_constant_s",
    "load_factor_time_constant_scale": "the lagged twin's load_factor_time_constant_s",
    "cd0_scale": "the aircraft's cd0",
    "induced_drag_scale": "the aircraft's induced_drag_k",
    "thrust_scale": "the aircraft's thrust_max_sl_n",
}


class EpisodeParameters(NamedTuple):
    """Drawn per-episode values of k aircraft, (k,) arrays; ``turbulence`` indexes :data:`TURBULENCE_LEVELS`."""

    wind_mps: np.ndarray  #: steady wind speed (m/s) at the disturbance's shear reference altitude
    wind_from_deg: np.ndarray  #: direction the wind blows from (deg clockwise from north)
    turbulence: np.ndarray  #: int64 index into TURBULENCE_LEVELS (0 = none)
    bank_time_constant_scale: np.ndarray  #: factor on the twin's bank response time constant
    load_factor_time_constant_scale: np.ndarray  #: factor on the twin's load-factor response time constant
    cd0_scale: np.ndarray  #: factor on the zero-lift drag coefficient
    induced_drag_scale: np.ndarray  #: factor on the induced-drag factor k
    thrust_scale: np.ndarray  #: factor on the sea-level maximum thrust

    @classmethod
    def nominal(cls, n: int) -> "EpisodeParameters":
        """Calm air and the aircraft file's values for ``n`` aircraft (before their first draw)."""
        z, one = np.zeros(n), np.ones(n)
        return cls(z.copy(), z.copy(), np.zeros(n, np.int64), one.copy(), one.copy(), one.copy(), one.copy(), one)

    def turbulence_labels(self) -> list[str]:
        """``turbulence`` as level names (``none``, ``light``, ...)."""
        return [TURBULENCE_LEVELS[k] for k in self.turbulence.tolist()]

    def rows(self) -> list[dict]:
        """One ``{field: value}`` dict per aircraft, turbulence as its level name (info / episodes.csv)."""
        cols = [self.turbulence_labels() if f == "turbulence" else getattr(self, f).tolist() for f in self._fields]
        return [dict(zip(self._fields, vals)) for vals in zip(*cols)]


#: The info keys / episodes.csv columns of a randomised env, in order.
EPISODE_PARAMETER_COLUMNS: tuple[str, ...] = EpisodeParameters._fields


def _range_ok(r: tuple[float, ...], lo: float, hi: float) -> bool:
    return len(r) == 2 and lo <= r[0] <= r[1] <= hi


@dataclass(frozen=True)
class Randomization:
    """Per-episode, per-aircraft draws of wind, turbulence and twin spread (see the module docstring).

    TOML (a training config's ``[env.randomize]``; ``curriculum/full_robust.toml``)::

        enabled = true
        wind_mps = [0.0, 15.0]                      # uniform speed (m/s)
        wind_from_deg = [0.0, 360.0]                # uniform direction (deg)
        turbulence = ["none", "light", "moderate"]  # levels ...
        turbulence_probabilities = [0.4, 0.3, 0.3]  # ... and their probabilities (sum 1)
        bank_time_constant_scale = [0.7, 1.3]       # multiplicative, uniform (needs twin = "lagged")
        load_factor_time_constant_scale = [0.7, 1.3]
        cd0_scale = [0.8, 1.2]
        induced_drag_scale = [0.8, 1.2]
        thrust_scale = [0.8, 1.2]
    """

    enabled: bool = False  #: off (default): no draws, the env's calm/fixed code path unchanged
    wind_mps: tuple[float, float] = (0.0, 0.0)  #: steady wind speed range (m/s), uniform
    wind_from_deg: tuple[float, float] = (0.0, 360.0)  #: wind "from" direction range (deg), uniform
    turbulence: tuple[TurbulenceLevel, ...] = ("none",)  #: Dryden levels to draw from
    turbulence_probabilities: tuple[float, ...] = (1.0,)  #: probability of each level (sum 1)
    bank_time_constant_scale: tuple[float, float] = (1.0, 1.0)  #: factor range on the twin's bank lag
    load_factor_time_constant_scale: tuple[float, float] = (1.0, 1.0)  #: factor range on the twin's n lag
    cd0_scale: tuple[float, float] = (1.0, 1.0)  #: factor range on cd0
    induced_drag_scale: tuple[float, float] = (1.0, 1.0)  #: factor range on induced_drag_k
    thrust_scale: tuple[float, float] = (1.0, 1.0)  #: factor range on thrust_max_sl_n
    reseed_turbulence: bool = True  #: each episode restarts the aircraft's Dryden stream from a drawn seed

    def validate(self) -> None:
        w = "randomize"
        require(
            _range_ok(self.wind_mps, 0.0, 100.0),
            f"{w}.wind_mps={list(self.wind_mps)} must be [lo, hi] with 0 <= lo <= hi <= 100 m/s",
        )
        require(
            _range_ok(self.wind_from_deg, -360.0, 360.0),
            f"{w}.wind_from_deg={list(self.wind_from_deg)} must be [lo, hi] with -360 <= lo <= hi <= 360 degrees",
        )
        levels, probs = self.turbulence, self.turbulence_probabilities
        require(
            len(levels) >= 1 and len(set(levels)) == len(levels) and all(lv in TURBULENCE_LEVELS for lv in levels),
            f"{w}.turbulence={list(levels)} must list distinct levels from {list(TURBULENCE_LEVELS)}",
        )
        require(
            len(probs) == len(levels) and all(p >= 0 for p in probs) and abs(sum(probs) - 1.0) <= 1e-6,
            f"{w}.turbulence_probabilities={list(probs)} must give one probability >= 0 per level of "
            f"turbulence={list(levels)}, summing to 1",
        )
        for name, what in SCALE_FIELDS.items():
            r = getattr(self, name)
            require(
                _range_ok(r, 0.0, 10.0) and r[0] > 0.0,
                f"{w}.{name}={list(r)} must be [lo, hi] with 0 < lo <= hi <= 10 (a factor on {what})",
            )

    @property
    def spreads_twin_lags(self) -> bool:
        """A bank or load-factor time-constant range other than [1, 1] (needs the lagged twin)."""
        return self.bank_time_constant_scale != (1.0, 1.0) or self.load_factor_time_constant_scale != (1.0, 1.0)

    def draw(self, uniforms: np.ndarray) -> EpisodeParameters:
        """Map (k, :data:`N_UNIFORMS`) uniforms in [0, 1) to the episode values of k aircraft (vectorised).

        Ranges map as ``lo + (hi - lo) u`` (a zero-width range gives exactly ``lo``); the level is
        the first whose cumulative probability exceeds its uniform.
        """
        u = np.asarray(uniforms, dtype=np.float64)
        if u.ndim != 2 or u.shape[1] != N_UNIFORMS:
            raise ValueError(f"uniforms of shape {u.shape} must be (k, {N_UNIFORMS})")

        def span(r: tuple[float, float], col: int) -> np.ndarray:
            return r[0] + (r[1] - r[0]) * u[:, col]

        cum = np.cumsum(np.asarray(self.turbulence_probabilities, dtype=np.float64))
        cum /= cum[-1]
        pick = np.minimum(np.searchsorted(cum, u[:, 2], side="right"), len(cum) - 1)
        level_index = np.array([TURBULENCE_LEVELS.index(lv) for lv in self.turbulence], dtype=np.int64)
        return EpisodeParameters(
            span(self.wind_mps, 0),
            span(self.wind_from_deg, 1),
            level_index[pick],
            span(self.bank_time_constant_scale, 3),
            span(self.load_factor_time_constant_scale, 4),
            span(self.cd0_scale, 5),
            span(self.induced_drag_scale, 6),
            span(self.thrust_scale, 7),
        )

    def draw_from(self, rngs: Sequence[np.random.Generator]) -> tuple[EpisodeParameters, np.ndarray]:
        """One aircraft per generator: its episode values and its turbulence-stream seed (int64 array).

        Each generator gives :data:`N_UNIFORMS` uniforms, then one seed below :data:`SEED_BOUND`.
        """
        k = len(rngs)
        u = np.empty((k, N_UNIFORMS))
        seeds = np.empty(k, np.int64)
        for j, g in enumerate(rngs):
            u[j] = g.random(N_UNIFORMS)
            seeds[j] = g.integers(0, SEED_BOUND)
        return self.draw(u), seeds


def wind_unit_vectors(wind_from_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(north, east) unit vectors the winds blow *towards*, computed exactly as :meth:`Disturbance.unit_vector`.

    Python's ``math`` (not numpy's vectorised trigonometry, which may differ in the last bit), so a
    drawn direction equal to a fixed disturbance's gives the same wind, bit for bit.
    """
    rad = [math.radians(d) for d in np.asarray(wind_from_deg, dtype=np.float64).tolist()]
    return np.array([-math.cos(a) for a in rad]), np.array([-math.sin(a) for a in rad])


OFF = Randomization()

__all__ = [
    "EPISODE_PARAMETER_COLUMNS",
    "EpisodeParameters",
    "N_UNIFORMS",
    "OFF",
    "Randomization",
    "SCALE_FIELDS",
    "SEED_BOUND",
    "wind_unit_vectors",
]
