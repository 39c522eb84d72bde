"""Wilson and Newcombe intervals against published values (to 1e-4, the tables' precision)."""

import numpy as np
import pytest

from harness.stats import newcombe_interval, proportion, wilson_interval, z_value

# (successes, trials, low, high). The first four are Newcombe (1998), Stat. Med. 17:857,
# Table II, method 3 (Wilson score, no continuity correction). The last four are the
# commonly tabulated Wilson 95% intervals for these counts.
WILSON = [
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0000, 0.1611),
    (1, 29, 0.0061, 0.1718),
    (0, 10, 0.0000, 0.2775),
    (10, 10, 0.7225, 1.0000),
    (5, 10, 0.2366, 0.7634),
    (81, 100, 0.7222, 0.8749),
]

# (s_a, n_a, s_b, n_b, low, high) for p_a - p_b: Newcombe (1998), Stat. Med. 17:873,
# Table II, method 10 (score interval built from the two Wilson intervals).
NEWCOMBE = [
    (56, 70, 48, 80, 0.0524, 0.3339),
    (9, 10, 3, 10, 0.1705, 0.8090),
    (6, 7, 2, 7, 0.0582, 0.8062),
    (5, 56, 0, 29, -0.0381, 0.1926),
    (0, 10, 0, 20, -0.1611, 0.2775),
    (0, 10, 0, 10, -0.2775, 0.2775),
    (10, 10, 0, 20, 0.6791, 1.0000),
    (10, 10, 0, 10, 0.6075, 1.0000),
]


@pytest.mark.parametrize("s,n,low,high", WILSON)
def test_wilson_matches_published_values(s, n, low, high):
    lo, hi = wilson_interval(s, n)
    assert isinstance(lo, float) and isinstance(hi, float)
    assert lo == pytest.approx(low, abs=1e-4)
    assert hi == pytest.approx(high, abs=1e-4)


def test_wilson_is_vectorised_and_matches_scalars():
    s = np.array([w[0] for w in WILSON])
    n = np.array([w[1] for w in WILSON])
    lo, hi = wilson_interval(s, n)
    assert lo.shape == hi.shape == s.shape
    for i, (si, ni, *_rest) in enumerate(WILSON):
        assert (lo[i], hi[i]) == pytest.approx(wilson_interval(int(si), int(ni)))
    lo2, hi2 = wilson_interval(s.reshape(2, 4), n.reshape(2, 4))
    assert lo2.shape == (2, 4) and np.allclose(lo2.ravel(), lo)


def test_wilson_edges_and_errors():
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    lo, hi = wilson_interval(np.array([0, 3]), np.array([0, 4]))
    assert np.isnan(lo[0]) and np.isnan(hi[0]) and not np.isnan(lo[1])
    assert np.isnan(proportion(0, 0)) and proportion(3, 4) == 0.75
    assert z_value(0.95) == pytest.approx(1.959964, abs=1e-6)
    wide, narrow = wilson_interval(5, 10, 0.99), wilson_interval(5, 10, 0.90)
    assert wide[0] < narrow[0] and wide[1] > narrow[1]
    with pytest.raises(ValueError, match="successes <= trials"):
        wilson_interval(11, 10)
    with pytest.raises(ValueError, match="confidence"):
        wilson_interval(1, 10, confidence=95)


@pytest.mark.parametrize("sa,na,sb,nb,low,high", NEWCOMBE)
def test_newcombe_difference_matches_published_values(sa, na, sb, nb, low, high):
    d, lo, hi = newcombe_interval(sa, na, sb, nb)
    assert d == pytest.approx(sa / na - sb / nb)
    assert lo == pytest.approx(low, abs=1e-4)
    assert hi == pytest.approx(high, abs=1e-4)


def test_newcombe_vectorised_and_zero_trials():
    rows = np.array([r[:4] for r in NEWCOMBE])
    d, lo, hi = newcombe_interval(*rows.T)
    assert np.allclose(lo, [r[4] for r in NEWCOMBE], atol=1e-4)
    assert np.allclose(hi, [r[5] for r in NEWCOMBE], atol=1e-4)
    assert all(np.isnan(v) for v in newcombe_interval(0, 0, 1, 2))
