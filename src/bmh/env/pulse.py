"""Sled pulses: built-in shapes, CSV input and pulse metrics.

All functions work in SI (s, m/s^2). The definition of the pulse metrics is written once,
in :func:`pulse_metrics`, and used for both built-in and user pulses.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from bmh.errors import InputError
from bmh.units import G0

#: relative threshold (of the peak) that delimits the pulse duration in :func:`pulse_metrics`
DURATION_THRESHOLD = 1e-3
#: latest end of a pulse record that bmh builds or reads [s]: twice the longest simulated
#: time (bmh.run.MAX_DURATION_S = 5 s). Not overridable by --force: a rear-impact pulse
#: lasts 20-500 ms (:data:`PLAUSIBLE`), so a record ending after 10 s is a unit mistake (ms
#: or km/h read as s or m/s), and its uniform table alone would fill the memory (the core
#: samples every pulse at 10 us: 1e6 samples per 10 s).
MAX_PULSE_END_S = 10.0
#: level (share of the largest |a|) at which the pulse counts as started, for
#: :func:`pulse_onset`. Why 5 %: well above the pre-trigger noise of a filtered sled
#: accelerometer (a few hundredths of a g against peaks of 4-10 g), well below the peak, so
#: it finds the rising flank of the pulse and not a wobble before it.
ONSET_LEVEL = 0.05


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
            raise InputError(f"pulse.{name}: {float(v):.6g}, expected a positive number")
    if not mean_m_s2 < peak_m_s2:
        raise InputError(
            f"pulse.mean: {mean_m_s2 / G0:.4g} g, expected less than the peak "
            f"({peak_m_s2 / G0:.4g} g)"
        )
    if not 0.0 < peak_time_fraction < 1.0:
        raise InputError(
            f"pulse.peak_time_fraction: {float(peak_time_fraction):.6g}, expected 0 < f < 1"
        )
    if not (math.isfinite(start_s) and start_s >= 0):
        raise InputError(f"pulse.start: {float(start_s):.6g} s, expected a time >= 0")
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise InputError(f"pulse table step: {float(dt_s):.6g} s, expected > 0")
    duration = delta_v_m_s / mean_m_s2
    n = peak_m_s2 / mean_m_s2 - 1.0
    tp = peak_time_fraction * duration
    t_end = start_s + duration
    # checked before anything is allocated: the table has t_end / dt_s samples
    if not t_end <= MAX_PULSE_END_S:
        lo_v, hi_v = PLAUSIBLE["delta_v"]
        lo_t, hi_t = PLAUSIBLE["duration"]
        # name the value that is most likely wrong
        key = ("start" if start_s > MAX_PULSE_END_S else "delta_v" if delta_v_m_s > hi_v
               else "mean" if mean_m_s2 < PLAUSIBLE["mean"][0] else "delta_v")
        ends = f", starts at {start_s:.4g} s and would end at {t_end:.4g} s" if start_s > 0 else ""
        raise InputError(
            f"pulse.{key}: dV {delta_v_m_s * 3.6:.4g} km/h at a mean of {mean_m_s2 / G0:.4g} g lasts "
            f"{duration:.4g} s{ends}; expected a rear-impact sled pulse "
            f"(dV {lo_v * 3.6:.3g}-{hi_v * 3.6:.3g} km/h over {lo_t * 1e3:.3g}-{hi_t * 1e3:.3g} ms) ending "
            f"by {MAX_PULSE_END_S:g} s -- is a unit wrong (delta_v in km/h, mean in g, start in ms)?")
    nsteps = int(math.ceil(t_end / dt_s)) + 1
    t = np.arange(nsteps + 1) * dt_s
    tau = t - start_s
    a = np.zeros_like(t)
    rise = (tau > 0) & (tau <= tp)
    fall = (tau > tp) & (tau < duration)
    a[rise] = peak_m_s2 * (tau[rise] / tp) ** n
    a[fall] = peak_m_s2 * ((duration - tau[fall]) / (duration - tp)) ** n
    return t, a


#: pulse files read in this process, by their content: blake2b digest -> (time, accel),
#: read-only. A study's variant that re-parses its environment (e.g. a head-restraint
#: backset) read and parsed the same CSV for every run (~30 ms, more than the integration);
#: the bytes are still read each time (~0.1 ms), so a file changed on disk is parsed anew.
_CSV_CACHE: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
_CSV_CACHE_MAX = 16


def read_pulse_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a pulse CSV with columns ``time_s`` and ``accel_x_m_s2`` or ``accel_x_g``.

    The time base may be non-uniform; it must start at or after 0, each time once (rows
    out of order are sorted by time). Other columns, ``#`` comment lines, a BOM and CRLF
    line ends are allowed.
    Returns SI arrays (time [s], sled acceleration [m/s^2], + forward): new arrays at each
    call (the same content is parsed once per process).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"pulse file {str(path)!r}: not found")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"pulse file {str(path)!r}: cannot be read ({exc})") from exc
    key = hashlib.blake2b(data, digest_size=20).digest()
    hit = _CSV_CACHE.get(key)
    if hit is None:
        hit = _parse_pulse_csv(path, data)
        for arr in hit:
            arr.flags.writeable = False
        if len(_CSV_CACHE) >= _CSV_CACHE_MAX:
            _CSV_CACHE.pop(next(iter(_CSV_CACHE)))
        _CSV_CACHE[key] = hit
    return hit[0].copy(), hit[1].copy()


def parse_pulse_csv_bytes(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The pulse CSV ``data`` (the bytes of a file called ``name``, e.g. an upload), parsed
    and checked in memory exactly as :func:`read_pulse_csv` parses and checks a file."""
    return _parse_pulse_csv(Path(name), data)


def _parse_pulse_csv(path: Path, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    try:
        # UTF-8 whatever the locale; a BOM (Excel's "CSV UTF-8") is tolerated
        text = data.decode("utf-8-sig")
        reader = csv.DictReader(row for row in io.StringIO(text, newline="") if not row.lstrip().startswith("#"))
        fields = [f.strip() for f in (reader.fieldnames or [])]
        rows = list(reader)
    except UnicodeDecodeError as exc:
        raise InputError(f"pulse file {str(path)!r}: not UTF-8 text (byte {exc.start}); expected a "
                         "UTF-8 CSV file") from None
    except csv.Error as exc:
        raise InputError(f"pulse file {str(path)!r}: cannot be read ({exc})") from exc
    if "time_s" not in fields:
        raise InputError(
            f"pulse file {str(path)!r}: no 'time_s' column (columns: {fields}); "
            "expected time_s and accel_x_m_s2 or accel_x_g"
        )
    if "accel_x_m_s2" in fields and "accel_x_g" in fields:
        raise InputError(
            f"pulse file {str(path)!r}: both accel_x_m_s2 and accel_x_g columns; expected one "
            "acceleration column (remove the other)"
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
    t_arr, a_arr = np.asarray(t, dtype=float), np.asarray(a, dtype=float)
    # the rows of a table carry no order of their own (the time column does): rows out of
    # order are sorted; a time that repeats is refused (two accelerations at one time)
    if t_arr.size > 1 and np.all(np.isfinite(t_arr)) and np.any(np.diff(t_arr) <= 0):
        order = np.argsort(t_arr, kind="stable")
        ts = t_arr[order]
        same = np.flatnonzero(np.diff(ts) == 0)
        if same.size:
            i, j = sorted((int(order[same[0]]), int(order[same[0] + 1])))
            raise InputError(
                f"pulse file {str(path)!r}, lines {i + 2} and {j + 2}: time_s={float(ts[same[0]])!r} twice, "
                "expected each time once")
        t_arr, a_arr = ts, a_arr[order]
    check_pulse(t_arr, a_arr, what=f"pulse file {str(path)!r}", csv=True)
    return t_arr, a_arr


def pulse_unit_column(path: str | Path) -> str | None:
    """The acceleration column a pulse CSV uses (``accel_x_m_s2`` or ``accel_x_g``), or None
    when it cannot be read (used to name the likely unit mistake)."""
    try:
        with Path(path).open(newline="", encoding="utf-8-sig") as fh:
            for line in fh:
                if not line.lstrip().startswith("#"):
                    fields = [f.strip() for f in line.split(",")]
                    break
            else:
                return None
    except (OSError, UnicodeDecodeError):
        return None
    for c in ("accel_x_m_s2", "accel_x_g"):
        if c in fields:
            return c
    return None


def check_pulse(time_s: np.ndarray, accel_m_s2: np.ndarray, *, what: str = "pulse", csv: bool = False) -> None:
    """Raise :class:`InputError` unless the pulse is usable (``csv``: it came from a CSV file,
    so a message may name its columns): at least 2 finite samples, time from >= 0, strictly
    increasing, ending by :data:`MAX_PULSE_END_S`, |a| below 1000 g."""
    if time_s.size < 2:
        raise InputError(f"{what}: {time_s.size} samples, expected at least 2")
    if not (np.all(np.isfinite(time_s)) and np.all(np.isfinite(accel_m_s2))):
        bad = int(np.flatnonzero(~(np.isfinite(time_s) & np.isfinite(accel_m_s2)))[0])
        raise InputError(f"{what}: non-finite value at sample {bad}, expected numbers")
    if time_s[0] < 0:
        raise InputError(f"{what}: first time {float(time_s[0]):.6g} s, expected >= 0")
    d = np.diff(time_s)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0])
        raise InputError(
            f"{what}: time does not increase at sample {k + 1} "
            f"({float(time_s[k]):.6g} -> {float(time_s[k + 1]):.6g} s), expected strictly increasing time_s"
        )
    if time_s[-1] > MAX_PULSE_END_S:
        where = ("the time_s column must be in seconds (is it in ms?)" if csv else
                 "time must be in seconds (is it in ms?)")
        raise InputError(
            f"{what}: the record ends at {float(time_s[-1]):.6g} s, expected at most {MAX_PULSE_END_S:g} s "
            f"(a rear-impact sled pulse lasts {PLAUSIBLE['duration'][0] * 1e3:.3g}-"
            f"{PLAUSIBLE['duration'][1] * 1e3:.3g} ms); {where}, or cut the record")
    if np.max(np.abs(accel_m_s2)) > 1000 * G0:
        raise InputError(
            f"{what}: peak {float(np.max(np.abs(accel_m_s2))) / G0:.4g} g, expected < 1000 g "
            + ("(is the unit right? use accel_x_g for g)" if csv else "(is the unit right? bmh takes m/s^2)")
        )


def pulse_onset(time_s: np.ndarray, accel_m_s2: np.ndarray) -> float:
    """The onset of a sled pulse [s]: the time from which every time-dependent part of the
    model counts (the joints' damping schedule t1..t4).

    Definition (docs/conventions.md, "Pulse onset"): take the first sample at which |a|
    reaches :data:`ONSET_LEVEL` x the largest |a| of the record (the rising flank), then step
    back, sample by sample, while |a| keeps decreasing; the onset is the time of the sample
    where it stops -- the foot of the flank: the last sample at rest for a pulse that starts
    from rest (0 for the built-in pulses, which rise from a = 0 at t = 0; ``s`` for the same
    pulse shifted by ``s``), the last local minimum of the pre-trigger noise for a measured
    one. A pulse that is zero everywhere has its onset at 0. Scaling the pulse does not
    move its onset.
    """
    t = np.asarray(time_s, dtype=float)
    a = np.abs(np.asarray(accel_m_s2, dtype=float))
    if t.size == 0:
        return 0.0
    top = float(a.max())
    if not top > 0:
        return 0.0
    i = int(np.flatnonzero(a >= ONSET_LEVEL * top)[0])
    while i > 0 and a[i - 1] < a[i]:
        i -= 1
    return float(t[i])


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


# --------------------------------------------------------------------------- plausibility
#: Plausible rear-impact sled pulses (SI). estimate: volunteer tests run from about 4 km/h
#: (Himmetoglu et al. 2009 and the volunteer series it cites), consumer tests at 16 and
#: 24 km/h with peaks of about 10 g over about 90 ms (the IIWPG and Euro NCAP whiplash
#: sled-test protocols), the high-severity check of bmh at 35 km/h; the limits leave a factor of about
#: 2 on each side, so a pulse outside them is far more likely a unit or sign mistake than a
#: real test.
PLAUSIBLE = {
    "delta_v": (2.0 / 3.6, 60.0 / 3.6),  # m/s
    "peak": (1.0 * G0, 40.0 * G0),  # m/s^2
    "mean": (0.3 * G0, 25.0 * G0),  # m/s^2
    "duration": (0.02, 0.5),  # s
}
#: share of the pulse's velocity change that may fall after the simulated window
BEYOND_RUN_TOLERANCE = 0.01


def _describe(m: dict[str, float]) -> str:
    return (f"dV {m['delta_v'] * 3.6:.4g} km/h, peak {m['peak'] / G0:.4g} g, mean "
            f"{m['mean'] / G0:.4g} g, duration {m['duration'] * 1e3:.4g} ms")


def _limit_problems(m: dict[str, float]) -> list[str]:
    out = []
    names = {"delta_v": ("dV", 3.6, "km/h"), "peak": ("peak", 1 / G0, "g"),
             "mean": ("mean", 1 / G0, "g"), "duration": ("duration", 1e3, "ms")}
    for key, (label, f, unit) in names.items():
        lo, hi = PLAUSIBLE[key]
        if not lo <= m[key] <= hi:
            out.append(f"{label} {m[key] * f:.4g} {unit} is outside the plausible "
                       f"{lo * f:.3g}-{hi * f:.3g} {unit} of a rear-impact sled pulse ({_describe(m)})")
    return out


def pulse_problems(time_s: np.ndarray, accel_m_s2: np.ndarray, *, run_duration_s: float | None = None,
                   column: str | None = None, origin: str | None = None) -> tuple[dict[str, Any], list[str]]:
    """Metrics of a pulse and what makes it implausible for a rear impact.

    Returns ``(report, problems)``: ``report`` holds the :func:`pulse_metrics` of the part
    inside the simulated window ``[0, run_duration_s]`` (``window``) and of the whole record
    (``record``); ``problems`` is one message per limit of :data:`PLAUSIBLE` that is not met,
    each with the numbers and the likely cause, plus one if the pulse goes on after the
    window. ``column`` (the CSV column the values came from) sharpens the unit hints;
    ``origin`` is where the pulse came from -- ``"csv"`` (a file: hints name its columns),
    ``"parametric"`` (built by bmh from dV, peak and mean: no unit hints on the time axis or
    columns) or ``"array"``; None: ``"csv"`` when ``column`` is given, else ``"array"``.
    ``report["onset_s"]`` is :func:`pulse_onset`. A pulse that is zero everywhere is one
    problem (e.g. ``--pulse-scale 0``).
    """
    if origin is None:
        origin = "csv" if column is not None else "array"
    if origin not in ("csv", "parametric", "array"):
        raise ValueError(f"origin {origin!r}, expected 'csv', 'parametric' or 'array'")
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(accel_m_s2, dtype=float)
    whole = pulse_metrics(t, a)
    if run_duration_s is not None and t[-1] > run_duration_s:
        keep = t <= run_duration_s
        tw = np.append(t[keep], run_duration_s)
        aw = np.append(a[keep], np.interp(run_duration_s, t, a))
        window = pulse_metrics(tw, aw) if tw.size >= 2 else dict(whole, delta_v=0.0)
    else:
        window = whole
    report: dict[str, Any] = {"window": window, "record": whole,
                              "window_end_s": run_duration_s, "record_end_s": float(t[-1]),
                              "onset_s": pulse_onset(t, a)}
    problems: list[str] = []
    if not np.any(a != 0.0):
        problems.append(f"the pulse is zero at every sample ({_describe(whole)}): nothing moves the sled "
                        "(--pulse-scale 0?); a rear-impact pulse accelerates the struck vehicle forward")
        return report, problems
    neg = float(np.trapezoid(np.clip(a, None, 0.0), t))
    pos = float(np.trapezoid(np.clip(a, 0.0, None), t))
    if -neg > pos:
        problems.append(
            f"the sled decelerates (dV {whole['delta_v'] * 3.6:.4g} km/h, lowest "
            f"{float(a.min()) / G0:.4g} g): a rear-impact pulse accelerates the struck vehicle "
            "forward (SAE x); pass --pulse-sign -1 if your data use the opposite sign")
        return report, problems
    # a pulse outside the limits that fits them once read in another unit: name that unit
    # (not for a parametric pulse: bmh built its time axis, and it has no columns)
    if _limit_problems(whole) and origin != "parametric":
        hints = []
        if t[-1] > 1.0 and not _limit_problems(pulse_metrics(t * 1e-3, a)):
            hints.append(f"time looks like ms (the record ends at {t[-1]:.6g} 's'); "
                         + ("the time_s column must be in seconds" if origin == "csv" else "time must be in seconds"))
        maybe_g = origin == "csv" and (column == "accel_x_m_s2" or (column is None and whole["peak"] < G0))
        if maybe_g and not _limit_problems(pulse_metrics(t, a * G0)):
            hints.append(f"values look like g (peak {whole['peak']:.4g} in the {column or 'accel_x_m_s2'} "
                         "column); name the column accel_x_g if the values are in g")
        if column == "accel_x_g" and not _limit_problems(pulse_metrics(t, a / G0)):
            hints.append(f"values look like m/s^2 (peak {whole['peak'] / G0:.4g} in the accel_x_g column); "
                         "name the column accel_x_m_s2 if the values are in m/s^2")
        if hints:
            problems.append(f"{_describe(whole)}: {hints[0]}")
            return report, problems
    if run_duration_s is not None and whole["delta_v"] > 0:
        lost = whole["delta_v"] - window["delta_v"]
        if lost > BEYOND_RUN_TOLERANCE * whole["delta_v"]:
            problems.append(
                f"the pulse goes on after the simulated {run_duration_s * 1e3:.4g} ms: dV "
                f"{window['delta_v'] * 3.6:.4g} km/h inside the run, {whole['delta_v'] * 3.6:.4g} "
                f"km/h over the whole record ({t[-1] * 1e3:.6g} ms); pass a longer --duration "
                "(simulation.duration) or cut the pulse")
    problems += _limit_problems(window)  # the plausibility of what the occupant feels
    return report, problems


def check_pulse_plausible(time_s: np.ndarray, accel_m_s2: np.ndarray, *, what: str = "pulse",
                          run_duration_s: float | None = None, column: str | None = None,
                          origin: str | None = None, force: bool = False) -> tuple[dict[str, Any], list[str]]:
    """:func:`pulse_problems`, raising :class:`InputError` on the first problem unless
    ``force`` (``--force``); returns ``(report, problems)``."""
    report, problems = pulse_problems(time_s, accel_m_s2, run_duration_s=run_duration_s, column=column,
                                      origin=origin)
    if problems and not force:
        more = f" ({len(problems) - 1} more)" if len(problems) > 1 else ""
        raise InputError(f"{what}: {problems[0]}{more}; pass --force to run anyway")
    return report, problems
