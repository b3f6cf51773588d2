"""Wilson intervals and Kaplan–Meier survival against values worked out by hand."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evade.tournament.stats import (
    kaplan_meier,
    kaplan_meier_reference,
    median_survival,
    wilson_interval,
)


def test_wilson_eight_of_ten_by_hand():
    # p = 0.8, z² = 3.8416, 1 + z²/n = 1.38416
    # centre = (0.8 + 0.19208) / 1.38416 = 0.716738
    # half   = 1.96 · sqrt(0.016 + 0.009604) / 1.38416 = 1.96 · 0.160012 / 1.38416 = 0.226581
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.490157, abs=1e-6)
    assert hi == pytest.approx(0.943319, abs=1e-6)


def test_wilson_edges_by_hand():
    # k = 0: lo = 0, hi = (z²/n) / (1 + z²/n) = 0.38416 / 1.38416 = 0.277540
    assert wilson_interval(0, 10) == (0.0, pytest.approx(0.277540, abs=1e-6))
    # k = n mirrors it
    assert wilson_interval(10, 10) == (pytest.approx(1 - 0.277540, abs=1e-6), 1.0)
    # one of two: centre (0.5 + 0.9604) / 2.9208 = 1/2,
    # half = 1.96 · sqrt(0.125 + 0.2401) / 2.9208 = 1.96 · 0.604235 / 2.9208 = 0.405471
    lo, hi = wilson_interval(1, 2)
    assert lo + hi == pytest.approx(1.0)
    assert lo == pytest.approx(0.094529, abs=1e-6)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    # z = 1 (68 %) for 5 of 20: centre (0.25 + 0.025)/1.05, half sqrt(0.009375 + 0.000625)/1.05
    lo, hi = wilson_interval(5, 20, z=1.0)
    assert lo == pytest.approx((0.275 - 0.1) / 1.05)
    assert hi == pytest.approx((0.275 + 0.1) / 1.05)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 200), st.integers(1, 200))
def test_wilson_contains_the_estimate(k, n):
    k = min(k, n)
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


# durations and capture flags of six episodes (False: ended uncaught, censored):
#   t:        1     2     2     3     4     5
#   caught:   yes   yes   no    yes   no    yes
# at risk and captures at each capture time:
#   t=1: 6 at risk, 1 caught -> S = 5/6
#   t=2: 5 at risk (the one censored at 2 still counts), 1 caught -> S = 5/6 · 4/5 = 2/3
#   t=3: 3 at risk, 1 caught -> S = 2/3 · 2/3 = 4/9
#   t=4: censoring only -> S = 4/9
#   t=5: 1 at risk, 1 caught -> S = 0
DURATIONS = [1.0, 2.0, 2.0, 3.0, 4.0, 5.0]
CAUGHT = [True, True, False, True, False, True]
HAND = {1.0: 5 / 6, 2.0: 2 / 3, 3.0: 4 / 9, 4.0: 4 / 9, 5.0: 0.0}


@pytest.mark.parametrize("estimator", [kaplan_meier, kaplan_meier_reference])
def test_kaplan_meier_by_hand(estimator):
    km = estimator(DURATIONS, CAUGHT)
    assert km.n == 6 and km.events == 4
    assert km.times.tolist() == list(HAND)
    np.testing.assert_allclose(km.survival, list(HAND.values()), atol=1e-12)
    assert km.at(0.5) == 1.0
    assert km.at(2.5) == pytest.approx(2 / 3)
    assert km.at(3.0) == pytest.approx(4 / 9)  # right-continuous
    assert km.median == 3.0  # first time S <= 1/2
    assert median_survival(km) == 3.0


def test_median_exactly_one_half_and_never():
    # two episodes, one caught at 1: S(1) = 1/2 exactly -> the median is 1
    km = kaplan_meier([1.0, 4.0], [True, False])
    assert km.survival.tolist()[0] == 0.5
    assert km.median == 1.0
    # nobody caught: S stays 1, no median
    km = kaplan_meier([3.0, 3.0, 3.0], [False, False, False])
    assert km.median is None
    assert np.all(km.survival == 1.0)
    # three of ten caught by the end: S = 0.7 > 1/2
    d = [1.0, 2.0, 3.0] + [5.0] * 7
    km = kaplan_meier(d, [True] * 3 + [False] * 7)
    assert km.survival[-1] == pytest.approx(0.7)
    assert km.median is None
    # no episodes at all
    km = kaplan_meier([], [])
    assert km.n == 0 and km.median is None and km.at(1.0) == 1.0


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 12), st.booleans()),
        min_size=1,
        max_size=30,
    )
)
def test_scipy_matches_the_reference(data):
    d = [t / 4 for t, _ in data]  # ties on purpose
    e = [c for _, c in data]
    a = kaplan_meier(d, e)
    b = kaplan_meier_reference(d, e)
    np.testing.assert_allclose(a.times, b.times)
    np.testing.assert_allclose(a.survival, b.survival, atol=1e-12)
    ma, mb = a.median, b.median
    assert (ma is None) == (mb is None)
    if ma is not None:
        assert math.isclose(ma, mb)


def test_kaplan_meier_checks_its_input():
    with pytest.raises(ValueError, match="durations"):
        kaplan_meier([1.0, 2.0], [True])
    with pytest.raises(ValueError, match="finite"):
        kaplan_meier([-1.0], [True])
