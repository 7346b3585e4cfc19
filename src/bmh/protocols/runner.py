"""Run a protocol on a seat: each pulse through :func:`bmh.run.run_case`, the criteria as
the protocol defines them, the score, and ``score.json`` + ``report.html``.

Output folder (written completely or not at all, by the rule of
:func:`bmh.fsutil.output_directory`)::

    DIR/score.json     everything in the report, machine-readable
    DIR/report.html    self-contained report (inline images)
    DIR/<pulse>/       one run directory per pulse, as `bmh run` writes it
                       (plots/ and animation.gif only with plots=True / animation=True)
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bmh.errors import InputError
from bmh.fsutil import json_safe, output_directory
from bmh.protocols import euroncap_whiplash as ew
from bmh.protocols import measures as M
from bmh.protocols.pulses import check_pulse, check_pulse_file, load_pulse
from bmh.protocols.registry import Protocol, get_protocol
from bmh.units import DEG, G0

OCCUPANT_NOTE = ("The occupant is the BMH human multibody model (bmh), not a BioRID II "
                 "(or Hybrid III) dummy: the criteria are evaluated on a human model with "
                 "the dummy's definitions, so the score is an estimate of what the seat "
                 "would get, not a test result.")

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


@dataclass
class ProtocolResult:
    """What :func:`run_protocol` wrote: the ``score`` object (= score.json), paths and timings."""

    protocol: str
    out_dir: Path
    score: dict[str, Any]
    timings_s: dict[str, float] = field(default_factory=dict)
    responses: dict[str, Any] = field(default_factory=dict, repr=False)
    output_notes: list[str] = field(default_factory=list)


def _report_value(m: M.Measure) -> tuple[float | None, str]:
    unit, f = _SI_TO_REPORT.get(m.unit, (m.unit, 1.0))
    v = m.value
    return (None if v is None or not math.isfinite(v) else v * f), unit


def _resolve_pulses(proto: Protocol, pulses: Mapping[str, Any] | None) -> dict[str, dict[str, Any]]:
    """Pulse per key: the built-in, or a user file checked against the built-in corridor."""
    pulses = dict(pulses or {})
    for k in pulses:
        if k not in proto.pulses:
            raise InputError(f"pulse {k!r}: the {proto.name} protocol has pulses "
                             f"{', '.join(proto.pulses)}")
    out = {}
    for key, name in zip(proto.pulses, proto.pulse_files, strict=True):
        b = load_pulse(name)
        if key in pulses:
            path = Path(pulses[key])
            chk = check_pulse_file(path, name)
            if not chk.ok:
                raise InputError(f"pulse {key}={str(path)!r} fails the {name} check: "
                                 + "; ".join(chk.failures))
            out[key] = {"name": name, "file": str(path), "builtin": False, "check": chk.to_dict()}
        else:
            chk = check_pulse(b.time_s, b.accel_m_s2, name)
            out[key] = {"name": name, "file": str(b.csv_path), "builtin": True,
                        "check": chk.to_dict()}
    return out


def _estimates(proto: Protocol, pulses: Mapping[str, Mapping[str, Any]]) -> list[str]:
    out = []
    for key, p in pulses.items():
        if p["builtin"]:
            meta = load_pulse(p["name"]).meta
            out.append(f"pulse {key} ({p['name']}): dV sourced ({meta['shape']['delta_v']['value']:g} "
                       f"{meta['shape']['delta_v']['unit']})" if meta["shape"]["delta_v"]["source"].startswith("SRC")
                       else f"pulse {key} ({p['name']}): dV is a recollection [UNVERIFIED]")
            out.append(f"pulse {key} ({p['name']}): shape and corridor are estimates "
                       "(the protocol's corridor points were not found)")
        else:
            out.append(f"pulse {key}: the user's pulse {p['file']} (checked against the "
                       f"estimated {p['name']} corridor)")
    if proto.name == "euroncap-whiplash":
        out.append("limits: from the official Euro NCAP 2026 calculator template (sourced); "
                   "the Rear-Mid Nkm capping 0.69 is the one value another implementation "
                   "disputes")
        out.append("head rebound velocity: bmh definition (Euro NCAP's not retrieved)")
    elif proto.name == "iihs-iiwpg":
        out.append("all IIWPG/IIHS thresholds are unverified recollections: values only, no verdict")
    elif proto.name == "fmvss202a":
        out.append("limits 12 deg and HIC15 500 sourced (49 CFR 571.202a S4.3.1); the occupant "
                   "is not the Hybrid III 50th the regulation prescribes")
    return out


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


def _score_euroncap(key: str, measures: Mapping[str, M.Measure], win: Mapping[str, Any],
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


def _score_iiwpg(measures: Mapping[str, M.Measure], win: Mapping[str, Any]) -> dict[str, Any]:
    crit = _values_only(measures)
    for k, th in IIWPG_THRESHOLDS.items():
        crit[k]["thresholds"] = th["limits"]
        crit[k]["threshold_unit"] = th["unit"]
        crit[k]["threshold_meaning"] = th["meaning"]
        crit[k]["threshold_status"] = IIWPG_STATUS
        crit[k]["verdict"] = None
    return {"criteria": crit, "no_head_restraint_contact": win["start_s"] is None,
            "points": None}


def _score_fmvss(measures: Mapping[str, M.Measure], win: Mapping[str, Any]) -> dict[str, Any]:
    crit = _values_only(measures)
    for k, lim in FMVSS_LIMITS.items():
        v = crit[k]["value"]
        crit[k]["limit"] = lim["limit"]
        crit[k]["limit_source"] = lim["source"]
        crit[k]["verdict"] = None if v is None else ("within the limit" if v <= lim["limit"]
                                                     else "exceeds the limit")
    return {"criteria": crit, "no_head_restraint_contact": win["start_s"] is None,
            "points": None}


def run_protocol(
    name: str,
    *,
    environment: str | Path = "jari",
    model: str | Path = "bmh50m",
    overrides: Mapping[str, Any] | None = None,
    out_dir: str | Path,
    pulses: Mapping[str, str | Path] | None = None,
    plots: bool = False,
    animation: bool = False,
    report: bool = True,
    overwrite: bool = False,
) -> ProtocolResult:
    """Run protocol ``name`` (see :func:`bmh.protocols.list_protocols`) on ``environment``.

    Parameters
    ----------
    name : str
        ``"euroncap-whiplash"``, ``"iihs-iiwpg"`` or ``"fmvss202a"``.
    environment, model : str or path
        Built-in names or TOML files, as for :func:`bmh.run.run_case`.
    overrides : mapping, optional
        Parameter overrides (``--set``), applied to every pulse.
    out_dir : path
        Output folder (replaced as a whole; nothing is written if anything fails).
    pulses : mapping, optional
        ``{pulse key: CSV file}``: a measured sled pulse instead of the built-in one; it
        must pass :func:`bmh.protocols.pulses.check_pulse` against the built-in.
    plots, animation : bool
        Also write each run's ``plots/`` and ``animation.gif`` (slower).
    report : bool
        Write ``report.html`` (default True).
    overwrite : bool
        Write into a folder holding files bmh did not write (they are kept); see
        :func:`bmh.fsutil.output_directory`.

    Returns
    -------
    ProtocolResult
        ``.score`` is the content of ``score.json``.
    """
    from bmh.run import run_case

    t_start = time.perf_counter()
    proto = get_protocol(name)
    pulse_info = _resolve_pulses(proto, pulses)
    timings: dict[str, float] = {}
    responses: dict[str, Any] = {}
    out = Path(out_dir)
    od = output_directory(out, overwrite=overwrite, kind="protocol")  # checked before the runs
    with od as tmp:
        per_pulse: dict[str, Any] = {}
        summaries: dict[str, Any] = {}
        windows: dict[str, Any] = {}
        for key, p in pulse_info.items():
            t0 = time.perf_counter()
            res = run_case(tmp / key, model, environment, overrides=overrides, pulse=p["file"],
                           plots=plots, animation=animation)
            timings[f"run_{key}"] = time.perf_counter() - t0
            ds, summ = res.responses, res.summary
            responses[key] = ds
            summaries[key] = summ
            if proto.name == "euroncap-whiplash":
                ms, win = M.euroncap_measures(ds, summ)
                sc = _score_euroncap(key, ms, win, float(ds["time_s"].values[-1]))
            elif proto.name == "iihs-iiwpg":
                ms, win = M.iiwpg_measures(ds, summ)
                sc = _score_iiwpg(ms, win)
            else:
                ms, win = M.fmvss202a_measures(ds, summ)
                sc = _score_fmvss(ms, win)
            windows[key] = win
            sc["pulse"] = {**p, "run_dir": key, "sled": summ["pulse"]}
            sc["head_restraint_contact"] = {
                "start_s": win["start_s"], "end_s": win["end_s"], "source": win["source"],
                "has_head_restraint": win["has_restraint"],
                "message": ("no head-restraint contact" if win["start_s"] is None else
                            f"head-restraint contact {win['start_s'] * 1e3:.1f}-"
                            f"{win['end_s'] * 1e3:.1f} ms")}
            # an end-stop impact (e.g. the arm reaching the shoulder's end stop) drives sharp
            # peaks of T1 acceleration, NIC and neck shear: the report names them
            sc["end_stops_reached"] = sorted(
                ({"joint": j, "t_s": v} for j, v in summ["end_stops"]["first_reached_s"].items() if v is not None),
                key=lambda e: (e["t_s"], e["joint"]))
            per_pulse[key] = sc
        first = summaries[proto.pulses[0]]
        score: dict[str, Any] = {
            "protocol": proto.name, "title": proto.title,
            "occupant": {"model": first["model"]["name"], "note": OCCUPANT_NOTE},
            "environment": first["environment"]["name"],
            "overrides": dict(overrides or {}),
            "estimates": _estimates(proto, pulse_info),
            "pulses": per_pulse,
        }
        if proto.name == "euroncap-whiplash":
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
        score = json_safe(score)
        (tmp / "score.json").write_text(json.dumps(score, indent=2) + "\n")
        if report:
            t0 = time.perf_counter()
            from bmh.protocols.report import write_report

            write_report(tmp / "report.html", score, responses, windows, tmp)
            timings["report"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    return ProtocolResult(proto.name, out, score, timings, responses, od.notes())
