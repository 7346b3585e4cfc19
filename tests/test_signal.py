"""Tests of bmh.signal: CFC filter (SAE J211-1 Appendix C), time bases, resampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bmh.errors import InputError
from bmh.signal import (
    CFC_F3DB_HZ,
    cfc_coefficients,
    cfc_filter,
    cfc_magnitude_response_db,
    common_time_base,
    resample_uniform,
    sample_interval_s,
)

FS_HZ = 10_000.0


# ---------------------------------------------------------------------------------------
# a straightforward implementation of the Appendix C equations, written from the text
# (literature.md section 7), used as the independent reference
# ---------------------------------------------------------------------------------------
def appendix_c_coefficients(fs_hz: float, cfc: float, factor: float = 2.0775):
    T = 1.0 / fs_hz
    wd = 2.0 * math.pi * cfc * factor
    wa = math.sin(wd * T / 2.0) / math.cos(wd * T / 2.0)
    a0 = wa**2 / (1.0 + math.sqrt(2.0) * wa + wa**2)
    a1 = 2.0 * a0
    a2 = a0
    b1 = -2.0 * (wa**2 - 1.0) / (1.0 + math.sqrt(2.0) * wa + wa**2)
    b2 = (-1.0 + math.sqrt(2.0) * wa - wa**2) / (1.0 + math.sqrt(2.0) * wa + wa**2)
    return a0, a1, a2, b1, b2


def appendix_c_pass(x, coeffs):
    """One pass Y[t] = a0 X[t] + a1 X[t-1] + a2 X[t-2] + b1 Y[t-1] + b2 Y[t-2], with the
    past taken as the first sample (X[-1] = X[-2] = Y[-1] = Y[-2] = x[0])."""
    a0, a1, a2, b1, b2 = coeffs
    y = [0.0] * len(x)
    xm1 = xm2 = ym1 = ym2 = x[0]
    for i, xi in enumerate(x):
        yi = a0 * xi + a1 * xm1 + a2 * xm2 + b1 * ym1 + b2 * ym2
        y[i] = yi
        xm2, xm1 = xm1, xi
        ym2, ym1 = ym1, yi
    return y


def appendix_c_filter(x, fs_hz, cfc, pad):
    coeffs = appendix_c_coefficients(fs_hz, cfc)
    x = list(map(float, x))
    # odd (point-reflected) extension by `pad` samples at each end, as documented
    front = [2 * x[0] - x[k] for k in range(pad, 0, -1)]
    back = [2 * x[-1] - x[-1 - k] for k in range(1, pad + 1)]
    w = front + x + back
    fwd = appendix_c_pass(w, coeffs)
    bwd = appendix_c_pass(fwd[::-1], coeffs)[::-1]
    return np.array(bwd[pad:pad + len(x)])


def test_coefficients_cfc60_10khz_by_hand():
    # wd T / 2 = pi 60 2.0775 1e-4 = pi 0.012465 = 0.039159952
    # wa = tan(x) = x + x^3/3 + 2x^5/15 = 0.039159952 + 0.000020018 + 0.000000012
    #    = 0.039179983 ; wa^2 = 0.001535071 ; sqrt(2) wa = 0.055408856
    # D = 1 + 0.055408856 + 0.001535071 = 1.056943927
    # a0 = 0.001535071 / 1.056943927 = 0.001452369 ; a1 = 2 a0 = 0.002904738 ; a2 = a0
    # b1 = -2 (0.001535071 - 1) / D = 1.996929858 / 1.056943927 = 1.889343
    # b2 = (-1 + 0.055408856 - 0.001535071) / D = -0.946126215 / 1.056943927 = -0.895153
    a0, a1, a2, b1, b2 = cfc_coefficients(10_000.0, 60)
    assert a0 == pytest.approx(0.001452369, rel=2e-6)
    assert a1 == pytest.approx(0.002904738, rel=2e-6)
    assert a2 == pytest.approx(a0)
    assert b1 == pytest.approx(1.889343, rel=1e-6)
    assert b2 == pytest.approx(-0.895153, rel=1e-6)
    # DC gain of the section is exactly 1: (a0 + a1 + a2) / (1 - b1 - b2) = 1
    assert (a0 + a1 + a2) / (1 - b1 - b2) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
def test_coefficients_equal_appendix_c(cfc):
    assert cfc_coefficients(FS_HZ, cfc) == pytest.approx(
        appendix_c_coefficients(FS_HZ, cfc), rel=1e-14)


def test_iso6487_design_factor_is_25_over_12():
    assert cfc_coefficients(FS_HZ, 600, design="ISO_6487") == pytest.approx(
        appendix_c_coefficients(FS_HZ, 600, factor=25.0 / 12.0), rel=1e-14)


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
@pytest.mark.parametrize("padding", ["odd", "none"])
def test_filter_equals_straightforward_appendix_c(cfc, padding):
    rng = np.random.default_rng(cfc)
    t = np.arange(700) / FS_HZ
    x = 3.0 + np.sin(2 * np.pi * 40 * t) + 0.5 * rng.standard_normal(t.size)
    y = cfc_filter(x, FS_HZ, cfc, padding=padding)
    if padding == "none":
        pad = 0
    else:
        # 20 time constants of the 2-pole section, tau = sqrt(2) / wd
        pad = min(t.size - 1, math.ceil(20 * math.sqrt(2) / (2 * math.pi * cfc * 2.0775)
                                        * FS_HZ))
    ref = appendix_c_filter(x, FS_HZ, cfc, pad)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-11)


def _measured_gain_db(cfc: int, f_hz: float, fs_hz: float) -> float:
    """Gain of cfc_filter for a sine of frequency f, measured by a least-squares fit of
    sin/cos over the middle half of a record of at least 20 periods."""
    n = int(max(20.0 / f_hz, 0.2) * fs_hz)
    t = np.arange(n) / fs_hz
    y = cfc_filter(np.sin(2 * np.pi * f_hz * t), fs_hz, cfc)
    sl = slice(n // 4, 3 * n // 4)
    basis = np.column_stack([np.sin(2 * np.pi * f_hz * t[sl]), np.cos(2 * np.pi * f_hz * t[sl])])
    coef, *_ = np.linalg.lstsq(basis, y[sl], rcond=None)
    return 20.0 * math.log10(math.hypot(*coef))


def j211_corridor_db(f_hz: float, cfc: int) -> tuple[float, float]:
    """(lower, upper) limits of the CFC magnitude corridor [dB].

    F_H = CFC and F_N (100/300/1000/1650 Hz) and the stop-band g (-30 dB for CFC 60/180,
    -40 dB for 600/1000) are from literature.md section 7 [SRC, FlexPro table]. The shape
    (+-0.5 dB to F_H, +0.5/-1 dB at F_H, +0.5/-4 dB at F_N, upper -9 dB/octave and lower
    -24 dB/octave beyond F_N, upper limited to g) is recalled from SAE J211-1 Figure 1 /
    ISO 6487 [UNVERIFIED]. Between F_H and F_N the lower limit is linear in log f. The lower
    limit ends (drops to -infinity) somewhere beyond F_N; it is applied here up to 2 F_N
    only (beyond, the digital filter's zero at the Nyquist frequency attenuates more).
    """
    fh, fn = float(cfc), CFC_F3DB_HZ[cfc]
    g = -30.0 if cfc in (60, 180) else -40.0
    if f_hz < fh:
        return -0.5, 0.5
    if f_hz <= fn:
        lower = -1.0 + (-4.0 + 1.0) * math.log(f_hz / fh) / math.log(fn / fh)
        return lower, 0.5
    octaves = math.log2(f_hz / fn)
    lower = -4.0 - 24.0 * octaves if octaves <= 1.0 else -math.inf
    return lower, max(0.5 - 9.0 * octaves, g)


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
def test_magnitude_response_inside_j211_corridor(cfc):
    fh, fn = float(cfc), CFC_F3DB_HZ[cfc]
    freqs = [0.1, fh / 2, fh, math.sqrt(fh * fn), fn, 2 * fn, 4 * fn, 10 * fn]
    for f in [f for f in freqs if f < 0.45 * FS_HZ]:
        lo, hi = j211_corridor_db(f, cfc)
        theory = float(cfc_magnitude_response_db([f], FS_HZ, cfc)[0])
        assert lo <= theory <= hi, (cfc, f, lo, theory, hi)
        if f >= 1.0:  # measured on a filtered sine (0.1 Hz: the record would be 200 s)
            measured = _measured_gain_db(cfc, f, FS_HZ)
            assert lo <= measured <= hi, (cfc, f, lo, measured, hi)
            assert measured == pytest.approx(theory, abs=0.05)


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
def test_minus_3db_at_fn(cfc):
    # the 2.0775 factor puts the -3 dB point of the 4-pole forward-backward filter at
    # F_N = 5/3 CFC for an analogue Butterworth: (F_N / (2.0775 CFC))^4 = sqrt(2) - 1
    # -> per pass 10 log10(sqrt(2)) = 1.505 dB, both passes 3.01 dB; the digital filter
    # deviates by the bilinear warping (largest for CFC 1000 at 10 kHz: -2.35 dB).
    tol = 0.7 if cfc == 1000 else 0.25
    assert _measured_gain_db(cfc, CFC_F3DB_HZ[cfc], FS_HZ) == pytest.approx(-3.01, abs=tol)


@pytest.mark.parametrize("cfc", [60, 1000])
def test_constant_and_ramp_kept_to_the_ends(cfc):
    # DC gain 1 and zero phase: a straight line is a fixed point; the odd padding
    # continues a straight line exactly, so there is no start-up or end transient
    t = np.arange(1000) / FS_HZ
    np.testing.assert_allclose(cfc_filter(np.full(t.size, 7.5), FS_HZ, cfc), 7.5,
                               rtol=0, atol=1e-11)
    ramp = 2.0 - 30.0 * t
    np.testing.assert_allclose(cfc_filter(ramp, FS_HZ, cfc), ramp, rtol=0, atol=1e-9)


def test_no_padding_has_startup_transient_on_a_ramp():
    # without padding the passes start in the steady state of a constant: a ramp then
    # starts with an error (the filter lag) that decays away from the ends
    t = np.arange(3000) / FS_HZ
    ramp = 100.0 * t
    err = np.abs(cfc_filter(ramp, FS_HZ, 60, padding="none") - ramp)
    assert err[0] > 1e-3
    assert err[1500] < 1e-9


def test_zero_phase_symmetric_pulse():
    t = np.arange(2001) / FS_HZ
    pulse = np.exp(-0.5 * ((t - 0.1) / 0.004) ** 2)
    y = cfc_filter(pulse, FS_HZ, 180)
    assert int(np.argmax(y)) == 1000
    np.testing.assert_allclose(y, y[::-1], rtol=0, atol=1e-12)


def test_sample_rate_too_low_is_refused():
    x = np.zeros(100)
    with pytest.raises(InputError, match=r"too low for CFC 1000.*at least 10000 Hz"):
        cfc_filter(x, 5000.0, 1000)
    with pytest.raises(InputError, match=r"too low for CFC 60.*at least 600 Hz"):
        cfc_filter(x, 500.0, 60)
    # exactly the minimum (in floating point) is accepted
    cfc_filter(x, 1.0 / 1e-4, 1000)
    cfc_filter(x, 600.0, 60)


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"x": np.zeros(10), "cfc": 100}, r"class 100 is not supported"),
    ({"x": np.zeros(2), "cfc": 60}, r"2 samples; expected at least 3"),
    ({"x": np.array([0.0, np.nan, 1.0, 2.0]), "cfc": 60}, r"sample 1 is nan"),
    ({"x": np.zeros((3, 3)), "cfc": 60}, r"shape \(3, 3\)"),
])
def test_filter_bad_input(kwargs, pattern):
    with pytest.raises(InputError, match=pattern):
        cfc_filter(kwargs["x"], FS_HZ, kwargs["cfc"])


def test_filter_unknown_padding_and_design():
    with pytest.raises(InputError, match="padding 'zero'"):
        cfc_filter(np.zeros(10), FS_HZ, 60, padding="zero")
    with pytest.raises(InputError, match="design 'X'"):
        cfc_filter(np.zeros(10), FS_HZ, 60, design="X")


def test_sample_interval_checks():
    assert sample_interval_s(np.arange(11) * 1e-4) == pytest.approx(1e-4)
    t = np.arange(11) * 1e-4
    t[5] += 0.2e-4
    with pytest.raises(InputError, match="uniform time base"):
        sample_interval_s(t)
    with pytest.raises(InputError, match="strictly increasing"):
        sample_interval_s([0.0, 1.0, 1.0, 2.0])
    with pytest.raises(InputError, match="expected at least 2"):
        sample_interval_s([0.0])
    with pytest.raises(InputError, match="sample 2 is inf"):
        sample_interval_s([0.0, 1.0, np.inf])


def test_resample_uniform_linear_exact():
    # a straight line is reproduced exactly by linear interpolation
    t = np.array([0.0, 0.1, 0.25, 0.4])
    y = 3.0 * t - 1.0
    tn, yn = resample_uniform(t, y, 20.0)
    # 0 .. 0.4 s at 20 Hz: 0.4 * 20 + 1 = 9 samples
    assert tn.size == 9
    np.testing.assert_allclose(tn, np.arange(9) / 20.0)
    np.testing.assert_allclose(yn, 3.0 * tn - 1.0, atol=1e-14)
    with pytest.raises(InputError, match="span"):
        resample_uniform(t, y, 20.0, t_start_s=-0.1)
    with pytest.raises(InputError, match="has 3 samples but the time base has 4"):
        resample_uniform(t, y[:3], 20.0)


def test_common_time_base_overlap():
    ta = np.arange(0, 11) * 0.01  # 0 .. 0.1 s
    tb = np.arange(5, 21) * 0.01  # 0.05 .. 0.2 s
    t, a, b = common_time_base(ta, 2 * ta, tb, -tb, 100.0)
    # overlap 0.05 .. 0.1 s at 100 Hz -> 6 samples
    np.testing.assert_allclose(t, [0.05, 0.06, 0.07, 0.08, 0.09, 0.10])
    np.testing.assert_allclose(a, 2 * t, atol=1e-14)
    np.testing.assert_allclose(b, -t, atol=1e-14)
    with pytest.raises(InputError, match="do not overlap"):
        common_time_base(ta, ta, tb + 1.0, tb, 100.0)
