"""Criteria as the protocols define them, from a bmh run (responses dataset + summary).

One function per protocol returns ``{name: Measure}`` in SI. Definitions (and where bmh's
human model differs from the protocol's dummy) are in docs/protocols.md; each Measure
carries its own ``definition`` and ``note`` so the report can say them.

Windows: NIC and Nkm are evaluated up to the end of head-restraint contact, T-HRC(end)
(Euro NCAP); the contact window comes from the run summary
(``events.head_restraint_contact_start_s`` / ``_end_s``) when present, else from the
channel ``head_restraint_force_n`` (> 0 N), else there is no contact and the whole record
is used.

Filters (channel frequency classes as :data:`bmh.criteria.CFC_CHOICE`): accelerations CFC 60,
neck forces CFC 1000, neck moments CFC 600; HIC15 on CFC 1000 head accelerations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bmh import criteria as crit
from bmh.errors import InputError
from bmh.signal import cfc_filter, sample_interval_s
from bmh.units import DEG, G0

HEAD_RESTRAINT_FORCE = "head_restraint_force_n"
SEATBACK_ROTATION = "seatback_rot_deg"

DIFF_BIORID = ("bmh is a human multibody model, not a BioRID II: ")


@dataclass
class Measure:
    """One criterion value (SI) with its time, definition and notes."""

    name: str
    value: float | None
    unit: str
    t_s: float | None = None
    definition: str = ""
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        v = self.value
        return {"value": v if v is None or math.isfinite(v) else None, "unit": self.unit,
                "t_s": self.t_s, "definition": self.definition,
                **({"note": self.note} if self.note else {})}


def contact_window(ds: Any, summary: dict[str, Any] | None) -> dict[str, Any]:
    """Head-restraint contact window: ``{"start_s", "end_s", "source", "has_restraint"}``
    (``start_s``/``end_s`` None without contact). ``has_restraint`` from the summary's
    ``seat.head_restraint`` when given."""
    summary = summary or {}
    ev = summary.get("events", {})
    has = (summary.get("seat") or {}).get("head_restraint")
    if "head_restraint_contact_start_s" in ev:
        s, e = ev.get("head_restraint_contact_start_s"), ev.get("head_restraint_contact_end_s")
        src = "summary events.head_restraint_contact_start_s/_end_s"
    elif HEAD_RESTRAINT_FORCE in ds.variables:
        r = crit.t_hrc(ds["time_s"].values, ds[HEAD_RESTRAINT_FORCE].values)
        s, e = r.details["t_start_s"], r.details["t_end_s"]
        src = f"channel {HEAD_RESTRAINT_FORCE} > 0 N"
    else:
        s = e = None
        src = "no head-restraint channel"
        has = False if has is None else has
    if has is None:
        has = True
    if not has:
        src = "the environment has no head restraint"
    return {"start_s": s, "end_s": e if s is not None else None, "source": src,
            "has_restraint": bool(has)}


def _ch(ds: Any, name: str, cfc: int | None) -> np.ndarray:
    if name not in ds.variables:
        raise InputError(f"responses dataset: channel {name!r} is missing")
    x = np.asarray(ds[name].values, dtype=float)
    if cfc is None:
        return x
    t = ds["time_s"].values
    return cfc_filter(x, 1.0 / sample_interval_s(t), cfc)


def _peak(t: np.ndarray, x: np.ndarray, sign: float) -> tuple[float, float | None]:
    """Largest value of sign * x (>= 0: 0 if it never has that sign) and its time."""
    y = sign * x
    i = int(np.argmax(y))
    return (float(y[i]), float(t[i])) if y[i] > 0 else (0.0, None)


def _n_window(t: np.ndarray, t_end: float | None) -> int:
    if t_end is None:
        return t.size
    return int(np.searchsorted(t, t_end + 1e-9, side="right"))


def hic(time_s: Any, a_res_m_s2: Any, window_s: float = 0.015) -> tuple[float, float, float]:
    """Head Injury Criterion HIC over windows up to ``window_s`` (HIC15 by default).

    .. math:: HIC = \\max_{t_1<t_2,\\ t_2-t_1\\le w} (t_2-t_1)
              \\left[\\frac{1}{t_2-t_1}\\int_{t_1}^{t_2} a(t)\\,dt\\right]^{2.5}

    with ``a`` the resultant head acceleration in g and times in s (trapezoidal integral
    on the samples). Returns ``(HIC, t1, t2)``. A brute-force search over every pair of
    samples no more than ``window_s`` apart (vectorised per window length).
    """
    t = np.asarray(time_s, dtype=float)
    a = np.abs(np.asarray(a_res_m_s2, dtype=float)) / G0
    dt = sample_interval_s(t)
    if not np.all(np.isfinite(a)):
        raise InputError("HIC: non-finite acceleration")
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)])
    kmax = math.floor(window_s / dt + 1e-9)
    best, b1, b2 = 0.0, 0.0, 0.0
    for k in range(1, min(kmax, t.size - 1) + 1):
        d = k * dt
        avg = (cum[k:] - cum[:-k]) / d
        h = d * np.power(avg, 2.5)
        i = int(np.argmax(h))
        if h[i] > best:
            best, b1, b2 = float(h[i]), float(t[i]), float(t[i + k])
    return best, b1, b2


def euroncap_measures(ds: Any, summary: dict[str, Any] | None = None) -> tuple[dict[str, Measure], dict[str, Any]]:
    """Every criterion of the Euro NCAP whiplash protocol (names of
    :data:`bmh.protocols.euroncap_whiplash.CRITERIA`, SI) and the contact window."""
    t = np.asarray(ds["time_s"].values, dtype=float)
    win = contact_window(ds, summary)
    t_end = win["end_s"]
    n = _n_window(t, t_end)
    until = ("up to T-HRC(end) = %.1f ms" % (t_end * 1e3)) if t_end is not None else \
        "over the whole record (no head-restraint contact)"
    out: dict[str, Measure] = {}
    c = crit.CFC_CHOICE
    r = crit.nic(t, ds["head_accel_x_m_s2"].values, ds["t1_accel_x_m_s2"].values,
                 t_end_s=t_end, cfc=c["t1_accel_x_m_s2"])
    out["NIC"] = Measure("NIC", r.value, "m^2/s^2", r.t_s,
                         f"max of 0.2 m * a_rel + v_rel^2, a_rel = a_T1,x - a_head,x (CFC 60) {until}",
                         DIFF_BIORID + "T1 is one point on the model's first thoracic segment "
                         "(BioRID: mean of two T1 accelerometers); head x-acceleration at the "
                         "head CG, head frame")
    fx = _ch(ds, "upper_neck_fx_n", c["upper_neck_fx_n"])
    fz = _ch(ds, "upper_neck_fz_n", c["upper_neck_fz_n"])
    my = _ch(ds, "upper_neck_my_nm", c["upper_neck_my_nm"])
    rk = crit.nkm(t[:n], fx[:n], my[:n], cfc_force=None, cfc_moment=None)
    out["Nkm"] = Measure("Nkm", rk.value, "1", rk.t_s,
                         f"max of |Fx|/845 N + |My|/(88.1 flexion, 47.5 extension N m) at OC {until} "
                         "(bmh.criteria.nkm; intercepts from a secondary source)",
                         "bmh's upper-neck loads are the C1-head joint loads of the model, "
                         "not a load cell; the 0.01778 m OC offset of a BioRID load cell does "
                         "not apply")
    rr = crit.head_rebound_velocity(t, crit.head_cg_x(ds), cfc=c["head_cg_vx_m_s"])
    out["head_rebound_velocity"] = Measure(
        "head_rebound_velocity", rr.value, "m/s", rr.t_s,
        "largest forward velocity of the head CG relative to the sled after its rearmost "
        "position (CFC 180)",
        "bmh definition: Euro NCAP's film-target definition was not retrieved [UNVERIFIED]")
    loads = "whole record; loads of the proximal on the distal body (docs/conventions.md)"
    for key, x, sign, unit, what in (
            ("upper_neck_fx_pos", fx, 1.0, "N", "largest positive upper-neck shear Fx (CFC 1000)"),
            ("upper_neck_fx_neg", fx, -1.0, "N", "largest negative upper-neck shear Fx, magnitude (CFC 1000)"),
            ("upper_neck_fz", fz, 1.0, "N", "largest upper-neck tension Fz (CFC 1000)"),
            ("upper_neck_my_ext", my, -1.0, "N*m", "largest upper-neck extension moment (My < 0), magnitude (CFC 600)"),
            ("upper_neck_my_flex", my, 1.0, "N*m", "largest upper-neck flexion moment (My > 0) (CFC 600)")):
        v, tp = _peak(t, x, sign)
        out[key] = Measure(key, v, unit, tp, f"{what}, {loads}")
    lfx = _ch(ds, "lower_neck_fx_n", c["lower_neck_fx_n"])
    lmy = _ch(ds, "lower_neck_my_nm", c["lower_neck_my_nm"])
    i = int(np.argmax(np.abs(lfx)))
    out["lower_neck_fx_abs"] = Measure("lower_neck_fx_abs", float(abs(lfx[i])), "N", float(t[i]),
                                       f"largest |Fx| at C7-T1 (CFC 1000), {loads}",
                                       DIFF_BIORID + "lower-neck loads are the model's C7-T1 "
                                       "joint loads (BioRID: lower neck load cell)")
    for key, sign, what in (("lower_neck_my_ext", -1.0, "extension (My < 0)"),
                            ("lower_neck_my_flex", 1.0, "flexion (My > 0)")):
        v, tp = _peak(t, lmy, sign)
        out[key] = Measure(key, v, "N*m", tp, f"largest lower-neck {what} moment at C7-T1 (CFC 600), {loads}")
    t1 = _ch(ds, "t1_accel_x_m_s2", c["t1_accel_x_m_s2"])
    v, tp = _peak(t, t1, 1.0)
    out["t1_accel_x"] = Measure("t1_accel_x", v, "m/s^2", tp,
                                "largest forward T1 x-acceleration, T1 accelerometer frame (CFC 60), whole record",
                                DIFF_BIORID + "the model's T1 point moves with a human-like "
                                "thoracic spine segment; BioRID's T1 is a rigid vertebra with "
                                "two accelerometers")
    if win["start_s"] is None:
        note = ("no head-restraint contact" if win["has_restraint"] else
                "no head-restraint contact (the environment has no head restraint)")
        out["t_hrc_start"] = Measure("t_hrc_start", None, "s", None,
                                     "first time the head-restraint contact force is above 0 N", note)
    else:
        out["t_hrc_start"] = Measure("t_hrc_start", float(win["start_s"]), "s", float(win["start_s"]),
                                     f"first time of head-restraint contact ({win['source']})",
                                     "contact of the model's head contact surface with the "
                                     "head restraint (bmh contact model)")
    if SEATBACK_ROTATION in ds.variables:
        sb = np.asarray(ds[SEATBACK_ROTATION].values, dtype=float)
        i = int(np.argmax(sb))
        out["seatback_rotation"] = Measure("seatback_rotation", max(float(sb[i]), 0.0) * DEG, "rad",
                                           float(t[i]), "largest rearward seat-back rotation from "
                                           f"its initial angle (channel {SEATBACK_ROTATION})")
    else:
        out["seatback_rotation"] = Measure("seatback_rotation", None, "rad", None,
                                           "largest rearward seat-back rotation",
                                           "not assessed: the environment has no seat-back "
                                           "rotation (rigid seat back)")
    return out, win


def iiwpg_measures(ds: Any, summary: dict[str, Any] | None = None) -> tuple[dict[str, Measure], dict[str, Any]]:
    """IIWPG seat design parameters and neck forces (SI)."""
    m, win = euroncap_measures(ds, summary)
    out = {"t1_accel_x": m["t1_accel_x"], "t_hrc_start": m["t_hrc_start"],
           "upper_neck_fx_pos": m["upper_neck_fx_pos"], "upper_neck_fz": m["upper_neck_fz"],
           "NIC": m["NIC"], "Nkm": m["Nkm"]}
    return out, win


def fmvss202a_measures(ds: Any, summary: dict[str, Any] | None = None) -> tuple[dict[str, Measure], dict[str, Any]]:
    """FMVSS 202a dynamic option: head-to-torso rotation and HIC15 (SI)."""
    t = np.asarray(ds["time_s"].values, dtype=float)
    win = contact_window(ds, summary)
    rot = _ch(ds, "head_rel_t1_rot_deg", crit.CFC_CHOICE["head_rel_t1_rot_rad"]) * DEG
    i = int(np.argmax(rot))
    ax = _ch(ds, "head_accel_x_m_s2", 1000)
    az = _ch(ds, "head_accel_z_m_s2", 1000)
    h, t1, t2 = hic(t, np.hypot(ax, az))
    out = {
        "head_torso_rotation": Measure(
            "head_torso_rotation", max(float(rot[i]), 0.0), "rad", float(t[i]),
            "largest rearward (posterior) rotation of the head relative to the first thoracic "
            "segment TS1 (CFC 180), whole record",
            "FMVSS 202a measures head-to-torso rotation of a Hybrid III 50th male; bmh uses "
            "the human model's head relative to its T1 segment"),
        "HIC15": Measure(
            "HIC15", h, "1", t1,
            f"HIC over windows <= 15 ms of the resultant head-CG acceleration (x, z; CFC 1000), "
            f"whole record; window {t1 * 1e3:.1f}-{t2 * 1e3:.1f} ms",
            "planar model: the lateral (y) head acceleration is zero; Hybrid III head vs human "
            "model head"),
    }
    return out, win
