"""Sled pulses: built-in shapes, CSV input and pulse metrics.

All functions work in SI (s, m/s^2). The definition of the pulse metrics is written once,
in :func:`pulse_metrics`, and used for both built-in and user pulses.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from bmh.errors import InputError
from bmh.units import G0

#: relative threshold (of the peak) that delimits the pulse duration in :func:`pulse_metrics`
DURATION_THRESHOLD = 1e-3


def power_triangle(
    delta_v_m_s: float,
    peak_m_s2: float,
    mean_m_s2: float,
    peak_time_fraction: float,
    *,
    start_s: float = 0.0,
    dt_s: float = 1e-5,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Pulse with a given velocity change, peak and mean acceleration.

    .. math::
        a(t) = a_p (\tau/\tau_p)^n \;(\tau \le \tau_p), \qquad
        a(t) = a_p \left(\frac{T-\tau}{T-\tau_p}\right)^n \;(\tau_p < \tau \le T)

    with :math:`\tau = t - t_0`, :math:`T = \Delta V / \bar a` (mean := dV / duration),
    :math:`\tau_p = f_p T` and :math:`n = a_p/\bar a - 1`, so that the integral is
    :math:`a_p T/(n+1) = \Delta V`. A half-sine cannot meet dV = 9.3 km/h, 3.8 g and 1.8 g
    at once (peak/mean of a half-sine is pi/2 = 1.57; JARI's is 2.11).

    Returns the time [s] and acceleration [m/s^2] on a uniform grid from 0 to the end of
    the pulse.
    """
    for name, v in (("delta_v", delta_v_m_s), ("peak", peak_m_s2), ("mean", mean_m_s2)):
        if not (v > 0 and math.isfinite(v)):
            raise InputError(f"pulse.{name}: {v!r}, expected a positive number")
    if not mean_m_s2 < peak_m_s2:
        raise InputError(
            f"pulse.mean: {mean_m_s2 / G0:.4g} g, expected less than the peak "
            f"({peak_m_s2 / G0:.4g} g)"
        )
    if not 0.0 < peak_time_fraction < 1.0:
        raise InputError(
            f"pulse.peak_time_fraction: {peak_time_fraction!r}, expected 0 < f < 1"
        )
    duration = delta_v_m_s / mean_m_s2
    n = peak_m_s2 / mean_m_s2 - 1.0
    tp = peak_time_fraction * duration
    t_end = start_s + duration
    nsteps = int(math.ceil(t_end / dt_s)) + 1
    t = np.arange(nsteps + 1) * dt_s
    tau = t - start_s
    a = np.zeros_like(t)
    rise = (tau > 0) & (tau <= tp)
    fall = (tau > tp) & (tau < duration)
    a[rise] = peak_m_s2 * (tau[rise] / tp) ** n
    a[fall] = peak_m_s2 * ((duration - tau[fall]) / (duration - tp)) ** n
    return t, a


def read_pulse_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a pulse CSV with columns ``time_s`` and ``accel_x_m_s2`` or ``accel_x_g``.

    The time base may be non-uniform; it must start at or after 0 and increase strictly.
    Returns SI arrays (time [s], sled acceleration [m/s^2], + forward).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"pulse file {str(path)!r}: not found")
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(row for row in fh if not row.lstrip().startswith("#"))
            fields = [f.strip() for f in (reader.fieldnames or [])]
            rows = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"pulse file {str(path)!r}: cannot be read ({exc})") from exc
    if "time_s" not in fields:
        raise InputError(
            f"pulse file {str(path)!r}: no 'time_s' column (columns: {fields}); "
            "expected time_s and accel_x_m_s2 or accel_x_g"
        )
    if "accel_x_m_s2" in fields:
        col, scale = "accel_x_m_s2", 1.0
    elif "accel_x_g" in fields:
        col, scale = "accel_x_g", G0
    else:
        raise InputError(
            f"pulse file {str(path)!r}: no acceleration column (columns: {fields}); "
            "expected accel_x_m_s2 or accel_x_g"
        )
    t, a = [], []
    for i, row in enumerate(rows, start=2):
        row = {k.strip(): v for k, v in row.items() if k is not None}
        try:
            t.append(float(row["time_s"]))
            a.append(float(row[col]) * scale)
        except (TypeError, ValueError):
            raise InputError(
                f"pulse file {str(path)!r}, line {i}: time_s={row.get('time_s')!r}, "
                f"{col}={row.get(col)!r}, expected two numbers"
            ) from None
    t_arr, a_arr = np.asarray(t), np.asarray(a)
    check_pulse(t_arr, a_arr, what=f"pulse file {str(path)!r}")
    return t_arr, a_arr


def check_pulse(time_s: np.ndarray, accel_m_s2: np.ndarray, *, what: str = "pulse") -> None:
    """Raise :class:`InputError` unless the pulse is usable."""
    if time_s.size < 2:
        raise InputError(f"{what}: {time_s.size} samples, expected at least 2")
    if not (np.all(np.isfinite(time_s)) and np.all(np.isfinite(accel_m_s2))):
        bad = int(np.flatnonzero(~(np.isfinite(time_s) & np.isfinite(accel_m_s2)))[0])
        raise InputError(f"{what}: non-finite value at sample {bad}, expected numbers")
    if time_s[0] < 0:
        raise InputError(f"{what}: first time {time_s[0]!r} s, expected >= 0")
    d = np.diff(time_s)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0])
        raise InputError(
            f"{what}: time does not increase at sample {k + 1} "
            f"({time_s[k]!r} -> {time_s[k + 1]!r} s), expected strictly increasing time_s"
        )
    if np.max(np.abs(accel_m_s2)) > 1000 * G0:
        raise InputError(
            f"{what}: peak {np.max(np.abs(accel_m_s2)) / G0:.4g} g, expected < 1000 g "
            "(is the unit right? use accel_x_g for g)"
        )


def resample_uniform(
    time_s: np.ndarray, accel_m_s2: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of a pulse onto a uniform grid starting at t = 0.

    Before the first sample the acceleration is the first sample's value if that sample is
    at t = 0, else 0; after the last sample it is 0 (the pulse is over).
    """
    t_end = float(time_s[-1])
    n = int(math.ceil(t_end / dt_s)) + 1
    t = np.arange(n + 1) * dt_s
    a = np.interp(t, time_s, accel_m_s2, left=0.0, right=0.0)
    if time_s[0] == 0.0:
        a[0] = accel_m_s2[0]
    return t, a


def pulse_metrics(time_s: np.ndarray, accel_m_s2: np.ndarray) -> dict[str, float]:
    """Velocity change, peak, mean and duration of a sled pulse.

    Definitions (used for every pulse):
    - ``delta_v``: trapezoidal integral of the acceleration over the whole record [m/s];
    - ``peak``: maximum acceleration [m/s^2];
    - ``duration``: from the first to the last time the acceleration is at or above
      ``DURATION_THRESHOLD`` x peak (linear interpolation at the crossings) [s];
    - ``mean``: ``delta_v / duration`` [m/s^2] (the definition under which JARI's
      9.3 km/h, 1.8 g and 3.8 g are consistent).
    """
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(accel_m_s2, dtype=float)
    dv = float(np.trapezoid(a, t))
    peak = float(a.max())
    if not peak > 0:
        return {"delta_v": dv, "peak": peak, "mean": 0.0, "duration": 0.0}
    thr = DURATION_THRESHOLD * peak
    above = np.flatnonzero(a >= thr)
    i0, i1 = int(above[0]), int(above[-1])

    def cross(i: int, j: int) -> float:
        # linear crossing of thr between samples i and j
        if a[j] == a[i]:
            return float(t[i])
        return float(t[i] + (thr - a[i]) * (t[j] - t[i]) / (a[j] - a[i]))

    t_start = cross(i0 - 1, i0) if i0 > 0 else float(t[0])
    t_stop = cross(i1, i1 + 1) if i1 + 1 < t.size else float(t[-1])
    duration = t_stop - t_start
    return {
        "delta_v": dv,
        "peak": peak,
        "mean": dv / duration if duration > 0 else 0.0,
        "duration": duration,
    }
