"""International Standard Atmosphere (ISA, ICAO Doc 7488), 0-32 km, SI units.

Layers: troposphere (lapse -6.5 K/km to 11 km), tropopause (isothermal to 20 km),
lower stratosphere (+1.0 K/km to 32 km). Above 32 km the 32 km values are extended
isothermally (the world box tops out at 30 km). The scalar kernels are numba-compiled so
the point-mass integrator can call them per aircraft; :func:`isa` is the numpy front end.
"""

from __future__ import annotations

import math

import numba
import numpy as np

G0_MPS2 = 9.80665  #: standard gravity
R_AIR_J_PER_KG_K = 287.05287  #: specific gas constant of dry air
GAMMA_AIR = 1.4  #: ratio of specific heats
T0_K = 288.15  #: sea-level temperature
P0_PA = 101_325.0  #: sea-level pressure
RHO0_KGPM3 = P0_PA / (R_AIR_J_PER_KG_K * T0_K)  #: sea-level density, 1.225 kg/m^3

_T11_K = 216.65
_P11_PA = P0_PA * (_T11_K / T0_K) ** (G0_MPS2 / (0.0065 * R_AIR_J_PER_KG_K))
_P20_PA = _P11_PA * math.exp(-G0_MPS2 * 9_000.0 / (R_AIR_J_PER_KG_K * _T11_K))
_T32_K = _T11_K + 12.0


@numba.njit(cache=True, fastmath=False)
def isa_temperature_pressure(altitude_m: float) -> tuple[float, float]:
    """(temperature_K, pressure_Pa) at geopotential altitude ``altitude_m`` (clamped at 0 m)."""
    h = max(altitude_m, 0.0)
    if h <= 11_000.0:
        t = T0_K - 0.0065 * h
        return t, P0_PA * (t / T0_K) ** (G0_MPS2 / (0.0065 * R_AIR_J_PER_KG_K))
    if h <= 20_000.0:
        return _T11_K, _P11_PA * math.exp(-G0_MPS2 * (h - 11_000.0) / (R_AIR_J_PER_KG_K * _T11_K))
    hh = min(h, 32_000.0)
    t = _T11_K + 0.001 * (hh - 20_000.0)
    p = _P20_PA * (t / _T11_K) ** (-G0_MPS2 / (0.001 * R_AIR_J_PER_KG_K))
    if h > 32_000.0:
        p *= math.exp(-G0_MPS2 * (h - 32_000.0) / (R_AIR_J_PER_KG_K * _T32_K))
    return t, p


@numba.njit(cache=True)
def isa_density_sound(altitude_m: float) -> tuple[float, float]:
    """(density_kgpm3, speed_of_sound_mps) at ``altitude_m``."""
    t, p = isa_temperature_pressure(altitude_m)
    return p / (R_AIR_J_PER_KG_K * t), math.sqrt(GAMMA_AIR * R_AIR_J_PER_KG_K * t)


def isa(altitude_m: np.ndarray | float) -> dict[str, np.ndarray]:
    """ISA temperature_K, pressure_Pa, density_kgpm3 and speed_of_sound_mps at ``altitude_m``."""
    h = np.atleast_1d(np.asarray(altitude_m, dtype=np.float64))
    tp = np.array([isa_temperature_pressure(float(x)) for x in h]).reshape(-1, 2)
    t, p = tp[:, 0], tp[:, 1]
    return {
        "temperature_K": t,
        "pressure_Pa": p,
        "density_kgpm3": p / (R_AIR_J_PER_KG_K * t),
        "speed_of_sound_mps": np.sqrt(GAMMA_AIR * R_AIR_J_PER_KG_K * t),
    }
