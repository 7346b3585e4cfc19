"""A physical test beside the simulations: an ISO-MME test folder, its channels mapped to
bmh's, overlaid on the comparison's curves and rated against each seat with ISO/TS 18571.

The folder is read with :func:`bmh.io.isomme.read_isomme` (pyisomme, the usual reader, does
not install beside NumPy 2: docs/criteria.md). A channel is taken by the parts of its
16-character code that say *what* is measured -- main location, fine locations 1 and 2,
physical dimension, direction (:data:`TEST_CHANNELS`, the codes of
:data:`bmh.io.isomme.CHANNEL_SPECS`) -- whatever its test object, position, fine location 3
(the occupant: ``B3`` a BioRID II, ``VH`` bmh's human model) and filter class. Values are
converted from the unit in the channel's header (:data:`UNITS_TO_SI`); signs are SAE J211 in
ISO-MME as in bmh. The rating (:func:`bmh.rating.iso18571`, reference = the test,
comparison = the seat's simulation) runs on the common time span of both, the test
interpolated onto the simulation's samples, both filtered with the curve's CFC.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bmh.errors import InputError

__all__ = ["TEST_CHANNELS", "UNITS_TO_SI", "TestData", "load_test", "rate_against_test", "test_curve"]

#: bmh channels a test can give (each named by its ISO-MME code in bmh.io.isomme.CHANNEL_SPECS)
TEST_CHANNELS = ("head_rel_t1_rot_deg", "t1_accel_x_m_s2", "head_accel_x_m_s2", "upper_neck_fx_n",
                 "upper_neck_fz_n", "upper_neck_my_nm", "lower_neck_fx_n", "lower_neck_my_nm")

#: ISO-MME unit spelling -> (physical dimension code, factor to SI; angles to rad)
UNITS_TO_SI: dict[str, tuple[str, float]] = {
    "m/(s*s)": ("AC", 1.0), "m/s^2": ("AC", 1.0), "m/s2": ("AC", 1.0), "g": ("AC", 9.80665),
    "N": ("FO", 1.0), "kN": ("FO", 1e3), "Nm": ("MO", 1.0), "N*m": ("MO", 1.0), "kNm": ("MO", 1e3),
    "rad": ("AN", 1.0), "deg": ("AN", math.pi / 180.0),
}


@dataclass
class TestData:
    """The mapped channels of an ISO-MME test: ``channels[bmh name] = (time_s, values)`` in
    bmh's units (SI; deg for ``*_deg``); ``codes[bmh name]`` the ISO-MME code it came from,
    ``units[bmh name]`` the unit in its header."""

    folder: str
    test_number: str
    channels: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    codes: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    unmapped: list[str] = field(default_factory=list)

    def describe(self) -> dict[str, Any]:
        return {"folder": self.folder, "test_number": self.test_number,
                "channels": {n: {"code": self.codes[n], "unit_in_file": self.units[n]} for n in self.channels},
                "not_used": list(self.unmapped)}


def load_test(folder: str | Path) -> TestData:
    """Read the ISO-MME test ``folder`` and map its channels to bmh's (module docstring).

    Raises
    ------
    InputError
        Unreadable folder, a mapped channel with a unit of another dimension or an unknown
        unit, two channels for one bmh channel, or no channel bmh can use.
    """
    from bmh.io.isomme import CHANNEL_SPECS, read_isomme

    test = read_isomme(folder)
    wanted = {}
    for name in TEST_CHANNELS:
        s = CHANNEL_SPECS[name]
        wanted[(s.main, s.fine1, s.fine2, s.dimension, s.direction)] = name
    out = TestData(str(folder), test.test_number)
    for code, ch in test.channels.items():
        found = wanted.get((code[2:6], code[6:8], code[8:10], code[12:14], code[14]))
        if found is None:
            out.unmapped.append(code)
            continue
        name = found
        if name in out.channels:
            raise InputError(f"ISO-MME test {test.test_number!r}: channels {out.codes[name]!r} and {code!r} "
                             f"both give {name}; expected one channel per quantity")
        unit = ch.unit.strip()
        if unit not in UNITS_TO_SI:
            raise InputError(f"ISO-MME test {test.test_number!r}, channel {code!r}: unit {unit!r} is unknown; "
                             f"expected one of {', '.join(UNITS_TO_SI)}")
        dim, factor = UNITS_TO_SI[unit]
        if dim != code[12:14]:
            raise InputError(f"ISO-MME test {test.test_number!r}, channel {code!r}: unit {unit!r} is not a "
                             f"unit of its dimension {code[12:14]!r}; expected a unit of that dimension")
        x = np.asarray(ch.values, dtype=float) * factor
        if name.endswith("_deg"):
            x = x * 180.0 / math.pi
        if not np.all(np.isfinite(x)):
            raise InputError(f"ISO-MME test {test.test_number!r}, channel {code!r}: non-finite samples")
        out.channels[name] = (np.asarray(ch.time_s, dtype=float), x)
        out.codes[name] = code
        out.units[name] = unit
    if not out.channels:
        raise InputError(f"ISO-MME test {test.test_number!r} ({folder!s}): none of its {len(test.channels)} "
                         f"channels is one bmh compares ({', '.join(TEST_CHANNELS)}, by their ISO-MME "
                         "codes, docs/seats.md)")
    return out


def test_curve(test: TestData, channel: str, cfc: int | None) -> tuple[np.ndarray, np.ndarray] | None:
    """The test's curve of ``channel`` in the units of :func:`bmh.compare.curves.curve`
    (T1 acceleration in g), filtered with ``cfc``; None if the test lacks it."""
    from bmh.signal import cfc_filter, sample_interval_s
    from bmh.units import G0

    if channel not in test.channels:
        return None
    t, x = test.channels[channel]
    if cfc is not None:
        try:
            x = cfc_filter(x, 1.0 / sample_interval_s(t), cfc)
        except InputError as exc:
            raise InputError(f"ISO-MME test {test.test_number!r}, channel {test.codes[channel]!r}: {exc}") from None
    return t, (x / G0 if channel == "t1_accel_x_m_s2" else x)


def rate_against_test(test: TestData, ds: Any, curves: Mapping[str, int | None]) -> dict[str, Any]:
    """ISO/TS 18571 rating of the simulation ``ds`` against the test, per channel of
    ``curves`` (channel -> CFC) that both have: ``{channel: {overall, corridor, phase,
    magnitude, slope, window_s}}``."""
    from bmh.compare.curves import curve
    from bmh.rating import iso18571

    out: dict[str, Any] = {}
    t_sim = np.asarray(ds["time_s"].values, dtype=float)
    for channel, cfc in curves.items():
        tc = test_curve(test, channel, cfc)
        if tc is None or channel not in ds.variables:
            continue
        tt, yt = tc
        lo, hi = max(t_sim[0], tt[0]), min(t_sim[-1], tt[-1])
        sel = (t_sim >= lo - 1e-12) & (t_sim <= hi + 1e-12)
        if sel.sum() < 20:
            out[channel] = {"overall": None, "reason": f"the test and the run overlap in {int(sel.sum())} samples; "
                                                       "expected at least 20"}
            continue
        ref = np.interp(t_sim[sel], tt, yt)
        try:
            r = iso18571(t_sim[sel], ref, curve(ds, channel, cfc)[sel])
        except InputError as exc:  # e.g. a constant test channel: the metric is undefined
            out[channel] = {"overall": None, "reason": str(exc)}
            continue
        out[channel] = {"overall": r.overall, "corridor": r.corridor, "phase": r.phase,
                        "magnitude": r.magnitude, "slope": r.slope,
                        "window_s": [float(t_sim[sel][0]), float(t_sim[sel][-1])]}
    return out
