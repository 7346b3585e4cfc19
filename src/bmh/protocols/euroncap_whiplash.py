"""Euro NCAP rear impact (whiplash) 2026: scoring of criterion values, as the official
calculator scores them.

The limits are data (``bmh/data/protocols/euroncap_whiplash_2026.toml``, every row sourced
to the official Euro NCAP rating calculator ``euroncap_rating_2026`` 5.4.9); the rules are
written here once (docs/protocols.md):

- values are rounded to 2 decimals (half-up) in the protocol's unit, and so are the band
  thresholds ``HPL + k (LPL - HPL) / 3`` (k = 0..3);
- colour bands closed on the left, open on the right: ``v < HPL`` green 100 %,
  ``< HPL + 1/3`` yellow 80 %, ``< HPL + 2/3`` orange 40 %, ``< LPL`` brown 20 %, else red
  0 %; for a criterion whose HPL is above its LPL (effective height) the bands run the other
  way (``v > threshold``); HPL == LPL is pass/fail (``v < limit`` passes);
- capping: ``v >= capping limit``; T1 acceleration and T-HRC start cap only together;
- pulse points = mean of the NIC, Fx(+), Fz scores x 1.5 (0 when capped);
- static front geometry (per seat): lowest of the four geometry scores x 0.5.

Values passed to :func:`score_pulse` are SI (see :data:`CRITERIA`); they are converted to
the protocol unit only for the comparison.

No code of the official calculator is used here; ``tests/test_protocols_scoring.py``
compares against it.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from decimal import ROUND_HALF_UP, Decimal
from functools import lru_cache
from importlib import resources
from typing import Any

from bmh.errors import InputError
from bmh.units import DEG, G0

LIMITS_FILE = "protocols/euroncap_whiplash_2026.toml"
PULSES = ("mid", "high")

#: bmh criterion name -> (SI unit of the value passed in, description). Force and moment
#: magnitudes are positive numbers (the size of the load in the named direction).
CRITERIA: dict[str, tuple[str, str]] = {
    "NIC": ("m^2/s^2", "NIC max up to the end of head-restraint contact"),
    "Nkm": ("1", "Nkm max up to the end of head-restraint contact"),
    "head_rebound_velocity": ("m/s", "head rebound velocity"),
    "upper_neck_fx_pos": ("N", "upper-neck shear Fx, largest positive value (head pushed forward by the neck)"),
    "upper_neck_fx_neg": ("N", "upper-neck shear Fx, magnitude of the largest negative value"),
    "upper_neck_fz": ("N", "upper-neck tension Fz, largest positive value"),
    "upper_neck_my_ext": ("N*m", "upper-neck extension moment, magnitude (My < 0 in bmh axes)"),
    "upper_neck_my_flex": ("N*m", "upper-neck flexion moment, magnitude (My > 0 in bmh axes)"),
    "lower_neck_fx_abs": ("N", "lower-neck shear Fx, largest magnitude"),
    "lower_neck_my_ext": ("N*m", "lower-neck extension moment, magnitude"),
    "lower_neck_my_flex": ("N*m", "lower-neck flexion moment, magnitude"),
    "t1_accel_x": ("m/s^2", "T1 x-acceleration, largest positive value"),
    "t_hrc_start": ("s", "time of the first head-restraint contact (math.inf: no contact)"),
    "seatback_rotation": ("rad", "seat-back dynamic rotation, largest rearward value"),
}

#: accepted spellings -> canonical name
ALIASES = {"upper_neck_fx": "upper_neck_fx_pos", "nkm": "Nkm", "nic": "NIC"}

GEOMETRY: dict[str, tuple[str, str]] = {
    "effective_height_test": ("m", "effective height of the head restraint, test position"),
    "effective_height_lowest": ("m", "effective height, lowest and rearmost position"),
    "backset_test": ("m", "backset, test position"),
    "backset_lowest": ("m", "backset, lowest and rearmost position"),
}

#: protocol unit -> factor from the SI value to that unit
_TO_UNIT = {"m^2/s^2": 1.0, "1": 1.0, "m/s": 1.0, "N": 1.0, "N*m": 1.0, "g": 1.0 / G0,
            "ms": 1e3, "deg": 1.0 / DEG, "mm": 1e3}

COLOUR_SCORE = {"green": 100.0, "yellow": 80.0, "orange": 40.0, "brown": 20.0, "red": 0.0}

_GUARD = Decimal("1e-9")


def round_half_up(x: float | Decimal, digits: int = 2) -> Decimal:
    """Decimal half-up rounding as a spreadsheet's ROUND does it.

    The binary value is first snapped to 9 decimals (removing float noise such as
    15.329999999999998 for 15.33), then rounded half-up to ``digits`` decimals.
    """
    d = x if isinstance(x, Decimal) else Decimal(float(x))
    d = d.quantize(_GUARD, rounding=ROUND_HALF_UP)
    return d.quantize(Decimal(1).scaleb(-digits), rounding=ROUND_HALF_UP)


@dataclass(frozen=True)
class Limit:
    """One row of the limits table (values in the protocol unit ``unit``)."""

    key: str
    calculator: str
    unit: str
    hpl: float | None
    lpl: float | None
    capping: float | None
    source: str
    note: str = ""

    @property
    def scored(self) -> bool:
        return self.hpl is not None and self.lpl is not None

    def thresholds(self) -> list[Decimal]:
        """The four band edges HPL, HPL + 1/3, HPL + 2/3, LPL (2 decimals)."""
        assert self.hpl is not None and self.lpl is not None
        h, lo = Decimal(repr(self.hpl)), Decimal(repr(self.lpl))
        return [round_half_up(h + k * (lo - h) / 3) for k in range(4)]

    def thresholds_si(self) -> list[float]:
        return [float(t) / _TO_UNIT[self.unit] for t in self.thresholds()]


@dataclass
class CriterionScore:
    """Assessment of one criterion.

    ``value`` is the SI value passed in (``None`` = not assessed); ``value_protocol`` the
    value in the protocol unit rounded to 2 decimals as the calculator uses it.
    ``colour`` is the band colour (``None`` if not assessed), ``score_pct`` the band score
    (``None`` for capping-only rows), ``capped`` whether the value reaches the capping limit.
    """

    key: str
    limit: Limit
    value: float | None
    value_protocol: float | None
    colour: str | None
    score_pct: float | None
    capped: bool
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        lim = self.limit
        out: dict[str, Any] = {
            "value_si": self.value if self.value is None or math.isfinite(self.value) else None,
            "unit_si": CRITERIA.get(self.key, GEOMETRY.get(self.key, ("", "")))[0],
            "value": self.value_protocol, "unit": lim.unit, "colour": self.colour,
            "score_pct": self.score_pct, "capped": self.capped,
            "hpl": lim.hpl, "lpl": lim.lpl, "capping_limit": lim.capping,
            "thresholds": [float(t) for t in lim.thresholds()] if lim.scored else None,
            "source": lim.source,
        }
        if self.note or lim.note:
            out["note"] = "; ".join(x for x in (self.note, lim.note) if x)
        return out


@dataclass
class PulseScore:
    """Score of one dynamic pulse: ``points`` (0 - max_points), ``capped``, ``criteria``."""

    pulse: str
    points: float
    max_points: float
    capped: bool
    capped_by: list[str]
    neck_score_pct: float
    criteria: dict[str, CriterionScore] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"pulse": self.pulse, "points": self.points, "max_points": self.max_points,
                "capped": self.capped, "capped_by": list(self.capped_by),
                "neck_score_pct": self.neck_score_pct,
                "criteria": {k: c.to_dict() for k, c in self.criteria.items()}}


@dataclass
class GeometryScore:
    """Static front-seat geometry of one seat: ``points`` (0 - 0.5) and its criteria."""

    points: float
    max_points: float
    score_pct: float
    criteria: dict[str, CriterionScore] = field(default_factory=dict)
    assumptions: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"points": self.points, "max_points": self.max_points,
                "score_pct": self.score_pct,
                "criteria": {k: c.to_dict() for k, c in self.criteria.items()},
                "assumptions": list(self.assumptions)}


def _num(v: Any) -> float | None:
    if isinstance(v, float) and math.isnan(v):
        return None
    return float(v)


@lru_cache(maxsize=1)
def load_limits() -> dict[str, Any]:
    """The limits table: ``{"meta", "pulses": {pulse: {..., "criteria": {key: Limit}}},
    "static_front": {..., "criteria": {key: Limit}}}``."""
    raw = tomllib.loads(resources.files("bmh.data").joinpath(LIMITS_FILE).read_text())

    def limits(rows: list[dict[str, Any]]) -> dict[str, Limit]:
        return {r["key"]: Limit(r["key"], r["calculator"], r["unit"], _num(r["hpl"]),
                                _num(r["lpl"]), _num(r["capping"]), r["source"],
                                r.get("note", "")) for r in rows}

    pulses = {}
    for name, p in raw["pulses"].items():
        pulses[name] = {**{k: v for k, v in p.items() if k != "criteria"},
                        "criteria": limits(p["criteria"])}
    sf = raw["static_front"]
    static = {**{k: v for k, v in sf.items() if k != "criteria"},
              "criteria": limits(sf["criteria"])}
    return {"meta": raw["meta"], "pulses": pulses, "static_front": static}


def _colour(lim: Limit, v: Decimal) -> str:
    t = lim.thresholds()
    bands = ("green", "yellow", "orange", "brown")
    assert lim.hpl is not None and lim.lpl is not None
    if lim.hpl == lim.lpl:  # a single pass/fail limit: a value at the limit fails
        return "green" if v < t[0] else "red"
    if lim.hpl < lim.lpl:  # lower is better; intervals closed left, open right
        for edge, colour in zip(t, bands):
            if v < edge:
                return colour
        return "red"
    for edge, colour in zip(t, bands):  # higher is better (effective height)
        if v > edge:
            return colour
    return "red"


def assess(lim: Limit, value: float | None) -> CriterionScore:
    """Colour, band score and capping of one value (SI) against one limit row."""
    if value is None:
        return CriterionScore(lim.key, lim, None, None, None, None, False, "not assessed")
    v_si = float(value)
    if math.isnan(v_si):
        raise InputError(f"criterion {lim.key!r}: NaN, expected a number or None")
    if math.isinf(v_si):
        if not (lim.key == "t_hrc_start" and v_si > 0):
            raise InputError(f"criterion {lim.key!r}: {v_si}, expected a finite number")
        # no head-restraint contact at all: later than any limit
        capped = lim.capping is not None
        return CriterionScore(lim.key, lim, v_si, None, "red" if capped else None, None,
                              capped, "no head-restraint contact")
    v = round_half_up(v_si * _TO_UNIT[lim.unit])
    capped = lim.capping is not None and v >= round_half_up(lim.capping)
    if lim.scored:
        colour = _colour(lim, v)
        pct: float | None = COLOUR_SCORE[colour]
    else:
        colour, pct = ("red" if capped else "green"), None
    return CriterionScore(lim.key, lim, v_si, float(v), colour, pct, capped)


def _canonical(values: Mapping[str, Any], allowed: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in values.items():
        key = ALIASES.get(k, k)
        if key not in allowed:
            raise InputError(f"criterion {k!r}: unknown, expected one of {sorted(allowed)}")
        if key in out:
            raise InputError(f"criterion {key!r}: given twice (also as an alias)")
        out[key] = v
    return out


def score_pulse(pulse: str, values: Mapping[str, float | None]) -> PulseScore:
    """Score one Euro NCAP whiplash pulse.

    Parameters
    ----------
    pulse : {"mid", "high"}
        Rear-Mid (16 km/h) or Rear-High (24 km/h).
    values : mapping
        Criterion name -> value in SI (names and units in :data:`CRITERIA`; aliases in
        :data:`ALIASES`). ``NIC``, ``upper_neck_fx_pos`` and ``upper_neck_fz`` are
        required; any other criterion may be missing or ``None`` (not assessed: it cannot
        cap). ``t_hrc_start = math.inf`` means no head-restraint contact.

    Returns
    -------
    PulseScore
        ``.points`` (0-1.5), ``.capped``, ``.criteria[name].colour`` / ``.score_pct``.
    """
    limits = load_limits()
    if pulse not in limits["pulses"]:
        raise InputError(f"pulse {pulse!r}: unknown, expected one of {sorted(limits['pulses'])}")
    p = limits["pulses"][pulse]
    vals = _canonical(values, CRITERIA)
    table: dict[str, Limit] = p["criteria"]
    for k in vals:
        if k not in table:
            raise InputError(f"criterion {k!r}: not assessed in the {pulse} pulse "
                             f"(criteria: {sorted(table)})")
    for k in p["scoring"]:
        if vals.get(k) is None:
            raise InputError(f"criterion {k!r}: missing, the {pulse} pulse score needs "
                             f"{p['scoring']}")
    crit = {k: assess(lim, vals.get(k)) for k, lim in table.items()}
    coupled = list(p["coupled_capping"])
    both = all(crit[k].capped for k in coupled)
    for k in coupled:  # coupled pair: capping (and red) only together
        c = crit[k]
        if c.value is not None:
            c.colour = "red" if both else "green"
        if c.capped and not both:
            other = [o for o in coupled if o != k]
            c.note = "; ".join(x for x in (c.note, f"at or above its capping limit, but it caps "
                                           f"only together with {', '.join(other)}") if x)
    capped_by = [k for k, c in crit.items() if c.capped and k not in coupled]
    if both:
        capped_by += coupled
    scores = [crit[k].score_pct for k in p["scoring"]]
    mean = round_half_up(Decimal(repr(sum(scores))) / len(scores), 5)  # type: ignore[arg-type]
    max_points = float(p["max_points"]["value"])
    pts = round_half_up(mean * Decimal(repr(max_points)) / 100, 5)
    points = 0.0 if capped_by else float(round_half_up(pts, 4))
    return PulseScore(pulse, points, max_points, bool(capped_by), capped_by, float(mean), crit)


def score_geometry(effective_height: float, backset: float, *,
                   effective_height_lowest: float | None = None,
                   backset_lowest: float | None = None) -> GeometryScore:
    """Static front-seat geometry score of one seat (0-0.5 points).

    Parameters
    ----------
    effective_height, backset : float
        Effective height and backset of the head restraint in the test position [m]
        (H-point machine with head-restraint measuring device).
    effective_height_lowest, backset_lowest : float, optional
        The same in the lowest and rearmost position; default: the test-position values
        (a head restraint that cannot be adjusted -- stated in ``assumptions``).
    """
    sf = load_limits()["static_front"]
    assumptions = []
    if effective_height_lowest is None:
        effective_height_lowest = effective_height
        assumptions.append("effective height in the lowest and rearmost position taken equal "
                           "to the test position (the seat file has one head-restraint position)")
    if backset_lowest is None:
        backset_lowest = backset
        assumptions.append("backset in the lowest and rearmost position taken equal to the "
                           "test position (the seat file has one head-restraint position)")
    vals = {"effective_height_test": effective_height, "effective_height_lowest": effective_height_lowest,
            "backset_test": backset, "backset_lowest": backset_lowest}
    for k, v in vals.items():
        if v is None or not math.isfinite(float(v)):
            raise InputError(f"geometry {k!r}: {v!r}, expected a finite length in m")
    crit = {k: assess(lim, vals[k]) for k, lim in sf["criteria"].items()}
    pcts = [c.score_pct for c in crit.values() if c.score_pct is not None]
    if len(pcts) != len(crit):  # every geometry value was checked finite above: each is assessed
        raise InputError(f"geometry: not every criterion could be assessed ({sorted(crit)})")
    pct = min(pcts)
    max_points = float(sf["max_points_per_seat"]["value"])
    pts = round_half_up(Decimal(repr(pct)) * Decimal(repr(max_points)) / 100, 5)
    return GeometryScore(float(round_half_up(pts, 4)), max_points, float(pct), crit, assumptions)
