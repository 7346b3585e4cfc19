"""Protocol sled pulses as data, with their corridors, and the corridor check.

Each built-in pulse is two files in ``bmh/data/pulses/``: ``<stem>.toml`` (sources of the
dV, the estimated shape and corridor, the check tolerances) and ``<stem>.csv`` (columns
``time_s, accel_x_g, corridor_lower_g, corridor_upper_g``; an empty bound = no bound at
that time). The CSV is an ordinary bmh pulse file (``bmh run --pulse``). It is generated
from the TOML by :func:`generate_csv`; the corridor points of the protocols were not found,
so every corridor is an estimate (docs/protocols.md).

:func:`check_pulse` tells whether a measured sled pulse meets a built-in one: its dV within
the tolerance and its acceleration inside the corridor after aligning both pulses at their
first crossing of the ``t0_level``.
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from bmh.env.pulse import power_triangle, pulse_metrics, read_pulse_csv
from bmh.errors import InputError
from bmh.units import G0, UNITS

#: built-in pulse name -> file stem in bmh/data/pulses
BUILTIN_PULSES = {"euroncap-mid": "euroncap_mid", "euroncap-high": "euroncap_high",
                  "iiwpg-16": "iiwpg_16", "fmvss202a": "fmvss202a"}

#: sampling interval of the generated CSV files [s]
CSV_DT_S = 1e-4


_DIM = {"delta_v": "velocity", "delta_v_tolerance": "velocity", "duration": "time",
        "time_margin": "time", "peak": "acceleration", "mean": "acceleration",
        "accel_margin": "acceleration", "t0_level": "acceleration"}


def _si(q: dict[str, Any], what: str) -> float:
    """A ``{value, unit}`` quantity in SI; ``what`` ends with the key (its dimension)."""
    table = UNITS[_DIM[what.rsplit(".", 1)[-1]]]
    unit = q["unit"]
    if unit not in table:
        raise InputError(f"{what}: unit {unit!r}, expected one of {sorted(table)}")
    return float(q["value"]) * table[unit]


@dataclass(frozen=True)
class BuiltinPulse:
    """A built-in protocol pulse: nominal acceleration and corridor (SI, NaN = no bound)."""

    name: str
    meta: dict[str, Any]
    time_s: np.ndarray
    accel_m_s2: np.ndarray
    lower_m_s2: np.ndarray
    upper_m_s2: np.ndarray
    csv_path: Path

    @property
    def delta_v_m_s(self) -> float:
        return _si(self.meta["shape"]["delta_v"], f"{self.name}.delta_v")

    @property
    def delta_v_tolerance_m_s(self) -> float:
        return _si(self.meta["check"]["delta_v_tolerance"], f"{self.name}.delta_v_tolerance")

    @property
    def t0_level_m_s2(self) -> float:
        return _si(self.meta["corridor"]["t0_level"], f"{self.name}.t0_level")


def _stem(name: str) -> str:
    try:
        return BUILTIN_PULSES[name]
    except KeyError:
        raise InputError(f"pulse {name!r}: unknown built-in pulse, expected one of "
                         f"{', '.join(sorted(BUILTIN_PULSES))}") from None


def pulse_meta(name: str) -> dict[str, Any]:
    """The TOML metadata of built-in pulse ``name``."""
    text = resources.files("bmh.data").joinpath(f"pulses/{_stem(name)}.toml").read_text()
    return tomllib.loads(text)


def nominal_shape(meta: dict[str, Any], dt_s: float = CSV_DT_S) -> tuple[np.ndarray, np.ndarray]:
    """The nominal pulse of a pulse TOML (SI): a power triangle (bmh.env.pulse) with the
    file's dV, peak, peak time and either its duration or its mean (mean := dV/duration)."""
    s = meta["shape"]
    if s.get("kind") != "power_triangle":
        raise InputError(f"pulse shape kind {s.get('kind')!r}: expected 'power_triangle'")
    dv = _si(s["delta_v"], "delta_v")
    peak = _si(s["peak"], "peak")
    mean = dv / _si(s["duration"], "duration") if "duration" in s else _si(s["mean"], "mean")
    return power_triangle(dv, peak, mean, float(s["peak_time_fraction"]["value"]), dt_s=dt_s)


def corridor(meta: dict[str, Any], t: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Estimated corridor of a nominal pulse: the largest / smallest nominal value within
    +-time_margin, plus / minus accel_margin. The lower bound exists only where it is above
    zero; without a down-slope corridor both bounds end time_margin after the peak; the
    upper bound ends time_margin after the pulse. NaN = no bound."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    c = meta["corridor"]
    dt = float(t[1] - t[0])
    k = round(_si(c["time_margin"], "time_margin") / dt)
    m = _si(c["accel_margin"], "accel_margin")
    hi = maximum_filter1d(a, 2 * k + 1, mode="constant", cval=0.0) + m
    lo = minimum_filter1d(a, 2 * k + 1, mode="constant", cval=0.0) - m
    lo = np.where(lo > 0.0, lo, np.nan)
    nz = np.flatnonzero(a > 0)
    t_end = float(t[nz[-1]]) + k * dt
    hi = np.where(t <= t_end + 0.5 * dt, hi, np.nan)
    if not c["down_slope"]:
        t_cut = float(t[int(np.argmax(a))]) + k * dt
        hi = np.where(t <= t_cut + 0.5 * dt, hi, np.nan)
        lo = np.where(t <= t_cut + 0.5 * dt, lo, np.nan)
    return lo, hi


def generate_csv(name: str) -> str:
    """The text of ``<stem>.csv`` for built-in pulse ``name`` (from its TOML)."""
    meta = pulse_meta(name)
    t, a = nominal_shape(meta)
    lo, hi = corridor(meta, t, a)
    k = round(_si(meta["corridor"]["time_margin"], "time_margin") / CSV_DT_S)
    n = t.size + k + 10  # a few ms of zero after the pulse
    t = np.arange(n) * CSV_DT_S
    pad = n - a.size
    a, lo, hi = (np.concatenate([x, np.full(pad, fill)]) for x, fill in
                 ((a, 0.0), (lo, np.nan), (hi, np.nan)))
    buf = io.StringIO()
    buf.write(f"# {meta['meta']['title']} ({name}); generated by "
              "bmh.protocols.pulses.generate_csv from the .toml of the same name\n")
    buf.write("# shape and corridor are ESTIMATES (protocol corridor points not found); "
              "sources in the .toml\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["time_s", "accel_x_g", "corridor_lower_g", "corridor_upper_g"])

    def g(x: float) -> str:
        return "" if math.isnan(x) else f"{x / G0:.6f}"

    for i in range(n):
        w.writerow([f"{t[i]:.4f}", g(a[i]), g(lo[i]), g(hi[i])])
    return buf.getvalue()


@cache
def load_pulse(name: str) -> BuiltinPulse:
    """Built-in pulse ``name`` (one of :data:`BUILTIN_PULSES`) with its corridor."""
    meta = pulse_meta(name)
    res = resources.files("bmh.data").joinpath(f"pulses/{_stem(name)}.csv")
    path = Path(str(res))
    rows = list(csv.DictReader(r for r in res.read_text().splitlines() if not r.startswith("#")))

    def col(key: str) -> np.ndarray:
        return np.array([float(r[key]) * G0 if r[key] != "" else np.nan for r in rows])

    return BuiltinPulse(name, meta, np.array([float(r["time_s"]) for r in rows]),
                        col("accel_x_g"), col("corridor_lower_g"), col("corridor_upper_g"),
                        path)


@dataclass
class PulseCheck:
    """Outcome of :func:`check_pulse`: ``ok``, the failed criteria and the pulse metrics
    (SI: ``delta_v`` m/s, ``peak`` and ``mean`` m/s^2, ``duration`` s)."""

    against: str
    ok: bool
    metrics: dict[str, float]
    failures: list[str] = field(default_factory=list)
    details: dict[str, Any] = field(default_factory=dict)

    def report(self) -> str:
        m = self.metrics
        lines = [f"pulse check against {self.against}: {'PASS' if self.ok else 'FAIL'}",
                 (f"  dV {m['delta_v'] * 3.6:.2f} km/h (expected {self.details['delta_v_expected_kmh']:.2f} "
                  f"+- {self.details['delta_v_tolerance_kmh']:.2f} km/h), peak {m['peak'] / G0:.2f} g, "
                  f"mean {m['mean'] / G0:.2f} g, duration {m['duration'] * 1e3:.1f} ms"),
                 (f"  corridor (estimate): {'inside' if self.details['inside_corridor'] else 'outside'}"
                  f" ({self.details['corridor_points']} points checked, aligned at the first "
                  f"{self.details['t0_level_g']:g} g crossing, shift {self.details['shift_s'] * 1e3:+.1f} ms)"
                  if self.details.get("shift_s") is not None else
                  "  corridor (estimate): not checked (the pulse never reaches the alignment level)")]
        lines += [f"  FAILED {f}" for f in self.failures]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        from bmh.fsutil import json_safe

        return json_safe({"against": self.against, "ok": self.ok, "metrics": self.metrics,
                          "failures": self.failures, "details": self.details})


def _first_crossing(t: np.ndarray, a: np.ndarray, level: float) -> float | None:
    idx = np.flatnonzero(a >= level)
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - a[i - 1]) * (t[i] - t[i - 1]) / (a[i] - a[i - 1]))


def check_pulse(time_s: Any, accel_m_s2: Any, against: str) -> PulseCheck:
    """Check a sled pulse (SI arrays) against built-in pulse ``against``.

    Criteria: ``delta_v`` within the tolerance of the built-in's dV; ``corridor``: after
    shifting the pulse in time so that its first crossing of ``t0_level`` coincides with
    the nominal one's, the acceleration (linear interpolation) lies within the corridor
    bounds at every corridor sample.
    """
    ref = load_pulse(against)
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(accel_m_s2, dtype=float)
    m = pulse_metrics(t, a)
    failures: list[str] = []
    dv_nom, tol = ref.delta_v_m_s, ref.delta_v_tolerance_m_s
    details: dict[str, Any] = {"delta_v_expected_kmh": dv_nom * 3.6,
                               "delta_v_tolerance_kmh": tol * 3.6,
                               "t0_level_g": ref.t0_level_m_s2 / G0,
                               "corridor_provenance": ref.meta["meta"]["provenance"]}
    if abs(m["delta_v"] - dv_nom) > tol + 1e-12:
        failures.append(f"delta_v: {m['delta_v'] * 3.6:.2f} km/h, expected "
                        f"{dv_nom * 3.6:.2f} +- {tol * 3.6:.2f} km/h")
    t0_user = _first_crossing(t, a, ref.t0_level_m_s2)
    t0_nom = _first_crossing(ref.time_s, ref.accel_m_s2, ref.t0_level_m_s2)
    assert t0_nom is not None
    inside = False
    if t0_user is None:
        details["shift_s"] = None
        failures.append(f"corridor: the pulse never reaches {ref.t0_level_m_s2 / G0:g} g "
                        f"(peak {m['peak'] / G0:.2f} g)")
    else:
        shift = t0_nom - t0_user
        details["shift_s"] = shift
        tc = ref.time_s
        au = np.interp(tc - shift, t, a, left=0.0, right=0.0)
        has_lo, has_hi = ~np.isnan(ref.lower_m_s2), ~np.isnan(ref.upper_m_s2)
        below = has_lo & (au < np.where(has_lo, ref.lower_m_s2, 0.0))
        above = has_hi & (au > np.where(has_hi, ref.upper_m_s2, 0.0))
        details["corridor_points"] = int((has_lo | has_hi).sum())
        for mask, word, bound in ((below, "below the lower", ref.lower_m_s2),
                                  (above, "above the upper", ref.upper_m_s2)):
            if mask.any():
                idx = np.flatnonzero(mask)
                j = int(idx[np.argmax(np.abs(au[idx] - bound[idx]))])
                failures.append(
                    f"corridor: {word} bound from {tc[idx[0]] * 1e3:.1f} to "
                    f"{tc[idx[-1]] * 1e3:.1f} ms (worst at {tc[j] * 1e3:.1f} ms: "
                    f"{au[j] / G0:.2f} g vs bound {bound[j] / G0:.2f} g)")
        inside = not (below.any() or above.any())
    details["inside_corridor"] = inside
    return PulseCheck(against, not failures, m, failures, details)


def check_pulse_file(path: str | Path, against: str) -> PulseCheck:
    """:func:`check_pulse` on a pulse CSV (``time_s`` and ``accel_x_m_s2`` or ``accel_x_g``)."""
    t, a = read_pulse_csv(path)
    return check_pulse(t, a, against)
