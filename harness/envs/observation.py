"""Observation encodings: the paper's ECV state (``paper``) and ``full`` (ECV + command state).

The paper (section 3.3, after its ref. [1]) builds the state ``[S_UAV, S_goal]`` with an
"efficient coordinate vector" (ECV): coordinates as one-hot vectors, angles as points on
the upper half of a circle, no absolute position. Its text is loose; this is the exact
interpretation used here:

* **Angles -> upper half circle.** An angle ``a`` with natural range ``[lo, hi]`` maps to
  ``theta = pi (a - lo) / (hi - lo)`` in ``[0, pi]`` and is encoded as
  ``(cos theta, sin theta)``; ``sin theta >= 0`` so the point lies on the upper half of
  the unit circle. Ranges: bank ``[-pi/2, pi/2]``, heading ``[-pi, pi]``, flight-path
  angle ``[-pi/2, pi/2]``, goal azimuth relative to the heading ``[-pi, pi]`` (goal dead
  ahead maps to the top of the circle), goal elevation ``[-pi/2, pi/2]``.
* **Distance -> one-hot.** The distance to the active goal is a "two-hot" vector over
  ``N_DIST_BINS`` = 16 bins whose centres are log-spaced, ``1 km * 2^(k/2)`` for k = 0..15
  (1 km ... 181 km): the weight is split linearly (in log2 distance) between the two
  neighbouring centres, so the vector is one-hot at a centre, sums to 1, and moves
  continuously; distances beyond the ends saturate in the end bins.
* **Angle to the goal** is two angles: azimuth relative to the heading and elevation.

``paper`` mode (26 values):

=====  =====================================  =====  ==========
index  meaning                                unit   range
=====  =====================================  =====  ==========
0-1    bank angle phi (cos, sin)              -      [-1,1],[0,1]
2-3    heading psi (cos, sin)                 -      [-1,1],[0,1]
4-5    flight-path angle gamma (cos, sin)     -      [-1,1],[0,1]
6-21   distance to active goal, two-hot       -      [0, 1]
22-23  goal azimuth rel. heading (cos, sin)   -      [-1,1],[0,1]
24-25  goal elevation angle (cos, sin)        -      [-1,1],[0,1]
=====  =====================================  =====  ==========

``full`` mode appends what incremental controls need (30 values):

=====  ===========================================================  =====  ======
26     held thrust command / thrust_max_n                            -      [0, 1]
27     held load factor (n - n_min) / (n_max - n_min)                -      [0, 1]
28     airspeed (V - V_min) / (V_max - V_min) of the aircraft file   -      [0, 1]
29     fuel / initial fuel of the episode                            -      [0, 1]
=====  ===========================================================  =====  ======
"""

from __future__ import annotations

import math

import numba
import numpy as np

N_DIST_BINS = 16
DIST_BIN0_M = 1000.0  #: centre of the first distance bin
DIST_BIN_LOG2_STEP = 0.5  #: bins are this many octaves apart
OBS_DIM = {"paper": 26, "full": 30}
OBS_MODES = tuple(OBS_DIM)


def observation_bounds(mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-index (low, high) of the observation space of ``mode``."""
    dim = OBS_DIM[mode]
    low, high = np.zeros(dim, np.float32), np.ones(dim, np.float32)
    for start in (0, 2, 4, 22, 24):  # cosine components of the half-circle encodings
        low[start] = -1.0
    return low, high


@numba.njit(cache=True, inline="always")
def _half_circle(out, j, a, lo, hi):
    th = math.pi * (min(max(a, lo), hi) - lo) / (hi - lo)
    out[j] = math.cos(th)
    out[j + 1] = math.sin(th)


@numba.njit(cache=True, inline="always")
def _two_hot(out, j, d):
    x = (math.log2(max(d, 1e-3) / DIST_BIN0_M)) / DIST_BIN_LOG2_STEP
    for k in range(N_DIST_BINS):
        out[j + k] = 0.0
    if x <= 0.0:
        out[j] = 1.0
    elif x >= N_DIST_BINS - 1:
        out[j + N_DIST_BINS - 1] = 1.0
    else:
        k = int(math.floor(x))
        f = x - k
        out[j + k] = 1.0 - f
        out[j + k + 1] = f


@numba.njit(cache=True)
def encode_one(out, bank, psi, gam, dn, de, dh, full, thrust_frac, nz_frac, v_frac, fuel_frac):
    """Write one aircraft's observation into ``out`` (float32 row). d* = goal - aircraft, metres."""
    half_pi = 0.5 * math.pi
    _half_circle(out, 0, bank, -half_pi, half_pi)
    _half_circle(out, 2, psi, -math.pi, math.pi)
    _half_circle(out, 4, gam, -half_pi, half_pi)
    horiz = math.sqrt(dn * dn + de * de)
    dist = math.sqrt(horiz * horiz + dh * dh)
    _two_hot(out, 6, dist)
    rel_az = math.atan2(de, dn) - psi
    rel_az = (rel_az + math.pi) % (2.0 * math.pi) - math.pi
    # goal dead ahead (rel_az = 0) at the top of the half circle: map [-pi, pi] -> [0, pi]
    _half_circle(out, 22, rel_az, -math.pi, math.pi)
    _half_circle(out, 24, math.atan2(dh, horiz), -half_pi, half_pi)
    if full:
        out[26] = min(max(thrust_frac, 0.0), 1.0)
        out[27] = min(max(nz_frac, 0.0), 1.0)
        out[28] = min(max(v_frac, 0.0), 1.0)
        out[29] = min(max(fuel_frac, 0.0), 1.0)
