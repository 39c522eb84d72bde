"""Wind and turbulence: one config for both dynamics backends (:class:`Disturbance`).

A :class:`Disturbance` is a steady wind (speed, meteorological "from" direction, optional
linear shear with altitude) plus Dryden turbulence of MIL-F-8785C at a named level
(``none`` / ``light`` / ``moderate`` / ``severe``), with a seed. The default is calm air
(everything zero / ``none``): then no backend changes its behaviour in any way.

Conventions (both backends, ``docs/jsbsim.md`` section 8):

* The wind vector is the velocity of the air mass in the local north/east frame:
  ``wind_north = -speed cos(from)``, ``wind_east = -speed sin(from)`` (a wind *from* 270 deg
  blows towards the east). Its speed at altitude h is
  ``wind_mps + shear_mps_per_km (h - shear_reference_altitude_m) / 1000``; no vertical wind.
* Ground velocity = air-relative velocity + wind. Airspeed is air-relative; the backends'
  ``heading_rad`` and ``flight_path_rad`` are the ground-relative track and flight-path
  angles (JSBSim's ``flight-path/psi-gt-rad`` and ``gamma-rad``; in calm air they are the
  air-relative angles).
* Turbulence intensities and scale lengths follow MIL-F-8785C (the table and its sources in
  ``harness/data/turbulence/mil_f_8785c.toml``), as JSBSim's Milspec model does: three gust
  components u, v, w, each a first-order Gauss-Markov process of standard deviation sigma
  and correlation time ``L_u/V`` (u), ``L_u/(2V)`` (v) and ``L_w/(2V)`` (w) -- the Dryden
  spectra in the first-order form of MIL-STD-1797A that JSBSim implements (its ``ttMilspec``,
  Yeager 1998 eqs. 30-32; the half correlation time of v and w equals the integral time
  scale of the second-order Dryden lateral/vertical spectra). u and v lie in the horizontal
  plane rotated by the mean-wind azimuth exactly as in JSBSim (north = cos(psi_w) u +
  sin(psi_w) v, east = -sin(psi_w) u + cos(psi_w) v), w points down.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numba
import numpy as np
import tomllib

from harness.config import require
from harness.units import KT_TO_MPS, MPS_TO_FPS

#: Turbulence levels in increasing severity; ``none`` switches turbulence off.
TURBULENCE_LEVELS: tuple[str, ...] = ("none", "light", "moderate", "severe")
TurbulenceLevel = Literal["none", "light", "moderate", "severe"]

#: The MIL-F-8785C table shipped with the package.
TURBULENCE_TABLE_PATH = Path(__file__).resolve().parent / "data" / "turbulence" / "mil_f_8785c.toml"

#: Extra fields the backends report (``get``), SI: the total wind (steady + gust) and the gust alone.
WIND_FIELDS: tuple[str, ...] = (
    "wind_north_mps",
    "wind_east_mps",
    "wind_down_mps",
    "gust_north_mps",
    "gust_east_mps",
    "gust_down_mps",
)

#: JSBSim ``atmosphere/turb-type`` of its Milspec Dryden model (3; 4 is the Tustin discretisation).
JSBSIM_TURB_TYPE_MILSPEC = 3


@dataclass(frozen=True)
class TurbulenceTable:
    """The MIL-F-8785C numbers of ``mil_f_8785c.toml`` as arrays (ft, ft/s, as tabulated)."""

    altitudes_ft: np.ndarray  #: Figure 7 abscissa
    sigma_fps: dict[int, np.ndarray]  #: severity index -> sigma at altitudes_ft
    severity_index: dict[str, int]  #: level name -> Figure 7 curve
    wind_at_20ft_kt: dict[str, float]  #: level name -> W20 (low-altitude intensity)
    scale_length_ft: float  #: medium/high-altitude Dryden scale length
    low_altitude_max_ft: float
    high_altitude_min_ft: float
    source: str

    def sigma_row_fps(self, level: str) -> np.ndarray:
        """Figure-7 intensities (ft/s) of ``level`` at :attr:`altitudes_ft` (zeros for ``none``)."""
        if level == "none":
            return np.zeros_like(self.altitudes_ft)
        return self.sigma_fps[self.severity_index[level]]

    def wind_at_20ft_fps(self, level: str) -> float:
        """W20 of ``level`` in ft/s (0 for ``none``)."""
        return 0.0 if level == "none" else self.wind_at_20ft_kt[level] * KT_TO_MPS * MPS_TO_FPS


@functools.lru_cache(maxsize=1)
def turbulence_table() -> TurbulenceTable:
    """Load the MIL-F-8785C table (cached)."""
    with TURBULENCE_TABLE_PATH.open("rb") as f:
        d = tomllib.load(f)
    alt = np.array(d["altitudes_ft"], dtype=np.float64)
    sig = {int(k): np.array(v, dtype=np.float64) for k, v in d["sigma_fps"].items()}
    for k, row in sig.items():
        assert row.shape == alt.shape, f"{TURBULENCE_TABLE_PATH}: sigma_fps.{k} must have {alt.size} values"
    levels = d["levels"]
    return TurbulenceTable(
        alt,
        sig,
        {k: int(v["severity_index"]) for k, v in levels.items()},
        {k: float(v["wind_at_20ft_kt"]) for k, v in levels.items()},
        float(d["high_altitude_scale_length_ft"]),
        float(d["low_altitude_max_ft"]),
        float(d["high_altitude_min_ft"]),
        str(d["source"]),
    )


@numba.njit(cache=True)
def dryden_sigma_scale(
    altitude_m: float,
    alt_tab_ft: np.ndarray,
    sigma_tab_fps: np.ndarray,
    w20_fps: float,
    scale_length_ft: float,
    low_max_ft: float,
    high_min_ft: float,
) -> tuple[float, float, float, float]:
    """(sigma_u_mps, sigma_w_mps, L_u_m, L_w_m) of MIL-F-8785C at ``altitude_m`` (above ground).

    ``sigma_tab_fps`` is the level's Figure 7 row at ``alt_tab_ft``; ``w20_fps`` its wind at
    20 ft. sigma_v = sigma_u and L_v = L_u (the standard's isotropy). One numba function used
    by the point-mass kernel and by Python callers (:func:`dryden_parameters`).
    """
    h = max(altitude_m * 3.280839895013123, 10.0)  # ft, clipped at 10 ft as in the standard (and JSBSim)
    if h <= low_max_ft:
        f = 0.177 + 0.000823 * h
        l_w = h
        l_u = h / f**1.2
        sig_w = 0.1 * w20_fps
        sig_u = sig_w / f**0.4
    else:
        poe = np.interp(h, alt_tab_ft, sigma_tab_fps)
        if h < high_min_ft:
            frac = (h - low_max_ft) / (high_min_ft - low_max_ft)
            l_u = l_w = low_max_ft + frac * (scale_length_ft - low_max_ft)
            sig_u = sig_w = 0.1 * w20_fps + frac * (poe - 0.1 * w20_fps)
        else:
            l_u = l_w = scale_length_ft
            sig_u = sig_w = poe
    return sig_u * 0.3048, sig_w * 0.3048, l_u * 0.3048, l_w * 0.3048


def dryden_parameters(altitude_m: float, level: str) -> dict[str, float]:
    """Intensities (m/s), scale lengths (m) of ``level`` at ``altitude_m``; zeros for ``none``."""
    require(level in TURBULENCE_LEVELS, f"turbulence={level!r} is not a level; use one of {list(TURBULENCE_LEVELS)}")
    t = turbulence_table()
    su, sw, lu, lw = dryden_sigma_scale(
        float(altitude_m),
        t.altitudes_ft,
        t.sigma_row_fps(level),
        t.wind_at_20ft_fps(level),
        t.scale_length_ft,
        t.low_altitude_max_ft,
        t.high_altitude_min_ft,
    )
    return {"sigma_u_mps": su, "sigma_v_mps": su, "sigma_w_mps": sw, "L_u_m": lu, "L_v_m": lu, "L_w_m": lw}


def gust_correlation_times_s(altitude_m: float, airspeed_mps: float, level: str) -> tuple[float, float, float]:
    """Correlation times (s) of the u, v, w gust processes at this altitude and airspeed."""
    d = dryden_parameters(altitude_m, level)
    return d["L_u_m"] / airspeed_mps, d["L_u_m"] / (2.0 * airspeed_mps), d["L_w_m"] / (2.0 * airspeed_mps)


@dataclass(frozen=True)
class Disturbance:
    """Steady wind (with optional linear shear) and Dryden turbulence, for either backend.

    TOML (e.g. a curriculum's ``[env.disturbance]``)::

        wind_mps = 10.0          # steady wind speed at shear_reference_altitude_m
        wind_from_deg = 270.0    # meteorological: the direction it blows from (270 = from the west)
        shear_mps_per_km = 0.0   # speed change per km above the reference altitude
        turbulence = "moderate"  # none | light | moderate | severe (MIL-F-8785C)
        seed = 0                 # turbulence random streams (per aircraft, see the backends)
    """

    wind_mps: float = 0.0  #: steady wind speed (m/s) at the reference altitude
    wind_from_deg: float = 0.0  #: direction the wind blows from, degrees clockwise from north
    shear_mps_per_km: float = 0.0  #: linear shear: speed gain per km of altitude above the reference
    shear_reference_altitude_m: float = 5000.0  #: altitude where the speed is ``wind_mps`` (the default start)
    turbulence: TurbulenceLevel = "none"  #: MIL-F-8785C Dryden turbulence level
    seed: int = 0  #: seed of the per-aircraft turbulence streams

    def validate(self) -> None:
        require(
            self.wind_mps >= 0,
            f"disturbance.wind_mps={self.wind_mps} must be >= 0 m/s (give the direction with wind_from_deg)",
        )
        require(self.wind_mps <= 100, f"disturbance.wind_mps={self.wind_mps} is above 100 m/s; use a real wind speed")
        require(
            -360 <= self.wind_from_deg <= 360,
            f"disturbance.wind_from_deg={self.wind_from_deg} must lie in [-360, 360] degrees",
        )
        require(
            abs(self.shear_mps_per_km) <= 50,
            f"disturbance.shear_mps_per_km={self.shear_mps_per_km} must lie in [-50, 50] m/s per km",
        )
        require(
            self.turbulence in TURBULENCE_LEVELS,
            f"disturbance.turbulence={self.turbulence!r} is not a level; use one of {list(TURBULENCE_LEVELS)}",
        )
        require(0 <= self.seed < 2**63, f"disturbance.seed={self.seed} must lie in [0, 2^63)")

    @property
    def has_wind(self) -> bool:
        """A steady wind or shear is set."""
        return self.wind_mps != 0.0 or self.shear_mps_per_km != 0.0

    @property
    def has_turbulence(self) -> bool:
        return self.turbulence != "none"

    @property
    def active(self) -> bool:
        """Anything but calm air (the backends take their default code path when False)."""
        return self.has_wind or self.has_turbulence

    def unit_vector(self) -> tuple[float, float]:
        """(north, east) unit vector the wind blows *towards*."""
        a = math.radians(self.wind_from_deg)
        return -math.cos(a), -math.sin(a)

    def wind_speed_mps(self, altitude_m):
        """Steady wind speed at ``altitude_m`` (scalar or array); negative past a shear's zero."""
        return (
            self.wind_mps + self.shear_mps_per_km * (np.asarray(altitude_m) - self.shear_reference_altitude_m) / 1000.0
        )

    def wind_ned_mps(self, altitude_m) -> tuple[np.ndarray, np.ndarray]:
        """Steady (wind_north_mps, wind_east_mps) at ``altitude_m``."""
        un, ue = self.unit_vector()
        s = self.wind_speed_mps(altitude_m)
        return s * un, s * ue

    def kernel_params(self) -> tuple[float, float, float, float, float]:
        """(unit_north, unit_east, speed_mps, shear_per_m, reference_altitude_m) for the numba kernels."""
        un, ue = self.unit_vector()
        return (
            un,
            ue,
            float(self.wind_mps),
            float(self.shear_mps_per_km) / 1000.0,
            float(self.shear_reference_altitude_m),
        )

    def jsbsim_turbulence(self) -> tuple[int, int, float]:
        """(atmosphere/turb-type, .../milspec/severity, .../windspeed_at_20ft_AGL-fps) for JSBSim."""
        if not self.has_turbulence:
            return 0, 0, 0.0
        t = turbulence_table()
        return JSBSIM_TURB_TYPE_MILSPEC, t.severity_index[self.turbulence], t.wind_at_20ft_fps(self.turbulence)

    def columns(self) -> dict:
        """The trials-table columns of this disturbance: ``wind_mps``, ``wind_from_deg``, ``turbulence``."""
        return {
            "wind_mps": float(self.wind_mps),
            "wind_from_deg": float(self.wind_from_deg),
            "turbulence": self.turbulence,
        }


CALM = Disturbance()


def as_disturbance(value) -> Disturbance:
    """A :class:`Disturbance` from one, a mapping (validated like a TOML table) or None (calm)."""
    from harness.config import ConfigError, from_mapping

    if value is None:
        return CALM
    if isinstance(value, Disturbance):
        value.validate()
        return value
    if isinstance(value, dict):
        return from_mapping(Disturbance, value, where="disturbance")
    raise ConfigError(
        f"disturbance={value!r} must be a table of Disturbance fields "
        f"(wind_mps, wind_from_deg, shear_mps_per_km, turbulence, seed)"
    )


__all__ = [
    "CALM",
    "Disturbance",
    "TURBULENCE_LEVELS",
    "WIND_FIELDS",
    "TurbulenceTable",
    "as_disturbance",
    "dryden_parameters",
    "dryden_sigma_scale",
    "gust_correlation_times_s",
    "turbulence_table",
]
