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
29     fuel / a full tank (``initial_fuel_kg``)                       -      [0, 1]
=====  ===========================================================  =====  ======

Two modes without the jump at 180 degrees (``docs/assumptions.md``, "ECV without a jump"):
on the upper half circle, a goal just behind-left (``rel_az = -179 deg``) and just
behind-right (``+179 deg``) land at opposite ends, ``(1, 0)`` and ``(-1, 0)``, exactly where
round trips put the next goal. For the two angles whose natural range is the whole circle
(heading and goal azimuth) these modes use the point ``(cos a, sin a)`` on the full unit
circle instead (continuous everywhere); the three half-range angles (bank, flight-path
angle, goal elevation) keep the upper half circle, where ``theta = a + pi/2`` is continuous.

* ``ecv_circle`` (26 values): the ``paper`` layout with that change (indices 2-3 and
  22-23 become ``(cos psi, sin psi)`` and ``(cos rel_az, sin rel_az)``; rel_az = 0 is
  ``(1, 0)``, a goal to the right has ``sin > 0``). ECV only, like the paper.
* ``extended`` (31 values): ``ecv_circle`` + the four ``full`` extras (26-29) + index 30,
  altitude above the ground / ``ALT_SCALE_M`` (15 km), clipped to [0, 1]: without it the
  agent cannot tell a goal 3 km above the ground from one 9 km up, and flies into the
  ground chasing low goals.
* ``extended_fence`` (34 values): ``extended`` + indices 31-33, the distance along the
  heading, 90 deg left and 90 deg right of it to the side walls of the world box (the
  geofence; leaving it ends the episode with -10, paper 3.5), each / ``FENCE_SCALE_M``
  (50 km) clipped to [0, 1]. The ECV has no position, so an agent turning 180 deg at a goal
  next to the wall cannot know the wall is there; with these it can. Used by
  ``curriculum/full.toml``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

N_DIST_BINS = 16
DIST_BIN0_M = 1000.0  #: centre of the first distance bin
DIST_BIN_LOG2_STEP = 0.5  #: bins are this many octaves apart
ALT_SCALE_M = 15_000.0  #: altitude normaliser of the ``extended`` modes (index 30)
FENCE_SCALE_M = 50_000.0  #: wall-distance normaliser of ``extended_fence`` (indices 31-33)
OBS_DIM = {"paper": 26, "full": 30, "ecv_circle": 26, "extended": 31, "extended_fence": 34}
OBS_MODES = tuple(OBS_DIM)
#: Integer code of each mode inside the numba encoder.
MODE_CODE = {"paper": 0, "full": 1, "ecv_circle": 2, "extended": 3, "extended_fence": 4}


def observation_bounds(mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-index (low, high) of the observation space of ``mode``."""
    dim = OBS_DIM[mode]
    low, high = np.zeros(dim, np.float32), np.ones(dim, np.float32)
    for start in (0, 2, 4, 22, 24):  # cosine components of the half-circle encodings
        low[start] = -1.0
    if MODE_CODE[mode] >= 2:  # full-circle heading and goal azimuth: sines in [-1, 1] too
        low[3] = low[23] = -1.0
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


@numba.njit(cache=True, inline="always")
def wall_distance_m(north_m, east_m, direction_rad, box):
    """Distance from (north, east) along ``direction_rad`` to the side walls of ``box`` (0 outside it).

    ``box`` = (north_min, north_max, east_min, east_max, ...) as ``WorldBox.as_array()``.
    """
    if not (box[0] <= north_m <= box[1] and box[2] <= east_m <= box[3]):
        return 0.0
    best = 1e12
    c, s = math.cos(direction_rad), math.sin(direction_rad)
    if c > 1e-12:
        best = min(best, (box[1] - north_m) / c)
    elif c < -1e-12:
        best = min(best, (box[0] - north_m) / c)
    if s > 1e-12:
        best = min(best, (box[3] - east_m) / s)
    elif s < -1e-12:
        best = min(best, (box[2] - east_m) / s)
    return best


@numba.njit(cache=True)
def encode_one(
    out, bank, psi, gam, dn, de, dh, mode, thrust_frac, nz_frac, v_frac, fuel_frac, alt_m, north_m, east_m, box
):
    """Write one aircraft's observation into ``out`` (float32 row). d* = goal - aircraft, metres.

    ``mode`` is :data:`MODE_CODE` of the observation mode; ``alt_m`` is only read by the
    ``extended`` modes, the position and the world ``box`` only by ``extended_fence``.
    """
    half_pi = 0.5 * math.pi
    circle = mode >= 2
    _half_circle(out, 0, bank, -half_pi, half_pi)
    if circle:
        out[2] = math.cos(psi)
        out[3] = math.sin(psi)
    else:
        _half_circle(out, 2, psi, -math.pi, math.pi)
    _half_circle(out, 4, gam, -half_pi, half_pi)
    horiz = math.sqrt(dn * dn + de * de)
    dist = math.sqrt(horiz * horiz + dh * dh)
    _two_hot(out, 6, dist)
    rel_az = math.atan2(de, dn) - psi
    rel_az = (rel_az + math.pi) % (2.0 * math.pi) - math.pi
    if circle:
        out[22] = math.cos(rel_az)
        out[23] = math.sin(rel_az)
    else:
        # goal dead ahead (rel_az = 0) at the top of the half circle: map [-pi, pi] -> [0, pi]
        _half_circle(out, 22, rel_az, -math.pi, math.pi)
    _half_circle(out, 24, math.atan2(dh, horiz), -half_pi, half_pi)
    if mode == 1 or mode >= 3:
        out[26] = min(max(thrust_frac, 0.0), 1.0)
        out[27] = min(max(nz_frac, 0.0), 1.0)
        out[28] = min(max(v_frac, 0.0), 1.0)
        out[29] = min(max(fuel_frac, 0.0), 1.0)
    if mode >= 3:
        out[30] = min(max(alt_m / ALT_SCALE_M, 0.0), 1.0)
    if mode == 4:
        for j, off in ((31, 0.0), (32, -half_pi), (33, half_pi)):
            out[j] = min(wall_distance_m(north_m, east_m, psi + off, box) / FENCE_SCALE_M, 1.0)
