"""Signal processing on sampled time series: CFC filtering, time-base checks, resampling.

All functions are pure: they take NumPy arrays (any unit for the filtered quantity, seconds
for time, hertz for rates) and return new arrays; nothing is modified in place.

Channel frequency class (CFC) filter
------------------------------------
:func:`cfc_filter` implements the digital filter of SAE J211-1 (1995), Appendix C: a
2-pole Butterworth low-pass difference equation

.. math::

    Y_t = a_0 X_t + a_1 X_{t-1} + a_2 X_{t-2} + b_1 Y_{t-1} + b_2 Y_{t-2}

with :math:`\\omega_d = 2\\pi \\cdot \\mathrm{CFC} \\cdot 2.0775`,
:math:`\\omega_a = \\tan(\\omega_d T / 2)`, :math:`a_0 = \\omega_a^2 / D`,
:math:`a_1 = 2 a_0`, :math:`a_2 = a_0`, :math:`b_1 = -2(\\omega_a^2 - 1)/D`,
:math:`b_2 = (-1 + \\sqrt{2}\\omega_a - \\omega_a^2)/D`,
:math:`D = 1 + \\sqrt{2}\\omega_a + \\omega_a^2`, applied once forward and once backward
(zero phase, 4 poles). The ISO 6487 variant uses the design factor 25/12 instead of 2.0775
(secondary source, see ``docs/criteria.md``).

Start-up and end handling (J211 leaves it to the user): by default the record is extended at
both ends by a point-reflected ("odd") copy of itself, ``2*x[0] - x[k:0:-1]`` in front and
``2*x[-1] - x[-2:-k-2:-1]`` behind, ``k`` = 20 time constants of the 2-pole section (at
most ``len(x) - 1``); each pass starts in the steady state of its first input sample and the
padding is cut off afterwards. This keeps constants and straight lines unchanged up to the
ends. With ``padding="none"`` the passes run on the bare record, each starting in the steady
state of its first sample (pre-event data assumed constant).

References
----------
.. [1] SAE J211-1 (1995), "Instrumentation for Impact Test -- Part 1: Electronic
   Instrumentation", Appendix C (Butterworth filter algorithm), Society of Automotive
   Engineers.
.. [2] ISO 6487:2015, "Road vehicles -- Measurement techniques in impact tests --
   Instrumentation", Annex A.
.. [3] FlexPro documentation, "CFC filter algorithm" and "CFC filter analysis",
   https://weisang.com/en/documents-articles/cfcalgorithm_en (3 dB frequencies, stop-band
   attenuation and minimum sample rate per class).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from numba import njit

from bmh.errors import InputError

__all__ = [
    "CFC_CLASSES",
    "CFC_F3DB_HZ",
    "CFC_MIN_SAMPLE_RATE_HZ",
    "DESIGN_FACTORS",
    "as_signal",
    "cfc_coefficients",
    "cfc_filter",
    "cfc_magnitude_response_db",
    "common_time_base",
    "resample_uniform",
    "sample_interval_s",
]

#: Channel frequency classes supported by :func:`cfc_filter`.
CFC_CLASSES: tuple[int, ...] = (60, 180, 600, 1000)

#: Nominal -3 dB frequency F_N of each class [Hz] (FlexPro table, literature.md section 7).
CFC_F3DB_HZ: dict[int, float] = {60: 100.0, 180: 300.0, 600: 1000.0, 1000: 1650.0}

#: Minimum sample rate of each class [Hz] (FlexPro table: about 6 x F_N).
CFC_MIN_SAMPLE_RATE_HZ: dict[int, float] = {60: 600.0, 180: 1800.0, 600: 6000.0, 1000: 10000.0}

#: Design factors: omega_d = 2 pi CFC factor. "SAE_J211": J211-1 Appendix C [SRC];
#: "ISO_6487": 25/12, from a secondary source (a public implementation's comment) [UNVERIFIED].
DESIGN_FACTORS: dict[str, float] = {"SAE_J211": 2.0775, "ISO_6487": 25.0 / 12.0}

#: Relative tolerance on the sample rate check (accepts 1/1e-4 s computed in floating point).
_RATE_RTOL = 1e-6

#: Relative tolerance on the uniformity of a time base (deviation of any step from the mean).
UNIFORM_RTOL = 1e-3

#: Number of 2-pole time constants used as odd padding at each end.
_PAD_TIME_CONSTANTS = 20.0


def as_signal(values: ArrayLike, name: str, *, length: int | None = None,
              min_length: int = 1) -> NDArray[np.float64]:
    """Check one sampled signal and return it as a 1-D float64 array.

    Parameters
    ----------
    values : array_like
        The samples (any unit).
    name : str
        Name of the signal, used in error messages (e.g. ``"head_accel_x_m_s2"``).
    length : int, optional
        Required number of samples (the length of the time base).
    min_length : int
        Minimum number of samples.

    Returns
    -------
    numpy.ndarray
        The samples as a new contiguous float64 array.

    Raises
    ------
    InputError
        If the signal is not 1-D, has the wrong length, is too short, is not numeric or holds
        NaN/inf.
    """
    try:
        arr = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"signal {name!r}: values are not numeric ({exc}); expected a 1-D "
                         "array of numbers") from None
    if arr.ndim != 1:
        raise InputError(f"signal {name!r}: has shape {arr.shape}; expected a 1-D array")
    if length is not None and arr.size != length:
        raise InputError(f"signal {name!r}: has {arr.size} samples but the time base has "
                         f"{length}; expected equal lengths")
    if arr.size < min_length:
        raise InputError(f"signal {name!r}: has {arr.size} samples; expected at least "
                         f"{min_length} (too short)")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"signal {name!r}: sample {i} is {float(arr[i])!r}; expected finite "
                         f"values ({int(bad.sum())} non-finite samples)")
    return arr


def sample_interval_s(time_s: ArrayLike, *, name: str = "time_s", min_length: int = 2,
                      rtol: float = UNIFORM_RTOL) -> float:
    """Check that a time base is uniform and return its sample interval.

    Parameters
    ----------
    time_s : array_like
        Sample times [s], strictly increasing with a constant step.
    name : str
        Name used in error messages.
    min_length : int
        Minimum number of samples (at least 2).
    rtol : float
        Allowed deviation of any step from the mean step, relative to the mean step.

    Returns
    -------
    float
        The mean sample interval [s].

    Raises
    ------
    InputError
        If the time base is too short, not finite, not strictly increasing or not uniform.
    """
    t = as_signal(time_s, name, min_length=max(2, min_length))
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0))
        raise InputError(f"time base {name!r}: t[{i + 1}] = {float(t[i + 1])!r} s is not "
                         f"after t[{i}] = {float(t[i])!r} s; expected strictly increasing "
                         "times")
    dt = (t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(steps - dt)
    if dev.max() > rtol * dt:
        i = int(np.argmax(dev))
        raise InputError(f"time base {name!r}: step {i} is {float(steps[i])!r} s but the mean "
                         f"step is {float(dt)!r} s; expected a uniform time base (relative "
                         f"tolerance {rtol})")
    return float(dt)


def cfc_coefficients(sample_rate_hz: float, cfc: int, *,
                     design: Literal["SAE_J211", "ISO_6487"] = "SAE_J211"
                     ) -> tuple[float, float, float, float, float]:
    """Coefficients of the 2-pole CFC section of SAE J211-1 Appendix C.

    Parameters
    ----------
    sample_rate_hz : float
        Sample rate [Hz].
    cfc : int
        Channel frequency class: 60, 180, 600 or 1000.
    design : {"SAE_J211", "ISO_6487"}
        Design factor: 2.0775 (SAE J211-1) or 25/12 (ISO 6487, secondary source).

    Returns
    -------
    tuple of float
        ``(a0, a1, a2, b1, b2)`` of ``Y[t] = a0 X[t] + a1 X[t-1] + a2 X[t-2] + b1 Y[t-1]
        + b2 Y[t-2]``.

    Raises
    ------
    InputError
        Unknown class or design, or a sample rate below the class minimum.

    References
    ----------
    .. [1] SAE J211-1 (1995), Appendix C.
    """
    _check_cfc(cfc, sample_rate_hz)
    if design not in DESIGN_FACTORS:
        raise InputError(f"CFC design {design!r} is unknown; expected one of "
                         f"{sorted(DESIGN_FACTORS)}")
    t_s = 1.0 / sample_rate_hz
    wd = 2.0 * math.pi * cfc * DESIGN_FACTORS[design]
    wa = math.sin(wd * t_s / 2.0) / math.cos(wd * t_s / 2.0)
    den = 1.0 + math.sqrt(2.0) * wa + wa * wa
    a0 = wa * wa / den
    a1 = 2.0 * a0
    a2 = a0
    b1 = -2.0 * (wa * wa - 1.0) / den
    b2 = (-1.0 + math.sqrt(2.0) * wa - wa * wa) / den
    return a0, a1, a2, b1, b2


def _check_cfc(cfc: int, sample_rate_hz: float) -> None:
    if isinstance(cfc, bool) or cfc not in CFC_CLASSES:
        raise InputError(f"channel frequency class {cfc!r} is not supported; expected one of "
                         f"{list(CFC_CLASSES)}")
    if not (isinstance(sample_rate_hz, (int, float, np.floating, np.integer))
            and math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise InputError(f"sample rate {sample_rate_hz!r} Hz is invalid; expected a positive "
                         "finite number of hertz")
    fmin = CFC_MIN_SAMPLE_RATE_HZ[int(cfc)]
    if sample_rate_hz < fmin * (1.0 - _RATE_RTOL):
        raise InputError(f"sample rate {float(sample_rate_hz):g} Hz is too low for CFC {cfc}; "
                         f"expected at least {fmin:g} Hz (about 6 x its -3 dB frequency "
                         f"{CFC_F3DB_HZ[int(cfc)]:g} Hz)")


def _pad_length(n: int, sample_rate_hz: float, cfc: int, design: str) -> int:
    wd = 2.0 * math.pi * cfc * DESIGN_FACTORS[design]
    tau_s = math.sqrt(2.0) / wd  # time constant of the 2-pole Butterworth section
    return int(min(n - 1, math.ceil(_PAD_TIME_CONSTANTS * tau_s * sample_rate_hz)))


@njit(cache=True)
def _recursion(b0, b1, b2, a1, a2, x):  # pragma: no cover - compiled
    n = x.size
    y = np.empty(n)
    xm1 = xm2 = ym1 = ym2 = x[0]
    for i in range(n):
        yi = b0 * x[i] + b1 * xm1 + b2 * xm2 - a1 * ym1 - a2 * ym2
        y[i] = yi
        xm2, xm1 = xm1, x[i]
        ym2, ym1 = ym1, yi
    return y


def _one_pass(b: NDArray, a: NDArray, x: NDArray) -> NDArray:
    # One pass of the difference equation, started in the steady state of a constant input
    # x[0]: X[-1] = X[-2] = Y[-1] = Y[-2] = x[0] (the DC gain is 1). Written as a compiled
    # loop rather than scipy.signal.lfilter only because importing scipy.signal costs
    # about 1 s per process (it pulls in scipy.stats), which would dominate `bmh run`.
    return _recursion(float(b[0]), float(b[1]), float(b[2]), float(a[1]), float(a[2]),
                      np.ascontiguousarray(x, dtype=np.float64))


def cfc_filter(x: ArrayLike, sample_rate_hz: float, cfc: int, *,
               design: Literal["SAE_J211", "ISO_6487"] = "SAE_J211",
               padding: Literal["odd", "none"] = "odd") -> NDArray[np.float64]:
    """Filter a uniformly sampled signal with a channel frequency class (CFC) filter.

    The 2-pole Butterworth difference equation of SAE J211-1 Appendix C is run forward, then
    backward over the forward result (zero phase, 4 poles overall); see the module docstring
    for the coefficients and the start-up/end handling.

    Parameters
    ----------
    x : array_like
        Samples of the signal (any unit; the result has the same unit), uniformly spaced.
    sample_rate_hz : float
        Sample rate [Hz]. Must be at least the class minimum (600, 1800, 6000, 10000 Hz for
        CFC 60, 180, 600, 1000).
    cfc : int
        Channel frequency class: 60, 180, 600 or 1000.
    design : {"SAE_J211", "ISO_6487"}
        Design factor 2.0775 (SAE J211-1, default) or 25/12 (ISO 6487, secondary source).
    padding : {"odd", "none"}
        End handling: odd (point-reflected) extension of both ends (default), or none.

    Returns
    -------
    numpy.ndarray
        The filtered samples, same length and unit as ``x``.

    Raises
    ------
    InputError
        Unknown class, design or padding; sample rate too low for the class; signal not 1-D,
        shorter than 3 samples or holding NaN/inf.

    References
    ----------
    .. [1] SAE J211-1 (1995), Appendix C.
    .. [2] ISO 6487:2015, Annex A.
    """
    a0, a1, a2, b1, b2 = cfc_coefficients(sample_rate_hz, cfc, design=design)
    sig = as_signal(x, "x", min_length=3)
    if padding not in ("odd", "none"):
        raise InputError(f"CFC padding {padding!r} is unknown; expected 'odd' or 'none'")
    n = sig.size
    if padding == "odd":
        k = _pad_length(n, float(sample_rate_hz), int(cfc), design)
        front = 2.0 * sig[0] - sig[k:0:-1]
        back = 2.0 * sig[-1] - sig[-2:-k - 2:-1]
        work = np.concatenate([front, sig, back])
    else:
        k = 0
        work = sig
    b = np.array([a0, a1, a2])
    a = np.array([1.0, -b1, -b2])
    y = _one_pass(b, a, work)
    y = _one_pass(b, a, y[::-1])[::-1]
    return np.ascontiguousarray(y[k:k + n])


def cfc_magnitude_response_db(frequency_hz: ArrayLike, sample_rate_hz: float, cfc: int, *,
                              design: Literal["SAE_J211", "ISO_6487"] = "SAE_J211"
                              ) -> NDArray[np.float64]:
    """Theoretical magnitude response of the forward-backward CFC filter [dB].

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies [Hz], below the Nyquist frequency.
    sample_rate_hz : float
        Sample rate [Hz].
    cfc : int
        Channel frequency class.
    design : {"SAE_J211", "ISO_6487"}
        Design factor.

    Returns
    -------
    numpy.ndarray
        ``20 log10 |H(f)|^2`` of the 2-pole section applied twice [dB].
    """
    a0, a1, a2, b1, b2 = cfc_coefficients(sample_rate_hz, cfc, design=design)
    f = np.asarray(frequency_hz, dtype=np.float64)
    z1 = np.exp(-2j * np.pi * f / sample_rate_hz)
    h = (a0 + a1 * z1 + a2 * z1 * z1) / (1.0 - b1 * z1 - b2 * z1 * z1)
    return 20.0 * np.log10(np.abs(h) ** 2)


def resample_uniform(time_s: ArrayLike, values: ArrayLike, sample_rate_hz: float, *,
                     t_start_s: float | None = None, t_end_s: float | None = None,
                     name: str = "values") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Resample a signal onto a uniform time base by linear interpolation.

    Parameters
    ----------
    time_s : array_like
        Sample times [s], strictly increasing (need not be uniform).
    values : array_like
        Samples (any unit), same length as ``time_s``.
    sample_rate_hz : float
        Sample rate of the new time base [Hz].
    t_start_s, t_end_s : float, optional
        Span of the new time base [s]; default: the span of ``time_s``. Must lie inside it.
    name : str
        Name of the signal, used in error messages.

    Returns
    -------
    new_time_s : numpy.ndarray
        ``t_start_s + k / sample_rate_hz`` for every k with a time not after ``t_end_s``
        (a rounding tolerance of 1e-9 sample applies) [s].
    new_values : numpy.ndarray
        Linearly interpolated samples (unit of ``values``).

    Notes
    -----
    Linear interpolation does not remove frequencies above the new Nyquist frequency: filter
    (e.g. with :func:`cfc_filter`) before down-sampling.

    Raises
    ------
    InputError
        Bad time base, mismatched lengths, NaN, bad rate or a span outside the data.
    """
    t = as_signal(time_s, f"{name} time_s", min_length=2)
    y = as_signal(values, name, length=t.size)
    if np.any(np.diff(t) <= 0.0):
        i = int(np.argmax(np.diff(t) <= 0.0))
        raise InputError(f"time base of {name!r}: t[{i + 1}] = {float(t[i + 1])!r} s is not "
                         f"after t[{i}] = {float(t[i])!r} s; expected strictly increasing "
                         "sample times")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise InputError(f"sample rate {sample_rate_hz!r} Hz is invalid; expected a positive "
                         "finite number of hertz")
    t0 = float(t[0]) if t_start_s is None else float(t_start_s)
    t1 = float(t[-1]) if t_end_s is None else float(t_end_s)
    tol = 1e-9 * max(abs(t[-1]), abs(t[0]), 1.0 / sample_rate_hz)
    if t0 < t[0] - tol or t1 > t[-1] + tol or t1 <= t0:
        raise InputError(f"resampling span [{t0!r}, {t1!r}] s is invalid for {name!r} covering "
                         f"[{float(t[0])!r}, {float(t[-1])!r}] s; expected a non-empty span "
                         "inside the data")
    n = int(math.floor((t1 - t0) * sample_rate_hz + 1e-9)) + 1
    new_t = t0 + np.arange(n) / sample_rate_hz
    new_t = np.clip(new_t, t[0], t[-1])
    return t0 + np.arange(n) / sample_rate_hz, np.interp(new_t, t, y)


def common_time_base(time_a_s: ArrayLike, a: ArrayLike, time_b_s: ArrayLike, b: ArrayLike,
                     sample_rate_hz: float, *, names: tuple[str, str] = ("a", "b")
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Bring two signals onto one uniform time base over the span both cover.

    Parameters
    ----------
    time_a_s, time_b_s : array_like
        Sample times of the two signals [s], each strictly increasing.
    a, b : array_like
        The two signals (any unit).
    sample_rate_hz : float
        Sample rate of the common time base [Hz].
    names : tuple of str
        Names of the two signals for error messages.

    Returns
    -------
    time_s, a_new, b_new : numpy.ndarray
        Common time base [s] starting at the later of the two start times, and both signals
        linearly interpolated onto it.

    Raises
    ------
    InputError
        If the two spans do not overlap, or any input is bad.
    """
    ta = as_signal(time_a_s, f"{names[0]} time_s", min_length=2)
    tb = as_signal(time_b_s, f"{names[1]} time_s", min_length=2)
    t0 = max(ta[0], tb[0])
    t1 = min(ta[-1], tb[-1])
    if not t1 > t0:
        raise InputError(f"time spans do not overlap: {names[0]} covers [{float(ta[0])!r}, "
                         f"{float(ta[-1])!r}] s, {names[1]} covers [{float(tb[0])!r}, "
                         f"{float(tb[-1])!r}] s; expected a common time span")
    t, a_new = resample_uniform(ta, a, sample_rate_hz, t_start_s=t0, t_end_s=t1,
                                name=names[0])
    _, b_new = resample_uniform(tb, b, sample_rate_hz, t_start_s=t0, t_end_s=t1,
                                name=names[1])
    return t, a_new, b_new
