"""The protocols' scoring of one pulse's measures (score.json entries) and what is scored
over all pulses; the hooks :data:`bmh.protocols.registry.PROTOCOLS` names."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from bmh.protocols import euroncap_whiplash as ew
from bmh.protocols import measures as M
from bmh.units import DEG, G0

#: IIWPG thresholds: recollections found in no primary source [UNVERIFIED] (docs/protocols.md)
IIWPG_THRESHOLDS: dict[str, dict[str, Any]] = {
    "t1_accel_x": {"limits": [9.5], "unit": "g", "meaning": "seat design parameter: pass below 9.5 g"},
    "t_hrc_start": {"limits": [70.0], "unit": "ms", "meaning": "seat design parameter: pass below 70 ms"},
    "upper_neck_fx_pos": {"limits": [340.0, 730.0], "unit": "N", "meaning": "neck force: low / moderate / high shear"},
    "upper_neck_fz": {"limits": [475.0, 1130.0], "unit": "N", "meaning": "neck force: low / moderate / high tension"},
}
IIWPG_STATUS = ("UNVERIFIED: recollection of the IIWPG/IIHS thresholds, found in no primary "
                "source; no verdict is given")

#: FMVSS 202a S4.3.1 limits (sourced: 49 CFR 571.202a, quoted text)
FMVSS_LIMITS = {
    "head_torso_rotation": {"limit": 12.0, "unit": "deg",
                            "source": "SRC: 49 CFR 571.202a S4.3.1(a) (head-to-torso rotation <= 12 deg)"},
    "HIC15": {"limit": 500.0, "unit": "1", "source": "SRC: 49 CFR 571.202a S4.3.1(b) (HIC15 <= 500)"},
}

_UNIT_FROM_SI = {"m^2/s^2": 1.0, "1": 1.0, "m/s": 1.0, "N": 1.0, "N*m": 1.0, "g": 1 / G0,
                 "ms": 1e3, "deg": 1 / DEG, "mm": 1e3}
_SI_TO_REPORT = {"m/s^2": ("g", 1 / G0), "s": ("ms", 1e3), "rad": ("deg", 1 / DEG)}


def _report_value(m: M.Measure) -> tuple[float | None, str]:
    unit, f = _SI_TO_REPORT.get(m.unit, (m.unit, 1.0))
    v = m.value
    return (None if v is None or not math.isfinite(v) else v * f), unit


def effective_height_mm(seat: Mapping[str, Any]) -> float | None:
    """Euro NCAP effective height from the run's seat summary [mm], or None.

    Effective height = distance from the H-point to the top of the head restraint along the
    torso line: the projection of (head-restraint top - H-point) on the unit vector that
    points up the torso line, reclined ``back_angle_deg`` from vertical. bmh's H-point is
    the occupant's hip joint centre (``seat.h_point_xz_mm``), the torso angle the seat-back
    face angle (``seat.back_angle_deg``): the H-point machine is not modelled.
    """
    top, hp, ang = seat.get("head_restraint_top_xz_mm"), seat.get("h_point_xz_mm"), seat.get("back_angle_deg")
    if top is None or hp is None or ang is None:
        return None
    dx = float(top[0]) - float(hp[0])
    dh = -(float(top[1]) - float(hp[1]))  # z is down: height = -z
    a = math.radians(float(ang))
    return -dx * math.sin(a) + dh * math.cos(a)


def _geometry(summary: Mapping[str, Any]) -> dict[str, Any]:
    seat = summary.get("seat") or {}
    if seat.get("head_restraint") is False:
        return {"assessed": False, "points": None, "max_points": 1.0,
                "reason": "not assessed: the seat has no head restraint"}
    b = seat.get("backset_mm")
    h = effective_height_mm(seat)
    if b is None or h is None:
        return {"assessed": False, "points": None, "max_points": 1.0,
                "reason": "not assessed: the run's summary gives no head-restraint placement "
                          "(seat.backset_mm, seat.head_restraint_top_xz_mm, seat.h_point_xz_mm, "
                          "seat.back_angle_deg)"}
    g = ew.score_geometry(float(h) * 1e-3, float(b) * 1e-3)
    seats = {"driver": g.to_dict(), "front_passenger": g.to_dict()}
    return {"assessed": True, "points": round(2 * g.points, 4), "max_points": 2 * g.max_points,
            "backset_mm": float(b), "effective_height_mm": float(h),
            "head_restraint_height_mm": seat.get("height_mm"),
            "seats": seats,
            "assumptions": g.assumptions + [
                ("effective height = distance from the H-point (bmh: the hip joint centre) to "
                 "the head-restraint top along the torso line at the seat-back angle "
                 f"({seat.get('back_angle_deg')} deg from vertical); the H-point machine is not modelled"),
                ("backset = the run's seat.backset_mm (rearmost point of the model's head "
                 "contour to the head-restraint face, horizontal), in place of the HRMD "
                 "headform's backset"),
                "the front passenger seat is taken identical to the driver seat"]}


def geometry_of_run(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Euro NCAP static front-seat geometry of one run's seat (the ``geometry`` entry of
    score.json: ``assessed``, ``points`` of ``max_points`` for both front seats, the backset
    and effective height, or the ``reason`` it is not assessed)."""
    return _geometry(summary)


def score_euroncap(key: str, measures: Mapping[str, M.Measure], win: Mapping[str, Any],
                   duration_s: float) -> dict[str, Any]:
    table = ew.load_limits()["pulses"][key]["criteria"]
    vals: dict[str, float | None] = {k: measures[k].value for k in table}
    if vals.get("t_hrc_start") is None and duration_s * 1e3 >= (table["t_hrc_start"].capping or 0):
        vals["t_hrc_start"] = math.inf  # no contact within a record longer than the limit
    s = ew.score_pulse(key, vals)
    d = s.to_dict()
    for k, c in d["criteria"].items():
        m = measures[k]
        c["t_s"] = m.t_s
        c["definition"] = m.definition
        if m.note:
            c["note"] = "; ".join(x for x in (c.get("note"), m.note) if x)
    d["no_head_restraint_contact"] = win["start_s"] is None
    return d


def _values_only(measures: Mapping[str, M.Measure]) -> dict[str, Any]:
    out = {}
    for k, m in measures.items():
        v, unit = _report_value(m)
        out[k] = {"value": v, "unit": unit, "t_s": m.t_s, "definition": m.definition,
                  **({"note": m.note} if m.note else {})}
    return out


def score_iiwpg(key: str, measures: Mapping[str, M.Measure], win: Mapping[str, Any],
                duration_s: float) -> dict[str, Any]:
    crit = _values_only(measures)
    for k, th in IIWPG_THRESHOLDS.items():
        crit[k]["thresholds"] = th["limits"]
        crit[k]["threshold_unit"] = th["unit"]
        crit[k]["threshold_meaning"] = th["meaning"]
        crit[k]["threshold_status"] = IIWPG_STATUS
        crit[k]["verdict"] = None
    return {"criteria": crit, "no_head_restraint_contact": win["start_s"] is None,
            "points": None}


def score_fmvss(key: str, measures: Mapping[str, M.Measure], win: Mapping[str, Any],
                duration_s: float) -> dict[str, Any]:
    crit = _values_only(measures)
    for k, lim in FMVSS_LIMITS.items():
        v = crit[k]["value"]
        crit[k]["limit"] = lim["limit"]
        crit[k]["limit_source"] = lim["source"]
        crit[k]["verdict"] = None if v is None else ("within the limit" if v <= lim["limit"]
                                                     else "exceeds the limit")
    return {"criteria": crit, "no_head_restraint_contact": win["start_s"] is None,
            "points": None}




def finish_euroncap(score: dict[str, Any], first: Mapping[str, Any]) -> None:
    """Euro NCAP: the static front-seat geometry (from the first pulse's run) and the total."""
    per_pulse = score["pulses"]
    geo = _geometry(first)
    dyn = sum(p["points"] for p in per_pulse.values())
    dyn_max = sum(p["max_points"] for p in per_pulse.values())
    not_assessed = ["static rear-seat geometry (1 point)"]
    total = dyn + (geo["points"] or 0.0)
    total_max = dyn_max + (geo["max_points"] if geo["assessed"] else 0.0)
    if not geo["assessed"]:
        not_assessed.insert(0, "static front-seat geometry (2 x 0.5 points)")
    score["limits_source"] = ew.load_limits()["meta"]["source"]
    score["geometry"] = geo
    score["total"] = {"points": round(total, 4), "max_points": total_max,
                      "dynamic_points": round(dyn, 4), "not_assessed": not_assessed}
