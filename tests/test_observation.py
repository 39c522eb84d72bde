"""Observation modes: the paper's half-circle ECV jumps at 180 deg; ``ecv_circle``/``extended`` do not."""

import math

import numpy as np
import pytest

from harness.envs.missions import WorldBox
from harness.envs.observation import MODE_CODE, OBS_DIM, encode_one, observation_bounds, wall_distance_m

BOX = WorldBox().as_array()


def _obs(
    mode: str,
    rel_az_deg: float,
    alt_m: float = 5000.0,
    psi: float = 0.3,
    north_m: float = 20_000.0,
    east_m: float = 0.0,
) -> np.ndarray:
    out = np.zeros(OBS_DIM[mode], np.float32)
    a = psi + math.radians(rel_az_deg)
    d = 20_000.0
    encode_one(
        out,
        0.1,
        psi,
        0.05,
        d * math.cos(a),
        d * math.sin(a),
        500.0,
        MODE_CODE[mode],
        0.5,
        0.25,
        0.4,
        0.9,
        alt_m,
        north_m,
        east_m,
        BOX,
    )
    return out


def test_paper_half_circle_jumps_behind_the_aircraft():
    left, right = _obs("paper", -179.5), _obs("paper", 179.5)
    assert np.abs(left[22:24] - right[22:24]).max() > 1.9, "paper ECV: behind-left and behind-right are far apart"


@pytest.mark.parametrize("mode", ["ecv_circle", "extended", "extended_fence"])
def test_circle_modes_are_continuous_at_180_and_tell_left_from_right(mode):
    left, right = _obs(mode, -179.5), _obs(mode, 179.5)
    assert np.abs(left - right).max() < 0.02, "no jump behind the aircraft"
    assert _obs(mode, 30.0)[23] > 0 > _obs(mode, -30.0)[23], "goal to the right has sin(rel_az) > 0"
    assert _obs(mode, 0.0)[22] == pytest.approx(1.0)
    np.testing.assert_allclose(_obs(mode, 0.0)[2:4], [math.cos(0.3), math.sin(0.3)], rtol=1e-6)


def test_extended_adds_the_altitude_and_keeps_the_full_extras():
    low, high = _obs("extended", 10.0, alt_m=3000.0), _obs("extended", 10.0, alt_m=9000.0)
    assert low[30] == pytest.approx(0.2) and high[30] == pytest.approx(0.6)
    np.testing.assert_allclose(low[26:30], [0.5, 0.25, 0.4, 0.9])
    np.testing.assert_allclose(_obs("full", 10.0)[26:30], low[26:30])


@pytest.mark.parametrize("mode", list(OBS_DIM))
def test_every_mode_stays_inside_its_bounds(mode):
    lo, hi = observation_bounds(mode)
    for az in np.linspace(-180, 180, 37):
        o = _obs(mode, float(az), alt_m=20_000.0)
        assert np.all(o >= lo - 1e-6) and np.all(o <= hi + 1e-6), (mode, az)


def test_fence_distances_ahead_left_right():
    """extended_fence: wall distances along the heading and 90 deg either side, / 50 km."""
    # heading north from (20 km N, 10 km E): north wall 180 km ahead (clipped to 1), west wall 60 km
    # to the left (clipped), east wall 40 km to the right
    o = _obs("extended_fence", 0.0, psi=0.0, north_m=20_000.0, east_m=10_000.0)
    np.testing.assert_allclose(o[31:34], [1.0, 1.0, 0.8], rtol=1e-6)
    # heading east: the east wall 40 km ahead, north wall far left... no: left of east is north
    o = _obs("extended_fence", 0.0, psi=math.pi / 2, north_m=20_000.0, east_m=10_000.0)
    np.testing.assert_allclose(o[31:34], [0.8, 1.0, 0.4], rtol=1e-6)
    np.testing.assert_allclose(o[:31], _obs("extended", 0.0, psi=math.pi / 2)[:31])
    assert wall_distance_m(-5.0, 0.0, 0.0, BOX) == 0.0, "outside the box: no distance"
    assert wall_distance_m(100_000.0, 0.0, math.radians(45), BOX) == pytest.approx(50_000 * math.sqrt(2))
