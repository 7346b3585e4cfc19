"""Tests of bmh.rating.iso18571: hand-computed cases and the reference implementation.

The reference is the TU Graz / OpenVT package ``objective-rating-metrics`` (import name
``objective_rating_metrics``), used only as a test oracle. It is slow (about 1 s for 3000
samples, plus several seconds of JIT compilation), so the default run compares two pairs and
the many-pairs comparison is marked ``slow``.
"""

from __future__ import annotations

import numpy as np
import pytest

from bmh.errors import InputError
from bmh.rating import iso18571

DT_S = 1e-4  # ISO/TS 18571 rates at 10 kHz
SUB_SCORES = ("overall", "corridor", "phase", "magnitude", "slope")


def time_base(n: int, dt_s: float = DT_S) -> np.ndarray:
    return np.arange(n) * dt_s


# ---------------------------------------------------------------------------------------
# hand-computed cases
# ---------------------------------------------------------------------------------------
def test_identical_signals_score_one():
    t = time_base(800)
    y = np.sin(2 * np.pi * 3 * t / t[-1]) * np.exp(-t / t[-1])
    r = iso18571(t, y, y)
    for name in SUB_SCORES:
        assert getattr(r, name) == pytest.approx(1.0, abs=1e-12), name
    assert r.shift_samples == 0


def test_step_with_offset_by_hand():
    # reference T = 1 for the first 500 samples, 2 for the last 500; comparison C = T + 0.3
    # corridor: max|T| = 2 -> inner 0.05*2 = 0.1, outer 0.5*2 = 1.0; |C - T| = 0.3 everywhere
    #   -> ((1.0 - 0.3) / (1.0 - 0.1))^2 = (0.7 / 0.9)^2 = 0.604938
    # phase: C - T is constant, correlation 1 at zero shift -> E_P = 1
    # magnitude: local costs are 0.09 on the diagonal and (1 - 0.3)^2 = 0.49 or 1.69 off it,
    #   so the diagonal (the shortest path, N cells) is optimal:
    #   eps = sum|C - T| / sum|T| = 1000*0.3 / (500*1 + 500*2) = 300 / 1500 = 0.2
    #   -> E_M = (0.5 - 0.2) / 0.5 = 0.6
    # slope: C' = T' -> eps = 0 -> E_S = 1
    # overall: 0.4*0.604938 + 0.2*1 + 0.2*0.6 + 0.2*1 = 0.241975 + 0.2 + 0.12 + 0.2 = 0.761975
    t = time_base(1000)
    ref = np.where(np.arange(1000) < 500, 1.0, 2.0)
    r = iso18571(t, ref, ref + 0.3)
    assert r.corridor == pytest.approx((0.7 / 0.9) ** 2, abs=1e-9)
    assert r.phase == 1.0
    assert r.magnitude == pytest.approx(0.6, abs=1e-9)
    assert r.slope == pytest.approx(1.0, abs=1e-9)
    assert r.overall == pytest.approx(0.761975, abs=1e-6)


@pytest.mark.parametrize("delay", [30, -30])
def test_phase_shift_by_hand(delay):
    # Gaussian pulse, N = 1000; the comparison is the reference delayed by `delay` samples.
    # The shifted pair is identical (correlation 1) at |n| = 30:
    # E_P = (0.2*1000 - 30) / (0.2*1000) = 170 / 200 = 0.85; magnitude and slope of the
    # identical shifted pair are 1.
    n = 1000
    i = np.arange(n)
    ref = np.exp(-0.5 * ((i - 400) / 40.0) ** 2)
    cmp_ = np.exp(-0.5 * ((i - 400 - delay) / 40.0) ** 2)
    r = iso18571(time_base(n), ref, cmp_)
    assert r.shift_samples == delay  # + = the comparison lags the reference
    assert r.shift_s == pytest.approx(delay * DT_S)
    assert r.phase == pytest.approx(0.85, abs=1e-12)
    assert r.magnitude == pytest.approx(1.0, abs=1e-9)
    assert r.slope == pytest.approx(1.0, abs=1e-9)


def test_slope_of_doubled_signal_by_hand():
    # C = 2 T: no shift (correlation 1); C' - T' = T' -> eps = ||T'|| / ||T'|| = 1
    # -> E_S = (2 - 1) / 2 = 0.5
    t = time_base(600)
    ref = np.sin(2 * np.pi * 1.5 * t / t[-1]) + 0.2
    r = iso18571(t, ref, 2 * ref)
    assert r.shift_samples == 0
    assert r.slope == pytest.approx(0.5, abs=1e-9)


def test_phase_zero_beyond_max_shift():
    # delay of 250 samples of 1000 >= 0.2*1000: the best shift is capped at 200 -> E_P = 0
    n = 1000
    i = np.arange(n)
    ref = np.exp(-0.5 * ((i - 300) / 30.0) ** 2)
    cmp_ = np.exp(-0.5 * ((i - 550) / 30.0) ** 2)
    assert iso18571(time_base(n), ref, cmp_).phase == 0.0


def test_resamples_to_10khz():
    # 5 kHz input, 0.1 s -> rated on 0.1 s at 10 kHz = 1001 samples
    t = np.arange(501) * 2e-4
    y = np.sin(2 * np.pi * 10 * t)
    r = iso18571(t, y, 1.1 * y)
    assert r.n_samples == 1001
    assert r.shift_samples == 0


def test_bad_inputs():
    t = time_base(100)
    y = np.sin(t * 100)
    with pytest.raises(InputError, match="'comparison': has 99 samples but the time base "
                                         "has 100"):
        iso18571(t, y, y[:99])
    t_bad = t.copy()
    t_bad[40] += 0.3 * DT_S
    with pytest.raises(InputError, match="uniform time base"):
        iso18571(t_bad, y, y)
    y_nan = y.copy()
    y_nan[7] = np.nan
    with pytest.raises(InputError, match="'reference': sample 7 is nan"):
        iso18571(t, y_nan, y)
    with pytest.raises(InputError, match="has 10 samples; expected at least 20"):
        iso18571(t[:10], y[:10], y[:10])
    with pytest.raises(InputError, match="reference signal is constant"):
        iso18571(t, np.full(100, 3.0), y)


# ---------------------------------------------------------------------------------------
# agreement with the reference implementation
# ---------------------------------------------------------------------------------------
def oracle_scores(t, ref, cmp_):
    rating = pytest.importorskip("objective_rating_metrics.rating", reason="needs objective_rating_metrics (test extra)")
    o = rating.ISO18571(np.column_stack([t, ref]), np.column_stack([t, cmp_]))
    return {"overall": o.overall_rating(-1), "corridor": o.corridor_rating(-1),
            "phase": o.phase_rating(-1), "magnitude": o.magnitude_rating(-1),
            "slope": o.slope_rating(-1)}


def signal_pair(seed: int, n: int):
    """A reference and a comparison of one of several shapes (shift, scale, offset, noise)."""
    rng = np.random.default_rng(seed)
    t = time_base(n)
    u = t / t[-1]
    kind = seed % 5
    if kind == 0:  # damped oscillation
        f = rng.uniform(1.0, 4.0)

        def g(v):
            return np.sin(2 * np.pi * f * v) * np.exp(-rng_decay * v)
        rng_decay = rng.uniform(0.0, 3.0)
    elif kind == 1:  # Gaussian pulse
        c0, w = rng.uniform(0.3, 0.6), rng.uniform(0.03, 0.15)

        def g(v):
            return np.exp(-0.5 * ((v - c0) / w) ** 2)
    elif kind == 2:  # half-sine pulse (sled-pulse like)
        d = rng.uniform(0.3, 0.7)

        def g(v):
            return np.where(v < d, np.sin(np.pi * np.clip(v / d, 0, 1)), 0.0)
    elif kind == 3:  # two bumps of opposite sign (neck-load like)
        def g(v):
            return (np.exp(-0.5 * ((v - 0.3) / 0.07) ** 2)
                    - 0.6 * np.exp(-0.5 * ((v - 0.6) / 0.1) ** 2))
    else:  # smooth random signal
        k = np.arange(1, 6)
        a, p = rng.standard_normal(5) / k, rng.uniform(0, 2 * np.pi, 5)

        def g(v):
            return (a[:, None] * np.sin(2 * np.pi * k[:, None] * v + p[:, None])).sum(0)
    shift = rng.uniform(-0.12, 0.12)
    ref = g(u) + rng.uniform(-0.3, 0.3)
    cmp_ = (rng.uniform(0.6, 1.4) * g(u - shift) + rng.uniform(-0.3, 0.3)
            + rng.uniform(0, 0.05) * rng.standard_normal(n).cumsum() / np.sqrt(n))
    return t, ref, cmp_


def assert_agrees(seed: int, n: int, tol: float = 0.005) -> float:
    t, ref, cmp_ = signal_pair(seed, n)
    expected = oracle_scores(t, ref, cmp_)
    got = iso18571(t, ref, cmp_)
    diffs = {k: abs(getattr(got, k) - float(v)) for k, v in expected.items()}
    assert max(diffs.values()) <= tol, (seed, n, diffs, expected)
    return max(diffs.values())


@pytest.mark.parametrize(("seed", "n"), [(0, 400), (3, 600)])
def test_agrees_with_reference_implementation(seed, n):
    assert_agrees(seed, n)


@pytest.mark.slow
def test_agrees_with_reference_implementation_many_pairs():
    rng = np.random.default_rng(2024)
    worst = 0.0
    for seed in range(60):
        n = int(rng.integers(300, 3001))
        worst = max(worst, assert_agrees(seed, n))
    print(f"max sub-score difference over 60 pairs: {worst:.3g}")
