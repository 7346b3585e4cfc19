"""Severity sweep: the same occupant and seat at several delta-V, with plausibility limits.

:func:`severity_sweep` runs the environment's sled pulse scaled to each delta-V
(``pulse_scale = dV / dV_env``: same shape and duration, peak and mean scaled; the JARI
pulse of 9.3 km/h / 3.8 g becomes 6.5 g at 16 km/h, 9.8 g at 24 km/h and 14.3 g at
35 km/h) and reports, per run, the peaks users look at and the verdict of each
plausibility limit (:data:`LIMITS`). A numerical failure is reported, not raised.

Plausibility limits (each a judgement with its reason, not a paper value):

``t1_accel_ratio``
    T1 x-acceleration (CFC 60) peak <= 3 x the sled peak. Without a head restraint the
    T1 is driven only through the seat back and the torso; the volunteer compilation in
    which the head peak is on average >= 2.5 x the vehicle peak (with head restraint,
    forensisgroup note, secondary) is the only number found; a T1 that reaches 3 x the sled
    peak in a rigid seat without head restraint means that the torso rebounds off a stiff
    contact or a joint stop, not the physics of a seated human. Estimate.
``seat_contact``
    No contact group that touches the seat at t = 0 (seat back, pelvis on the pan, thighs
    on the pan) loses contact (total normal force < 1 N) for more than 50 ms while the sled
    accelerates (``pulse.duration_s``). The occupant is pushed into the seat during the
    pulse; losing the seat for longer than a third of the JARI pulse (146 ms) is a
    bounce-off. Estimate (issue 10).
``seat_pan_whole_record``
    The seat pan (all occupant bodies on it) never unloaded -- total normal force < 1 N --
    for more than 50 ms over the whole record, rebound included (issue 20: the checks run
    over the whole record, not only while the sled accelerates). An occupant that floats
    above the cushion for longer is not retained by anything a seated person has (a belt,
    muscle tone, the feet on the floor); 50 ms is the issue's bound for the unbelted JARI
    seat (a belted seat should stay within 20 ms once belts exist). The pelvis leaving the
    seat *back* in the rebound is physical (the paper's 175 ms event) and is not limited.
    Estimate.
``end_stops``
    No joint more than 5 deg beyond its ROM limit (the margin of docs/validation.md), over
    the whole record.
``neck_moment`` (only at the volunteer severity, <= 10 km/h)
    |upper- and lower-neck My| below the Nkm intercepts: extension 47.5 N m, flexion
    88.1 N m (Mertz & Patrick; the intercepts of Schmitt et al. 2002, Traffic Inj. Prev.
    3:117, as quoted by Schmitt, Niederer, Muser, Walz, *Trauma Biomechanics*, §4.4.3).
    The JARI tests were non-injurious volunteer tests; for comparison the maximum isometric
    neck extension strength of young males is 51 +- 11 N m (Ann Biomed Eng 2014,
    doi 10.1007/s10439-014-1046-0).
``nkm`` / ``nic`` (only at the volunteer severity)
    Nkm < 1 (the critical value of the criterion) and NIC < 15 m^2/s^2 (Bostrom et al.
    1996 proposal, IRCOBI) in a non-injurious test.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bmh.errors import BmhError, InputError
from bmh.responses import CONTACT_GROUPS
from bmh.units import G0

DEFAULT_DELTA_V_KMH = (9.3, 16.0, 24.0, 35.0)
#: plausibility limits (module docstring)
LIMITS: dict[str, dict[str, Any]] = {
    "t1_accel_ratio": {"max": 3.0, "unit": "1", "text": "T1 x-acc (CFC 60) peak <= 3 x sled peak (no head restraint)"},
    "seat_contact": {"max": 0.050, "unit": "s", "text": "no seat contact group lost for > 50 ms while the sled accelerates"},
    "seat_pan_whole_record": {"max": 0.050, "unit": "s",
                              "text": "seat pan never unloaded for > 50 ms over the whole record (unbelted)"},
    "end_stops": {"max": 5.0, "unit": "deg", "text": "no joint > 5 deg beyond its ROM limit"},
    "neck_moment_extension": {"max": 47.5, "unit": "N*m", "volunteer_only": True,
                              "text": "neck extension moment < 47.5 N m (Nkm extension intercept)"},
    "neck_moment_flexion": {"max": 88.1, "unit": "N*m", "volunteer_only": True,
                            "text": "neck flexion moment < 88.1 N m (Nkm flexion intercept)"},
    "nkm": {"max": 1.0, "unit": "1", "volunteer_only": True, "text": "Nkm < 1"},
    "nic": {"max": 15.0, "unit": "m^2/s^2", "volunteer_only": True, "text": "NIC < 15 m^2/s^2 (Bostrom 1996)"},
}
#: the neck-tolerance limits apply up to this delta-V (the non-injurious volunteer range)
VOLUNTEER_MAX_KMH = 10.0
def run_metrics(result: Any) -> dict[str, Any]:
    """Peaks, contact losses and criteria of one run (a :class:`bmh.run.Result` with criteria)."""
    s = result.summary
    ds = result.responses
    crit = s.get("criteria", {})

    def cval(key, field="value"):
        v = crit.get(key, {}).get(field)
        return None if v is None else float(v)

    sled_peak_g = s["pulse"]["peak_accel_g"]
    t1 = crit.get("t1_accel_x", {})
    t1_peak = max(abs(t1.get("max") or 0.0), abs(t1.get("min") or 0.0)) / G0 if t1 else float("nan")
    sc = s["seat_contact"]  # bmh.responses.seat_contact_summary
    t_load = float(s["pulse"]["duration_s"])
    contact = {k: v for k, v in sc.items() if k in CONTACT_GROUPS}
    my = {}
    for where in ("upper", "lower"):
        y = ds[f"{where}_neck_my_nm"].values
        # + My = the neck resists flexion (docs/conventions.md): flexion moment = max(+), extension = max(-)
        my[where] = {"flexion_nm": float(max(0.0, y.max())), "extension_nm": float(max(0.0, -y.min()))}
    return {
        "delta_v_kmh": s["pulse"]["delta_v_kmh"], "sled_peak_g": sled_peak_g,
        "pulse_duration_s": t_load,
        "t1_accel_x_cfc60_peak_g": t1_peak, "t1_accel_ratio": t1_peak / sled_peak_g if sled_peak_g > 0 else float("nan"),
        "nic_m2_s2": cval("NIC"), "nkm": cval("Nkm"),
        "upper_neck_fx_n": cval("upper_neck_fx"), "upper_neck_fz_n": cval("upper_neck_fz"),
        "upper_neck_my_nm": cval("upper_neck_my"), "lower_neck_fx_n": cval("lower_neck_fx"),
        "lower_neck_fz_n": cval("lower_neck_fz"), "lower_neck_my_nm": cval("lower_neck_my"),
        "neck_my": my,
        "head_rel_t1_extension_deg": float(s["peaks"]["head_rel_t1_rot_deg"]["max"]),
        "head_retraction_mm": -1e3 * float(s["head_retraction"]["value_m"]) if "head_retraction" in s else None,
        "max_head_retraction_s": s["events"]["max_head_retraction_s"],
        "end_stop_excursion_deg": s["end_stops"]["max_excursion_deg"], "end_stop_joint": s["end_stops"]["joint"],
        "contact": contact,
    }


def check_limits(m: Mapping[str, Any], *, limits: Mapping[str, Mapping[str, Any]] = LIMITS,
                 volunteer_max_kmh: float = VOLUNTEER_MAX_KMH) -> dict[str, dict[str, Any]]:
    """Verdict of each plausibility limit for one run's metrics (``None`` = not applicable)."""
    volunteer = m["delta_v_kmh"] <= volunteer_max_kmh + 1e-9
    worst_contact = max((c["longest_loss_during_pulse_s"] for c in m["contact"].values() if c["in_contact_at_start"]),
                        default=0.0)
    worst_group = max((k for k, c in m["contact"].items() if c["in_contact_at_start"]),
                      key=lambda k: m["contact"][k]["longest_loss_during_pulse_s"], default=None)
    ext = max(m["neck_my"]["upper"]["extension_nm"], m["neck_my"]["lower"]["extension_nm"])
    flx = max(m["neck_my"]["upper"]["flexion_nm"], m["neck_my"]["lower"]["flexion_nm"])
    pan = m["contact"].get("seat_pan")
    pan_loss = pan["longest_loss_whole_run_s"] if pan is not None and pan["in_contact_at_start"] else None
    values = {"t1_accel_ratio": m["t1_accel_ratio"], "seat_contact": worst_contact,
              "seat_pan_whole_record": pan_loss,
              "end_stops": m["end_stop_excursion_deg"], "neck_moment_extension": ext,
              "neck_moment_flexion": flx, "nkm": m["nkm"], "nic": m["nic_m2_s2"]}
    out = {}
    for key, lim in limits.items():
        v = values[key]
        applies = volunteer or not lim.get("volunteer_only", False)
        ok = None if (not applies or v is None) else bool(v <= lim["max"])
        row = {"value": v, "limit": lim["max"], "unit": lim["unit"], "pass": ok, "text": lim["text"]}
        if key == "seat_contact":
            row["group"] = worst_group
        if key == "seat_pan_whole_record" and pan is not None:
            row["start_s"] = pan["loss_start_whole_run_s"]
        out[key] = row
    return out


def severity_sweep(model: str | Path = "bmh50m", environment: str | Path = "jari", *,
                   delta_v_kmh: Sequence[float] = DEFAULT_DELTA_V_KMH,
                   overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Run ``environment``'s pulse scaled to each delta-V; metrics and limit verdicts."""
    from bmh.env.pulse import pulse_metrics
    from bmh.model import load_case
    from bmh.run import simulate

    dvs = [float(x) for x in delta_v_kmh]
    if not dvs or any(not (math.isfinite(x) and x > 0) for x in dvs):
        raise InputError(f"delta_v_kmh: {list(delta_v_kmh)!r}, expected positive numbers")
    _, espec = load_case(model, environment, overrides=overrides)
    dv_env = pulse_metrics(np.asarray(espec.pulse.time_s), np.asarray(espec.pulse.accel_m_s2))["delta_v"] * 3.6
    runs = []
    for dv in dvs:
        scale = dv / dv_env
        row: dict[str, Any] = {"delta_v_kmh_requested": dv, "pulse_scale": scale}
        try:
            res = simulate(model, environment, overrides=overrides, pulse_scale=scale)
        except BmhError as exc:
            row.update({"numerical_failure": True, "error": " ".join(str(exc).split()), "limits": {}, "all_pass": False})
            runs.append(row)
            continue
        m = run_metrics(res)
        lim = check_limits(m)
        row.update({"numerical_failure": False, "metrics": m, "limits": lim,
                    "all_pass": all(v["pass"] is not False for v in lim.values())})
        runs.append(row)
    return {"model": str(model), "environment": str(environment), "delta_v_env_kmh": dv_env,
            "method": "environment pulse scaled by dV / dV_env (shape and duration kept)",
            "runs": runs, "limits": LIMITS, "all_pass": all(r["all_pass"] for r in runs)}


TABLE_COLUMNS = (
    ("dV [km/h]", lambda r, m: f"{m['delta_v_kmh']:.1f}"),
    ("sled peak [g]", lambda r, m: f"{m['sled_peak_g']:.1f}"),
    ("T1 x-acc CFC60 [g]", lambda r, m: f"{m['t1_accel_x_cfc60_peak_g']:.1f}"),
    ("T1/sled", lambda r, m: f"{m['t1_accel_ratio']:.1f}"),
    ("NIC [m2/s2]", lambda r, m: _f(m["nic_m2_s2"], 1)),
    ("Nkm", lambda r, m: _f(m["nkm"], 2)),
    ("upper Fx [N]", lambda r, m: _f(m["upper_neck_fx_n"], 0)),
    ("upper Fz [N]", lambda r, m: _f(m["upper_neck_fz_n"], 0)),
    ("upper My ext/flex [N m]", lambda r, m: f"{m['neck_my']['upper']['extension_nm']:.0f}/{m['neck_my']['upper']['flexion_nm']:.0f}"),
    ("lower Fx [N]", lambda r, m: _f(m["lower_neck_fx_n"], 0)),
    ("lower My ext/flex [N m]", lambda r, m: f"{m['neck_my']['lower']['extension_nm']:.0f}/{m['neck_my']['lower']['flexion_nm']:.0f}"),
    ("head-T1 ext [deg]", lambda r, m: f"{m['head_rel_t1_extension_deg']:.1f}"),
    ("retraction [mm] @ [ms]", lambda r, m: f"{_f(m['head_retraction_mm'], 1)} @ "
     + (f"{1e3 * m['max_head_retraction_s']:.0f}" if m["max_head_retraction_s"] is not None else "none")),
    ("end stop [deg]", lambda r, m: f"{m['end_stop_excursion_deg']:.1f} ({m['end_stop_joint']})"),
    ("seat forces at t=0: back / pelvis-back / pelvis-pan / thighs [N]", lambda r, m: " / ".join(
        f"{m['contact'][g]['initial_force_n']:.0f}" for g in ("seat_back", "pelvis_on_back", "pelvis_on_pan", "thighs_on_pan"))),
    ("seat contact lost [ms]", lambda r, m: _contact_text(m)),
    ("limits", lambda r, m: _limits_text(r)),
)


def _f(v, nd):
    return "n/a" if v is None else f"{v:.{nd}f}"


def _contact_text(m):
    parts = []
    for k, c in m["contact"].items():
        if not c["in_contact_at_start"]:
            parts.append(f"{k}: none at t=0")
        elif c["longest_loss_during_pulse_s"] > 0:
            parts.append(f"{k}: {1e3 * c['longest_loss_during_pulse_s']:.0f} from {1e3 * c['loss_start_s']:.0f}")
    return "; ".join(parts) or "-"


def _limits_text(r):
    fails = [k for k, v in r["limits"].items() if v["pass"] is False]
    return "PASS" if not fails else "FAIL: " + ", ".join(fails)


def severity_table_md(sweep: Mapping[str, Any]) -> str:
    """The sweep as a Markdown table plus the limits."""
    head = [c for c, _ in TABLE_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sweep["runs"]:
        if r["numerical_failure"]:
            lines.append(f"| {r['delta_v_kmh_requested']:.1f} | numerical failure: {r['error']} |" + " |" * (len(head) - 2))
            continue
        lines.append("| " + " | ".join(f(r, r["metrics"]) for _, f in TABLE_COLUMNS) + " |")
    lines.append("")
    lines.append("Limits: " + "; ".join(
        f"`{k}`: {v['text']}" + (f" (only at dV <= {VOLUNTEER_MAX_KMH:g} km/h)" if v.get("volunteer_only") else "")
        for k, v in sweep["limits"].items()) + ".")
    return "\n".join(lines) + "\n"


def write_severity(sweep: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """``severity.md`` (table), ``severity.csv`` (one row per run) and ``severity.json``."""
    import csv
    import json

    from bmh.fsutil import json_safe

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = out / "severity.md"
    md.write_text(f"# Severity sweep: {sweep['model']} in {sweep['environment']}\n\n"
                  f"Pulse: {sweep['method']} (environment dV {sweep['delta_v_env_kmh']:.2f} km/h).\n\n"
                  + severity_table_md(sweep))
    cs = out / "severity.csv"
    keys = ["delta_v_kmh", "sled_peak_g", "t1_accel_x_cfc60_peak_g", "t1_accel_ratio", "nic_m2_s2", "nkm",
            "upper_neck_fx_n", "upper_neck_fz_n", "upper_neck_my_nm", "lower_neck_fx_n", "lower_neck_fz_n",
            "lower_neck_my_nm", "head_rel_t1_extension_deg", "head_retraction_mm", "max_head_retraction_s",
            "end_stop_excursion_deg"]
    with cs.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["delta_v_kmh_requested", *keys, "seat_contact_lost_s", "all_pass", "failed_limits"])
        for r in sweep["runs"]:
            if r["numerical_failure"]:
                w.writerow([r["delta_v_kmh_requested"], *([""] * len(keys)), "", False, "numerical_failure"])
                continue
            m = r["metrics"]
            w.writerow([r["delta_v_kmh_requested"], *(m[k] for k in keys), r["limits"]["seat_contact"]["value"],
                        r["all_pass"], " ".join(k for k, v in r["limits"].items() if v["pass"] is False)])
    js = out / "severity.json"
    js.write_text(json.dumps(json_safe(dict(sweep)), indent=2) + "\n")
    return [md, cs, js]
