"""Objective rating of a signal against a reference: ISO/TS 18571.

:func:`iso18571` returns the corridor, phase, magnitude and slope scores and their weighted
overall rating, with the default parameters of the standard (:class:`Iso18571Params`):

- corridor Z: inner/outer half-widths ``a0 = 0.05`` and ``b0 = 0.5`` times ``max|T|`` (T =
  reference); per sample 1 inside the inner, 0 outside the outer corridor, else
  ``((b - |C - T|) / (b - a))**kz`` with ``kz = 2``; Z = mean over all samples;
- phase E_P: the comparison C is shifted left and right by up to ``eps_p = 20 %`` of the
  samples; the shift ``n`` of largest Pearson correlation of the overlapping parts wins
  (left before right, only a strictly larger correlation replaces, so the smallest shift
  wins ties); ``E_P = ((eps_p N - |n|) / (eps_p N))**kp``, ``kp = 1`` (1 for n = 0, 0 for
  ``|n| >= eps_p N``);
- magnitude E_M: dynamic time warping of the shifted pair (squared-difference local cost,
  Sakoe-Chiba band of 10 % of the shifted length, steps (-1, 0), (0, -1), (-1, -1) of
  weight 1); ``eps = ||C_w - T_w||_1 / ||T_w||_1`` on the warped pair;
  ``E_M = ((eps_m - eps) / eps_m)**km`` with ``eps_m = 0.5``, ``km = 1`` (0 beyond eps_m);
- slope E_S: central-difference derivatives of the shifted pair, smoothed by a centred
  9-point moving average (1, 3, 5, 7 points at the ends);
  ``eps = ||C' - T'||_1 / ||T'||_1``, ``E_S = (eps_s - eps) / eps_s``, ``eps_s = 2``
  (0 beyond eps_s);
- overall ``R = 0.4 Z + 0.2 E_P + 0.2 E_M + 0.2 E_S``.

The signals are rated at 10 kHz: a record with another sample rate is first resampled by
linear interpolation (the standard prescribes 10 kHz). The DTW runs as a banded dynamic
program compiled with numba (memory ~ N x 0.2 N bytes), so a rating of two 3000-sample
signals takes milliseconds; ``benchmarks/rating.py`` measures it. The results agree with
the TU Graz reference implementation ``objective-rating-metrics`` (tests/test_rating.py).

References
----------
.. [1] ISO/TS 18571:2024, "Road vehicles -- Objective rating metric for non-ambiguous
   signals", 2nd edition.
.. [2] TU Graz / OpenVT, ISO 18571 reference implementation ``objective-rating-metrics``,
   https://openvt.eu/validation-metrics/ISO18571 (used as a test oracle only).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bmh.errors import InputError
from bmh.signal import as_signal, resample_uniform, sample_interval_s

__all__ = ["ISO18571_SAMPLE_RATE_HZ", "Iso18571Params", "Iso18571Result", "iso18571"]

#: Sample rate at which ISO/TS 18571 rates signals [Hz].
ISO18571_SAMPLE_RATE_HZ = 10_000.0

#: Minimum number of samples (the slope smoothing needs 9 samples after a 20 % shift).
MIN_SAMPLES = 20


@dataclass(frozen=True)
class Iso18571Params:
    """Parameters of ISO/TS 18571 (defaults = the standard's values).

    Attributes
    ----------
    a0, b0 : float
        Inner and outer corridor half-widths relative to ``max|reference|`` [1].
    kz : float
        Exponent of the corridor score between the corridors.
    eps_p : float
        Largest allowed shift as a fraction of the number of samples [1].
    kp : float
        Exponent of the phase score.
    eps_m : float
        Magnitude error at which the magnitude score becomes 0 [1].
    km : float
        Exponent of the magnitude score.
    eps_s : float
        Slope error at which the slope score becomes 0 [1].
    dtw_band : float
        Sakoe-Chiba band of the DTW as a fraction of the shifted length [1].
    w_z, w_p, w_m, w_s : float
        Weights of corridor, phase, magnitude and slope in the overall rating (sum 1).
    """

    a0: float = 0.05
    b0: float = 0.5
    kz: float = 2.0
    eps_p: float = 0.2
    kp: float = 1.0
    eps_m: float = 0.5
    km: float = 1.0
    eps_s: float = 2.0
    dtw_band: float = 0.1
    w_z: float = 0.4
    w_p: float = 0.2
    w_m: float = 0.2
    w_s: float = 0.2


@dataclass(frozen=True)
class Iso18571Result:
    """Scores of an ISO/TS 18571 rating (each in [0, 1]).

    Attributes
    ----------
    overall : float
        Weighted overall rating R.
    corridor : float
        Corridor score Z.
    phase : float
        Phase score E_P.
    magnitude : float
        Magnitude score E_M.
    slope : float
        Slope score E_S.
    shift_samples : int
        Phase shift applied [samples]; positive = the comparison lags the reference (it was
        moved earlier), negative = it leads.
    shift_s : float
        The same shift [s].
    rho : float
        Pearson correlation of the shifted pair [1] (NaN if undefined).
    n_samples : int
        Number of samples rated (after resampling to 10 kHz).
    """

    overall: float
    corridor: float
    phase: float
    magnitude: float
    slope: float
    shift_samples: int
    shift_s: float
    rho: float
    n_samples: int

    def as_dict(self) -> dict[str, float | int | None]:
        """Plain dict (NaN replaced by ``None``) for JSON output."""
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}


# ---------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------
@numba.njit(cache=True, nogil=True)
def _pearson(r: NDArray, r0: int, c: NDArray, c0: int, n: int, pr: NDArray,
             pc: NDArray) -> float:
    """Pearson correlation of r[r0:r0+n] and c[c0:c0+n]; NaN if a variance is zero."""
    mr = (pr[r0 + n] - pr[r0]) / n
    mc = (pc[c0 + n] - pc[c0]) / n
    sxy = 0.0
    sxx = 0.0
    syy = 0.0
    for k in range(n):
        dr = r[r0 + k] - mr
        dc = c[c0 + k] - mc
        sxy += dr * dc
        sxx += dr * dr
        syy += dc * dc
    if sxx <= 0.0 or syy <= 0.0:
        return np.nan
    rho = sxy / math.sqrt(sxx * syy)
    if rho > 1.0:
        rho = 1.0
    elif rho < -1.0:
        rho = -1.0
    return rho


@numba.njit(cache=True, nogil=True)
def _best_shift(r: NDArray, c: NDArray, max_lag: int) -> tuple[int, float]:
    """Shift of largest correlation: +k = c[k:] vs r[:-k] (tested first), -k = c[:-k] vs
    r[k:]; a strictly larger correlation is needed to replace the current best."""
    n = r.size
    pr = np.zeros(n + 1)
    pc = np.zeros(n + 1)
    for k in range(n):
        pr[k + 1] = pr[k] + r[k]
        pc[k + 1] = pc[k] + c[k]
    best = _pearson(r, 0, c, 0, n, pr, pc)
    lag = 0
    for k in range(1, max_lag + 1):
        rho = _pearson(r, 0, c, k, n - k, pr, pc)
        if rho > best:
            best = rho
            lag = k
        rho = _pearson(r, k, c, 0, n - k, pr, pc)
        if rho > best:
            best = rho
            lag = -k
    return lag, best


@numba.njit(cache=True, nogil=True)
def _dtw_l1(x: NDArray, y: NDArray, w: int) -> tuple[float, float]:
    """Banded DTW of x (rows i) and y (columns j), |i - j| <= w, local cost (x_i - y_j)^2,
    steps (i-1, j), (i, j-1), (i-1, j-1) of weight 1, ties resolved in that order.

    Returns (sum |x_i - y_j|, sum |y_j|) along the optimal path from (0, 0) to (n-1, n-1).
    """
    n = x.size
    m = y.size
    width = 2 * w + 1
    inf = np.inf
    steps = np.empty((n, width), dtype=np.int8)
    prev = np.full(width, inf)
    cur = np.full(width, inf)
    for i in range(n):
        for k in range(width):
            cur[k] = inf
        jlo = max(0, i - w)
        jhi = min(m - 1, i + w)
        for j in range(jlo, jhi + 1):
            k = j - i + w
            d = x[i] - y[j]
            cost = d * d
            if i == 0 and j == 0:
                cur[k] = cost
                steps[i, k] = -1
                continue
            up = prev[k + 1] if (i > 0 and k + 1 < width) else inf
            left = cur[k - 1] if (j > 0 and k > 0) else inf
            diag = prev[k] if (i > 0 and j > 0) else inf
            best = up
            s = 0
            if left < best:
                best = left
                s = 1
            if diag < best:
                best = diag
                s = 2
            cur[k] = best + cost
            steps[i, k] = s
        prev, cur = cur, prev
    i = n - 1
    j = m - 1
    num = abs(x[i] - y[j])
    den = abs(y[j])
    while i > 0 or j > 0:
        s = steps[i, j - i + w]
        if s == 0:
            i -= 1
        elif s == 1:
            j -= 1
        else:
            i -= 1
            j -= 1
        num += abs(x[i] - y[j])
        den += abs(y[j])
    return num, den


# ---------------------------------------------------------------------------------------
# scores
# ---------------------------------------------------------------------------------------
def _smoothed_derivative(x: NDArray, dt_s: float) -> NDArray:
    d0 = np.gradient(x, dt_s)
    d = np.empty_like(d0)
    d[4:-4] = np.convolve(d0, np.ones(9) / 9.0, mode="valid")
    for idx, nr in enumerate((1, 3, 5, 7)):
        d[idx] = d0[:nr].sum() / nr
        d[-idx - 1] = d0[-nr:].sum() / nr
    return d


def _ratio(num: float, den: float) -> float:
    if den > 0.0:
        return num / den
    return 0.0 if num == 0.0 else math.inf


def iso18571(time_s: ArrayLike, reference: ArrayLike, comparison: ArrayLike, *,
             params: Iso18571Params = Iso18571Params(),
             sample_rate_hz: float | None = ISO18571_SAMPLE_RATE_HZ) -> Iso18571Result:
    """Rate a comparison signal against a reference with ISO/TS 18571.

    Parameters
    ----------
    time_s : array_like
        Common uniform time base of both signals [s].
    reference : array_like
        Reference signal T (e.g. test data), any unit.
    comparison : array_like
        Comparison signal C (e.g. simulation), same unit and length as ``reference``.
    params : Iso18571Params
        Metric parameters; the default is the standard's.
    sample_rate_hz : float or None
        Sample rate at which to rate [Hz] (the standard: 10 kHz); signals at another rate are
        resampled by linear interpolation over their span. ``None`` = rate as given.

    Returns
    -------
    Iso18571Result
        ``overall, corridor, phase, magnitude, slope`` and the applied shift.

    Raises
    ------
    InputError
        Different lengths, non-uniform time base, NaN, fewer than 20 samples, or a constant
        reference (corridor and magnitude are undefined for it).

    References
    ----------
    .. [1] ISO/TS 18571:2024, Road vehicles -- Objective rating metric for non-ambiguous
       signals.
    """
    t = as_signal(time_s, "time_s", min_length=MIN_SAMPLES)
    ref = as_signal(reference, "reference", length=t.size, min_length=MIN_SAMPLES)
    cmp_ = as_signal(comparison, "comparison", length=t.size, min_length=MIN_SAMPLES)
    dt = sample_interval_s(t, min_length=MIN_SAMPLES)
    weights = params.w_z + params.w_p + params.w_m + params.w_s
    if abs(weights - 1.0) > 1e-12:
        raise InputError(f"ISO 18571 weights sum to {weights!r}; expected 1")
    if sample_rate_hz is not None and abs(1.0 / dt - sample_rate_hz) > 1e-6 * sample_rate_hz:
        _, ref = resample_uniform(t, ref, sample_rate_hz, name="reference")
        t, cmp_ = resample_uniform(t, cmp_, sample_rate_hz, name="comparison")
        dt = 1.0 / sample_rate_hz
        if t.size < MIN_SAMPLES:
            raise InputError(f"signals span {float(t[-1] - t[0])!r} s = {t.size} samples at "
                             f"{sample_rate_hz:g} Hz; expected at least {MIN_SAMPLES} samples")
    if np.ptp(ref) == 0.0:
        raise InputError(f"reference signal is constant ({float(ref[0])!r}); expected a varying "
                         "reference signal")
    n = ref.size

    # corridor score on the unshifted pair
    t_norm = float(np.max(np.abs(ref)))
    inner = params.a0 * t_norm
    outer = params.b0 * t_norm
    delta = np.abs(ref - cmp_)
    with np.errstate(invalid="ignore"):
        ci = np.clip((outer - delta) / (outer - inner), 0.0, None) ** params.kz
    ci[delta < inner] = 1.0
    ci[delta > outer] = 0.0
    corridor = float(ci.sum() / n)

    # phase score
    max_lag = int(np.floor(n * params.eps_p))
    lag, rho = _best_shift(ref, cmp_, max_lag)
    lag = int(lag)
    threshold = n * params.eps_p
    if lag == 0:
        phase = 1.0
    elif abs(lag) >= threshold:
        phase = 0.0
    else:
        phase = ((threshold - abs(lag)) / threshold) ** params.kp
    if lag > 0:
        t_ts, c_ts = ref[:-lag], cmp_[lag:]
    elif lag < 0:
        t_ts, c_ts = ref[-lag:], cmp_[:lag]
    else:
        t_ts, c_ts = ref, cmp_

    # magnitude score (DTW on the shifted pair)
    band = int(math.ceil(params.dtw_band * c_ts.size)) - 1
    num, den = _dtw_l1(np.ascontiguousarray(c_ts), np.ascontiguousarray(t_ts), max(band, 0))
    e_mag = _ratio(float(num), float(den))
    if e_mag == 0.0:
        magnitude = 1.0
    elif e_mag > params.eps_m:
        magnitude = 0.0
    else:
        magnitude = ((params.eps_m - e_mag) / params.eps_m) ** params.km

    # slope score
    dc = _smoothed_derivative(c_ts, dt)
    dtr = _smoothed_derivative(t_ts, dt)
    e_slope = _ratio(float(np.abs(dc - dtr).sum()), float(np.abs(dtr).sum()))
    if e_slope <= 0.0:
        slope = 1.0
    elif e_slope >= params.eps_s:
        slope = 0.0
    else:
        slope = (params.eps_s - e_slope) / params.eps_s

    overall = (params.w_z * corridor + params.w_p * phase + params.w_m * magnitude
               + params.w_s * slope)
    return Iso18571Result(overall=float(overall), corridor=corridor, phase=float(phase),
                          magnitude=float(magnitude), slope=float(slope), shift_samples=lag,
                          shift_s=float(lag * dt), rho=float(rho), n_samples=int(n))
