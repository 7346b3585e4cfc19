"""Responses of a run: labelled channels (xarray) and the summary.

Pure functions of the recorded samples. Axes, signs and frames: docs/conventions.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from bmh.core import dynamics as dyn
from bmh.core.assemble import RawResult
from bmh.env.pulse import pulse_metrics
from bmh.errors import InputError
from bmh.model.spec import BODY_ROLES
from bmh.units import G0
from bmh.viz import geometry

CHANNELS: dict[str, tuple[str, str]] = {
    "sled_accel_x_m_s2": ("m/s^2", "sled acceleration, +x forward"),
    "t1_x_m": ("m", "T1sp x displacement, sled axes"),
    "t1_z_m": ("m", "T1sp z displacement, sled axes (z down)"),
    "t1_rot_deg": ("deg", "TS1 rotation vs sled (+ rearward)"),
    "t1_accel_x_m_s2": ("m/s^2", "T1sp acceleration x, T1 accelerometer frame"),
    "t1_accel_z_m_s2": ("m/s^2", "T1sp acceleration z, T1 accelerometer frame"),
    "head_rot_deg": ("deg", "head rotation vs sled (+ rearward/extension)"),
    "head_rel_t1_rot_deg": ("deg", "head rotation relative to TS1"),
    "oc_rel_t1_x_m": ("m", "OC displacement relative to T1, T1 anatomical frame, x"),
    "oc_rel_t1_z_m": ("m", "OC displacement relative to T1, T1 anatomical frame, z"),
    "head_cg_rel_t1_x_m": ("m", "head CG displacement relative to T1 (C7-T1), T1 anatomical frame, x"),
    "head_accel_x_m_s2": ("m/s^2", "head CG acceleration x, head frame"),
    "head_accel_z_m_s2": ("m/s^2", "head CG acceleration z, head frame"),
    "ic_x_m": ("m", "IC x displacement, sled axes"),
    "ic_z_m": ("m", "IC z displacement, sled axes"),
    "spine_elongation_m": ("m", "change of the IC-T1sp distance"),
    "ts1_rot_deg": ("deg", "TS1 rotation vs sled"),
    "ts2_rot_deg": ("deg", "TS2 rotation vs sled"),
    "ts3_rot_deg": ("deg", "TS3 rotation vs sled"),
    "ts4_rot_deg": ("deg", "TS4 rotation vs sled"),
    "ts5_rot_deg": ("deg", "TS5 rotation vs sled"),
    "upper_neck_fx_n": ("N", "upper neck (OC) force x on the head, head frame"),
    "upper_neck_fz_n": ("N", "upper neck (OC) force z on the head, head frame (+ tension)"),
    "upper_neck_my_nm": ("N*m", "upper neck (OC) moment on the head (+ turns the head rearward: the neck resists flexion)"),
    "lower_neck_fx_n": ("N", "lower neck (C7-T1) force x on C7, T1 frame"),
    "lower_neck_fz_n": ("N", "lower neck (C7-T1) force z on C7, T1 frame (+ tension)"),
    "lower_neck_my_nm": ("N*m", "lower neck (C7-T1) moment on C7 (+ turns C7 rearward: the joint resists flexion)"),
    "seatback_force_n": ("N", "total normal force of the seat back"),
    "seatpan_force_n": ("N", "total normal force of the seat pan"),
    "pelvis_seatback_force_n": ("N", "normal force of the seat back on TS5 (pelvis)"),
    "seatback_rot_deg": ("deg", "seat-back rotation relative to the sled (+ rearward); 0 without a seat-back body"),
    "head_restraint_force_n": ("N", "magnitude of the head-restraint contact force on the head; 0 without a head restraint"),
    "head_restraint_fx_n": ("N", "head-restraint force on the head, x, sled axes (+ forward)"),
    "head_restraint_fz_n": ("N", "head-restraint force on the head, z, sled axes (+ down)"),
}

#: threshold below which a contact force counts as "no contact" for events [N]
CONTACT_THRESHOLD_N = 1.0


#: drawn depth of a bounded seat face (foam and frame behind it) [m] -- drawing only
SEAT_FACE_DEPTH_M = 0.06


def seat_parts(raw: RawResult) -> list[dict]:
    """Seat parts for drawing, SAE coordinates at t = 0: ``{"name", "role", "frame":
    "sled" | "seat_back", "kind": "line" | "polygon", "x_m", "z_m"}``. Parts with frame
    "seat_back" rotate with ``seatback_rot_deg`` about ``seat_back_pivot_m``. Unbounded
    planes are lines over their drawn ``extent`` (default +-0.35 m); bounded faces are
    polygons of the face and a drawn depth behind it; the head restraint is the outline of
    its pad (front face, rounded edges, thickness)."""
    cm = raw.cm
    parts = []

    def frame_of(body):
        # the frame a part moves with: the sled, or the seat back (a part on a body hinged
        # to the seat back, e.g. a head restraint on its own spring, is drawn with the seat
        # back; its own rotation is not drawn)
        while body is not None:
            bs = next(b for b in cm.env.bodies if b.name == body)
            if bs.role == "seat_back":
                return "seat_back"
            body = bs.parent
        return "sled"

    for pl in cm.env.planes:
        px, ph = pl.point
        nx, nh = math.cos(pl.normal_angle), math.sin(pl.normal_angle)
        tx, th = -nh, nx
        lo, hi = pl.extent if pl.extent is not None else (-0.35, 0.35)
        xs = [px + lo * tx, px + hi * tx]
        hs = [ph + lo * th, ph + hi * th]
        if pl.bounded:
            d = SEAT_FACE_DEPTH_M
            xs += [xs[1] - d * nx, xs[0] - d * nx]
            hs += [hs[1] - d * nh, hs[0] - d * nh]
        parts.append({"name": pl.name, "role": pl.role, "frame": frame_of(pl.body),
                      "kind": "polygon" if pl.bounded else "line",
                      "x_m": [float(x) for x in xs], "z_m": [float(-h) for h in hs]})
    hr = cm.env.head_restraint
    if hr is not None and cm.seat:
        from bmh.core.assemble import HR_FACES

        base = len(cm.plane_names) - len(HR_FACES)
        body = None if hr.body is None else cm.body_names.index(hr.body)
        origin = np.zeros(2) if body is None else cm.origin_ref[body]
        ends = []
        for i in range(len(HR_FACES)):
            pt = cm.contacts.pl_pt[base + i] + origin
            n = cm.contacts.pl_n[base + i]
            t = np.array([-n[1], n[0]])
            lo, hi = cm.contacts.pl_ext[base + i]
            ends.append((pt + lo * t, pt + hi * t))
        front, top, bottom = ends
        n0 = cm.contacts.pl_n[base]
        top_pts = sorted(top, key=lambda p: float(p @ n0), reverse=True)  # front end first
        bot_pts = sorted(bottom, key=lambda p: float(p @ n0), reverse=True)
        back_top = top_pts[1] - (hr.thickness - hr.round_radius) * n0
        back_bot = bot_pts[1] - (hr.thickness - hr.round_radius) * n0
        poly = [front[1], top_pts[1], back_top, back_bot, bot_pts[1], front[0]]
        parts.append({"name": hr.name, "role": "head_restraint", "frame": frame_of(hr.body), "kind": "polygon",
                      "x_m": [float(p[0]) for p in poly], "z_m": [float(-p[1]) for p in poly]})
    return parts


def _seat_back_pivot(raw: RawResult) -> list[float] | None:
    for bs in raw.cm.env.bodies:
        if bs.role == "seat_back":
            return [float(bs.hinge[0]), float(-bs.hinge[1])]
    return None


def _rotate_into(ax: np.ndarray, ah: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World (x, h) components -> frame rotated by phi: returns (x, z-down) components."""
    c, s = np.cos(phi), np.sin(phi)
    bx = ax * c + ah * s
    bup = -ax * s + ah * c
    return bx, -bup


def landmark_names(model) -> dict[str, str]:
    """Point name of each landmark role the responses use (t1, oc, head_cg, ic, head_top)."""
    out = {}
    for role in ("t1", "oc", "head_cg", "ic", "head_top"):
        try:
            out[role] = model.landmark(role).name
        except KeyError:
            out[role] = ""
    return out


def _lower_neck_joint(model) -> str:
    """The joint between the body carrying the T1 landmark and the neck (C7-T1)."""
    t1_body = model.landmark("t1").body
    for j in model.joints:
        if j.parent == t1_body and j.neck:
            return j.name
    for j in model.joints:
        if j.parent == t1_body:
            return j.name
    raise KeyError("lower neck joint")


def neck_levels(model) -> tuple[list[str], list[str]]:
    """(upper, lower) cervical joints: upper = the joint carrying the head (OC-C1) and the one
    below it (C1-C2), found along the chain from the head landmark's body; lower = every
    other neck joint (C2-C3 ... C7-T1)."""
    neck = [j for j in model.joints if j.neck]
    by_child = {j.child: j for j in neck}
    upper: list[str] = []
    body = model.landmark("head_cg").body
    while body in by_child and len(upper) < 2:
        upper.append(by_child[body].name)
        body = by_child[body].parent
    return upper, [j.name for j in neck if j.name not in upper]


def compute_responses(raw: RawResult, *, drawing: bool = True,
                      nodes: Sequence[str] | None = None) -> xr.Dataset:
    """Channels of docs/conventions.md from the recorded samples.

    Landmarks are found by role (model points' ``role``; bmh.model.spec.LANDMARK_ROLES),
    seat parts by the ``role`` of the environment's planes, surfaces and bodies.
    ``drawing``: with the attributes the drawings read (outlines, seat parts; the
    viewer, the animation and the figures need them, a study's summary does not).
    ``nodes``: with ``drawing=False``, the stick nodes to post-process and keep in
    ``node_x_m``/``node_z_m`` besides the landmarks and the lower-neck joint node the
    channels need (None: every node). Each node's samples are computed on their own, so a
    selection gives the same numbers as the full set.
    """
    cm = raw.cm
    names, bodies, local, edges = geometry.stick_nodes(raw)
    lm = landmark_names(cm.model)
    lower_neck = _lower_neck_joint(cm.model)
    if nodes is not None:
        if drawing:
            raise InputError(f"compute_responses: nodes={list(nodes)!r} with drawing=True; "
                             "expected nodes=None (the drawings need every stick node) or drawing=False")
        unknown = [n for n in nodes if n not in names]
        if unknown:
            raise InputError(f"compute_responses: nodes {unknown!r} are not stick nodes of model "
                             f"{cm.model.name!r}; expected some of {names}")
        keep = {*nodes, lm["t1"], lm["oc"], lm["head_cg"], lm["ic"], lower_neck}
        sel = [i for i, n in enumerate(names) if n in keep]
        names = [names[i] for i in sel]
        bodies = [bodies[i] for i in sel]
        local = np.asarray(local)[sel]
    head_body = cm.model.landmark("head_cg").body
    react_names = [head_body, cm.model.joint(lower_neck).child]
    react_body = np.array([cm.body_names.index(b) for b in react_names], dtype=np.int64)
    ns = raw.t.size
    pos = np.zeros((ns, len(names), 2))
    acc = np.zeros((ns, len(names), 2))
    ang = np.zeros((ns, cm.parent.size))
    react = np.zeros((ns, react_body.size, 3))
    cv = raw.cv if raw.cv is not None else np.zeros((ns, cm.pr_body.size, 2))
    out = dyn.Output(raw.q, raw.v, raw.a, raw.F, raw.T, raw.cn, raw.cf, raw.cx, cv, raw.t)
    dyn.postprocess(out, cm.tree, cm.workspace(), np.array(bodies, dtype=np.int64),
                    np.asarray(local, dtype=float).reshape(-1, 2), react_body, pos, acc, ang, react)
    idx = {n: i for i, n in enumerate(names)}
    bi = {n: i for i, n in enumerate(cm.body_names)}
    env = cm.env
    a_sled = raw.a_sled

    def disp(p):
        x, h = pos[:, idx[p], 0], pos[:, idx[p], 1]
        return x - x[0], -(h - h[0])

    def rot(b):
        return ang[:, bi[b]] - ang[0, bi[b]]

    def rot_role(role):  # a torso segment, found by its body role (bmh.model.spec.BODY_ROLES)
        try:
            return rot(cm.model.body_with_role(role))
        except KeyError:
            if cm.tree.root_fixed:  # fixed-root case: an absent segment is part of the base
                return np.zeros(ns)
            raise InputError(f"model {cm.model.name!r}: no body with the role {role!r} (the responses need the "
                             f"torso segments {list(BODY_ROLES)}: set `role = ...` on the bodies)") from None

    t1, oc, hcg, ic = lm["t1"], lm["oc"], lm["head_cg"], lm["ic"]
    ch: dict[str, np.ndarray] = {"sled_accel_x_m_s2": a_sled}
    ch["t1_x_m"], ch["t1_z_m"] = disp(t1)
    r_ts1 = rot_role("ts1")
    ch["t1_rot_deg"] = np.degrees(r_ts1)
    phi_acc = r_ts1 + env.frame_angle("t1_accelerometer")
    ch["t1_accel_x_m_s2"], ch["t1_accel_z_m_s2"] = _rotate_into(
        acc[:, idx[t1], 0] + a_sled, acc[:, idx[t1], 1], phi_acc)
    r_head = rot(head_body)
    ch["head_rot_deg"] = np.degrees(r_head)
    ch["head_rel_t1_rot_deg"] = np.degrees(r_head - r_ts1)
    phi_anat = r_ts1 + env.frame_angle("t1_anatomical")
    rx = pos[:, idx[oc], 0] - pos[:, idx[lower_neck], 0]
    rh = pos[:, idx[oc], 1] - pos[:, idx[lower_neck], 1]
    ox, oz = _rotate_into(rx, rh, phi_anat)
    ch["oc_rel_t1_x_m"], ch["oc_rel_t1_z_m"] = ox - ox[0], oz - oz[0]
    hx, _ = _rotate_into(pos[:, idx[hcg], 0] - pos[:, idx[lower_neck], 0],
                         pos[:, idx[hcg], 1] - pos[:, idx[lower_neck], 1], phi_anat)
    ch["head_cg_rel_t1_x_m"] = hx - hx[0]
    phi_head = r_head + env.frame_angle("head")
    ch["head_accel_x_m_s2"], ch["head_accel_z_m_s2"] = _rotate_into(
        acc[:, idx[hcg], 0] + a_sled, acc[:, idx[hcg], 1], phi_head)
    ch["ic_x_m"], ch["ic_z_m"] = disp(ic)
    dist = np.hypot(pos[:, idx[ic], 0] - pos[:, idx[t1], 0], pos[:, idx[ic], 1] - pos[:, idx[t1], 1])
    ch["spine_elongation_m"] = dist - dist[0]
    for i in range(1, 6):
        ch[f"ts{i}_rot_deg"] = np.degrees(rot_role(f"ts{i}"))
    fx, fz = _rotate_into(react[:, 0, 0], react[:, 0, 1], phi_head)
    ch["upper_neck_fx_n"], ch["upper_neck_fz_n"], ch["upper_neck_my_nm"] = fx, fz, react[:, 0, 2]
    fx, fz = _rotate_into(react[:, 1, 0], react[:, 1, 1], phi_anat)
    ch["lower_neck_fx_n"], ch["lower_neck_fz_n"], ch["lower_neck_my_nm"] = fx, fz, react[:, 1, 2]
    sb = cm.pairs_with_role("seat_back")
    sp = cm.pairs_with_role("seat_pan")
    pel = sb & (cm.pr_body == 0)  # the occupant's root body (the pelvis, TS5)
    ch["seatback_force_n"] = raw.cn[:, sb].sum(axis=1) if sb.any() else np.zeros(ns)
    ch["seatpan_force_n"] = raw.cn[:, sp].sum(axis=1) if sp.any() else np.zeros(ns)
    ch["pelvis_seatback_force_n"] = raw.cn[:, pel].sum(axis=1) if pel.any() else np.zeros(ns)
    b_sb = cm.env_body("seat_back")
    ch["seatback_rot_deg"] = np.degrees(raw.q[:, b_sb + 2] - raw.q[0, b_sb + 2]) if b_sb is not None else np.zeros(ns)
    hr = cm.pairs_with_role("head_restraint")
    hfx = cv[:, hr, 0].sum(axis=1) if hr.any() else np.zeros(ns)
    hfh = cv[:, hr, 1].sum(axis=1) if hr.any() else np.zeros(ns)
    ch["head_restraint_fx_n"], ch["head_restraint_fz_n"] = hfx, -hfh
    ch["head_restraint_force_n"] = np.hypot(hfx, hfh)

    data_vars = {}
    for k, (unit, long) in CHANNELS.items():
        data_vars[k] = xr.Variable(("time_s",), np.asarray(ch[k], dtype=float), {"units": unit, "long_name": long})
    jn = [j.name for j in cm.model.joints]
    no = cm.nocc or cm.parent.size  # occupant joints only (not the seat's hinges)
    defl = np.degrees(raw.q[:, 3:no + 2] - cm.jl[1:no, dyn.JL_QREF])
    data_vars["joint_deflection_deg"] = xr.Variable(("time_s", "joint"), defl, {"units": "deg", "long_name": "joint angle from the initial posture (+ = child rearward)"})
    # the end-stop angles the events use: the ROM limits, for a progressive-law limb joint the
    # deflections where its limit terms reach PROGRESSIVE_STOP_MOMENT_NM (it has no wall)
    stop_lo, stop_hi = _stop_limits_deg(cm, np.degrees(cm.jl[1:no, dyn.JL_LO]), np.degrees(cm.jl[1:no, dyn.JL_HI]))
    data_vars["joint_rom_lower_deg"] = xr.Variable(("joint",), stop_lo, {"units": "deg", "long_name": "lower ROM limit (flexion side); progressive limb law: where its lower limit term reaches 10 N m"})
    data_vars["joint_rom_upper_deg"] = xr.Variable(("joint",), stop_hi, {"units": "deg", "long_name": "upper ROM limit (extension side); progressive limb law: where its upper limit term reaches 10 N m"})
    coords_extra = {}
    for dim, (samples, part_names, table) in part_channels(raw).items():  # muscle groups, belt segments
        for k, (col, unit, long) in table.items():
            data_vars[k] = xr.Variable(("time_s", dim), samples[:, :, col], {"units": unit, "long_name": long})
        coords_extra[dim] = xr.Variable((dim,), np.array(part_names, dtype=object))
    data_vars["node_x_m"] = xr.Variable(("time_s", "node"), pos[:, :, 0], {"units": "m", "long_name": "node x, sled frame"})
    data_vars["node_z_m"] = xr.Variable(("time_s", "node"), -pos[:, :, 1], {"units": "m", "long_name": "node z (down), sled frame"})
    attrs: dict[str, object] = {
        "model_name": cm.model.name,
        "environment_name": env.name,
        "dt_s": float(raw.t[1] - raw.t[0]) if ns > 1 else 0.0,
    }
    if drawing:
        attrs.update({
            "stick_edges": json.dumps(edges),
            "seat_lines": json.dumps(geometry.seat_lines(env)),
            **geometry.shape_attrs(cm.model),
            "seat_parts": json.dumps(seat_parts(raw)),
            "seat_back_pivot_m": json.dumps(_seat_back_pivot(raw)),
        })
    attrs.update({
        "has_head_restraint": int(cm.env.head_restraint is not None),
        "landmark_roles": json.dumps(lm),
        "conventions": "SAE J211: x forward, z down, + rotation about y = rearward/extension; docs/conventions.md",
    })
    ds = xr.Dataset(
        data_vars,
        coords={"time_s": xr.Variable(("time_s",), raw.t, {"units": "s", "long_name": "time"}),
                "node": xr.Variable(("node",), np.array(names, dtype=object)),
                "joint": xr.Variable(("joint",), np.array(jn, dtype=object)), **coords_extra},
        attrs=attrs,
    )
    for k, v in ch.items():
        if not np.all(np.isfinite(v)):
            from bmh.errors import SimulationError

            raise SimulationError(f"channel {k}: non-finite values in the responses")
    return ds


#: the muscle groups' channels (dimension muscle_group): column of RawResult.muscles, unit, long name
MUSCLE_CHANNELS = {
    "muscle_flexor_activation": (0, "1", "activation of the group's flexors (0..1)"),
    "muscle_extensor_activation": (1, "1", "activation of the group's extensors (0..1)"),
    "muscle_moment_nm": (2, "N*m", "net muscle moment on the upper body relative to the lower (+ = extension)"),
}
#: the belt segments' channels (dimension belt_segment): column of RawResult.belts, unit, long name
BELT_CHANNELS = {
    "belt_tension_n": (0, "N", "belt segment tension"),
    "belt_length_m": (1, "m", "belt segment length (anchor to the occupant's point, and on to the buckle)"),
}
#: activation above which a group counts as active (summary muscles.<group>.onset_s)
MUSCLE_ACTIVE = 0.01
#: tension above which a belt segment counts as loaded (summary belt.<segment>.first_loaded_s)
BELT_LOADED_N = 10.0


def part_channels(raw: RawResult) -> dict[str, tuple[np.ndarray, list[str], dict[str, tuple[int, str, str]]]]:
    """The recorded per-part samples of a run, by dimension name: ``muscle_group`` and
    ``belt_segment`` (samples [ns, nparts, ncols], part names, channel table); only those the
    case has."""
    out = {}
    if raw.muscles is not None:
        out["muscle_group"] = (raw.muscles, raw.cm.muscle_names, MUSCLE_CHANNELS)
    if raw.belts is not None:
        out["belt_segment"] = (raw.belts, raw.cm.belt_names, BELT_CHANNELS)
    return out


def muscle_summary(ds: xr.Dataset | Any) -> dict:
    """summary ``muscles``: per group the first time either side's activation exceeds
    MUSCLE_ACTIVE (null: never), the largest activations and the extreme net moments with
    their times; empty without muscle groups."""
    if "muscle_moment_nm" not in ds:
        return {}
    t = ds["time_s"].values
    out: dict[str, Any] = {}
    groups = [str(g) for g in ds["muscle_group"].values] if hasattr(ds, "coords") else []
    for gi, g in enumerate(groups):
        af = ds["muscle_flexor_activation"].values[:, gi]
        ae = ds["muscle_extensor_activation"].values[:, gi]
        m = ds["muscle_moment_nm"].values[:, gi]
        on = np.flatnonzero(np.maximum(af, ae) > MUSCLE_ACTIVE)
        i_max, i_min = int(np.argmax(m)), int(np.argmin(m))
        out[g] = {"onset_s": float(t[on[0]]) if on.size else None,
                  "flexor_activation_max": float(af.max()), "extensor_activation_max": float(ae.max()),
                  "moment_max_nm": float(m[i_max]), "moment_max_t_s": float(t[i_max]),
                  "moment_min_nm": float(m[i_min]), "moment_min_t_s": float(t[i_min])}
    return out


def belt_summary(ds: xr.Dataset | Any) -> dict:
    """summary ``belt``: per segment the first time its tension exceeds BELT_LOADED_N (null:
    never) and its largest tension with the time."""
    t = ds["time_s"].values
    out: dict[str, Any] = {}
    for si, seg in enumerate(str(g) for g in ds["belt_segment"].values):
        f = ds["belt_tension_n"].values[:, si]
        on = np.flatnonzero(f > BELT_LOADED_N)
        i = int(np.argmax(f))
        out[seg] = {"first_loaded_s": float(t[on[0]]) if on.size else None,
                    "tension_max_n": float(f[i]), "tension_max_t_s": float(t[i])}
    return out


def summarize(ds: xr.Dataset | Any, raw: RawResult) -> dict:
    """The summary object of summary.json (peaks, events, Table 4 rotations, pulse); ``ds``:
    the responses dataset, or any mapping of its variables (``ds[name].values``, ``.attrs``)."""
    cm = raw.cm
    t = ds["time_s"].values
    peaks = {}
    for k in CHANNELS:
        y = ds[k].values
        i_max, i_min = int(np.argmax(y)), int(np.argmin(y))
        peaks[k] = {"max": float(y[i_max]), "t_max_s": float(t[i_max]),
                    "min": float(y[i_min]), "t_min_s": float(t[i_min]), "unit": ds[k].attrs["units"]}
    oc = ds["oc_rel_t1_x_m"].values
    retraction = max_head_retraction(t, oc, ds["head_rel_t1_rot_deg"].values)
    # the S-shape at the retraction: lower cervical levels extended, upper levels flexed
    upper, lower = neck_levels(cm.model)
    ret_t = retraction["time_s"]
    defl = ds["joint_deflection_deg"].values[int(np.searchsorted(t, ret_t))] if ret_t is not None else None
    jnames = [str(j) for j in ds["joint"].values]
    retraction["upper_neck_rot_deg"] = (float(sum(defl[jnames.index(j)] for j in upper))
                                        if upper and defl is not None else None)
    retraction["lower_neck_rot_deg"] = (float(sum(defl[jnames.index(j)] for j in lower))
                                        if lower and defl is not None else None)
    ctx = EventContext(ds, t, {"head_retraction": retraction})
    events = {key: ev.compute(ctx) for key, ev in EVENTS.items()}
    # ramping: how far T1 and IC rise (z is down) while the torso is loaded into the seat
    # back, i.e. until the pelvis leaves it (the whole run if it never does) -- a rise in
    # the rebound, after the occupant has come off the seat back, is not ramping
    t_end = events["pelvis_seatback_separation_s"]
    win = t <= (t[-1] if t_end is None else t_end)
    ramping: dict[str, Any] = {"window_end_s": float(t[win][-1]),
                               "definition": "largest upward displacement (-z) of T1sp / IC from the start until "
                                             "the pelvis leaves the seat back (events.pelvis_seatback_separation_s; whole run if never)"}
    for name, ch in (("t1", "t1_z_m"), ("ic", "ic_z_m")):
        z = ds[ch].values[win]
        i_top = int(np.argmin(z))
        ramping[f"{name}_rise_m"] = max(0.0, -float(z[i_top]))
        ramping[f"{name}_rise_t_s"] = float(t[win][i_top])
    torso = {}
    for i in range(1, 6):
        y = ds[f"ts{i}_rot_deg"].values
        j = int(np.argmax(np.abs(y)))
        torso[f"TS{i}"] = float(y[j])
    d = ds["joint_deflection_deg"].values
    lo = ds["joint_rom_lower_deg"].values  # the end-stop angles (see the dataset above)
    hi = ds["joint_rom_upper_deg"].values
    exc = np.maximum(np.maximum(d - hi, lo - d), 0.0).max(axis=0)
    jmax = int(np.argmax(exc))
    first = end_stop_first_reached_s(t, d, lo, hi)
    jnames = [str(j) for j in ds["joint"].values]
    engaged = end_stop_engagements(t, d, lo, hi, jnames, limb_joints(cm.model), _end_stop_laws(cm, len(jnames)))
    end_stops = {"max_excursion_deg": float(exc[jmax]), "joint": jnames[jmax],
                 "excursion_deg": {j: float(x) for j, x in zip(jnames, exc)},
                 "first_reached_s": dict(zip(jnames, first)),
                 "n_engagements": len(engaged), "n_limb_engagements": sum(e["limb"] for e in engaged),
                 "engagements": engaged,
                 "definition": "largest rotation beyond the ROM limit (end stop) of each joint; "
                               "first_reached_s: first sample beyond it (null: never); engagements: each "
                               "interval a joint spends beyond a limit (intervals less than "
                               f"{END_STOP_MERGE_S * 1e3:g} ms apart count as one), with its largest excursion "
                               "and the end-stop moment there (the moment beyond the in-range stiffness; null "
                               "for a law without an end stop); limb = a joint off the pelvis-to-head chain; for "
                               "a joint with the progressive limb law (no wall) its end stop is where a limit "
                               f"term's moment reaches {PROGRESSIVE_STOP_MOMENT_NM:g} N m"}
    pm = pulse_metrics(np.asarray(cm.env.pulse.time_s), np.interp(np.asarray(cm.env.pulse.time_s), np.arange(cm.tab_a.size) * cm.tab_dt, cm.tab_a))
    return {
        "model": {"name": cm.model.name, "total_mass_kg": round(float(cm.mass[:cm.nocc or cm.mass.size].sum()), 6)},
        "environment": {"name": cm.env.name},
        "seat": seat_summary(cm, ds, raw.ahr),
        "pulse": {"delta_v_kmh": pm["delta_v"] * 3.6, "peak_accel_g": pm["peak"] / G0,
                  "mean_accel_g": pm["mean"] / G0, "duration_s": pm["duration"],
                  "definition": "delta_v = integral of a; mean = delta_v / duration; duration = time a >= 0.1 % of peak"},
        "peaks": peaks,
        "events": events,
        "head_retraction": retraction,
        "ramping": ramping,
        "torso_max_rotation_deg": torso,
        "end_stops": end_stops,
        "seat_contact": seat_contact_summary(raw, float(pm["duration"])),
        **({"muscles": muscle_summary(ds)} if raw.muscles is not None else {}),
        **({"belt": belt_summary(ds)} if raw.belts is not None else {}),
    }


@dataclass
class EventContext:
    """What an event's function reads: the responses ``ds`` (or a mapping of its
    variables), their time ``t`` [s], and results computed once for several summary blocks
    (``shared["head_retraction"]``: :func:`max_head_retraction`)."""

    ds: Any
    t: np.ndarray
    shared: dict[str, Any] = field(default_factory=dict)

    def channel(self, name: str) -> np.ndarray:
        return np.asarray(self.ds[name].values)


@dataclass(frozen=True)
class EventDef:
    """One event of the summary's ``events``, declared once: its key (a time [s], null when
    it does not happen), what it is (the summary schema reads it) and its function."""

    key: str
    description: str
    compute: Callable[[EventContext], float | None]


#: the events, in the order of the summary's ``events`` object (:func:`register_event`)
EVENTS: dict[str, EventDef] = {}


def register_event(key: str, description: str) -> Callable[[Callable[[EventContext], float | None]],
                                                          Callable[[EventContext], float | None]]:
    """Decorator: add ``compute(ctx) -> time [s] or None`` to :data:`EVENTS` under ``key``
    (a key registered twice is refused)."""
    def deco(compute: Callable[[EventContext], float | None]) -> Callable[[EventContext], float | None]:
        if key in EVENTS:
            raise ValueError(f"event {key!r} is registered already")
        EVENTS[key] = EventDef(key, description, compute)
        return compute
    return deco


@register_event("max_head_retraction_s",
                "time of maximum head retraction (most prominent S-shape: lowest oc_rel_t1_x_m while "
                "the head is not yet extended relative to T1; null: the OC never gets 1 mm rearward)")
def _retraction_event(ctx: EventContext) -> float | None:
    ret = ctx.shared.get("head_retraction")
    if ret is None:
        ret = max_head_retraction(ctx.t, ctx.channel("oc_rel_t1_x_m"), ctx.channel("head_rel_t1_rot_deg"))
    return ret["time_s"]


@register_event("pelvis_seatback_separation_s",
                "time the pelvis loses seat-back contact (absent: null, never, or never pressed with 10 N)")
def _separation_event(ctx: EventContext) -> float | None:
    return pelvis_separation_time(ctx.t, ctx.channel("pelvis_seatback_force_n"))


@register_event("head_restraint_contact_start_s", "first head-restraint contact (T-HRC start; null without contact)")
def _hr_start_event(ctx: EventContext) -> float | None:
    return contact_interval(ctx.t, ctx.channel("head_restraint_force_n"))[0]


@register_event("head_restraint_contact_end_s", "last head-restraint contact (null without contact)")
def _hr_end_event(ctx: EventContext) -> float | None:
    return contact_interval(ctx.t, ctx.channel("head_restraint_force_n"))[1]


def contact_interval(t: np.ndarray, f: np.ndarray) -> tuple[float | None, float | None]:
    """First and last sample with a contact force above CONTACT_THRESHOLD_N (None, None
    if never) -- the head-restraint contact window (T-HRC start and end)."""
    idx = np.flatnonzero(f > CONTACT_THRESHOLD_N)
    if idx.size == 0:
        return None, None
    return float(t[idx[0]]), float(t[idx[-1]])


def end_stop_first_reached_s(t: np.ndarray, deflection: np.ndarray, lower: np.ndarray,
                             upper: np.ndarray) -> list[float | None]:
    """Per joint (columns of ``deflection`` [deg], samples at ``t`` [s]) the time of the first
    sample strictly beyond its ROM (``< lower`` or ``> upper`` [deg]); None if it never gets
    there. An end-stop impact drives sharp peaks of the criteria (e.g. the arm reaching the
    shoulder's end stop jerks T1), so reports name it next to the peaks."""
    beyond = (deflection > upper) | (deflection < lower)
    out: list[float | None] = []
    for k in range(beyond.shape[1]):
        idx = np.flatnonzero(beyond[:, k])
        out.append(float(t[idx[0]]) if idx.size else None)
    return out


#: two intervals of one joint beyond the same limit less than this apart [s] count as one
#: engagement (:func:`end_stop_engagements`). Why 5 ms: a joint that rattles on its stop
#: (out by a hundredth of a degree and back within a few samples) is one impact, not many;
#: 5 ms is well below the ~50-100 ms over which a limb swings onto a stop and back. Estimate.
END_STOP_MERGE_S = 0.005
#: a criterion whose peak lies from this long [s] before a limb end-stop engagement starts
#: until this long after its largest excursion is flagged as a possible end-stop artefact
#: (:func:`criteria_near_limb_end_stops`; issue 20: "within 5 ms of a limb end-stop
#: engagement"). Why 5 ms: the load of a stop impact reaches the neck through the torso in
#: 1-3 ms (generic_seat Rear-High: neck peaks 1-3 ms after the elbow and knee stops).
END_STOP_ARTEFACT_WINDOW_S = 0.005


def limb_joints(model) -> set[str]:
    """The joints off the axial chain from the pelvis (root) to the head -- arms and legs --
    found from the tree (any occupant): a joint whose child is not on the path from the
    head body down to the root is a limb joint."""
    by_child = {j.child: j for j in model.joints}
    axial: set[str] = set()
    body = model.landmark("head_cg").body
    while body in by_child:
        axial.add(by_child[body].name)
        body = by_child[body].parent
    return {j.name for j in model.joints if j.name not in axial}


StopLaw = tuple[float, float] | Callable[[str, float], float]

#: the progressive limb law (:func:`bmh.laws.progressive_limit_torque`) has no wall: its limit
#: terms grow smoothly from its rom on. Its "end stop" for the end-stop events is where a limit
#: term's moment reaches this [N m]. Why 10 N m (estimate): below it the limit moment is no more
#: than the joint's own in-range spring moment at the range ends (stiffness x range: elbow ~6,
#: shoulder ~14, knee ~13, hip ~18-50 N m in bmh50m) -- not a stop a limb could strike.
PROGRESSIVE_STOP_MOMENT_NM = 10.0


def progressive_stop_angles(row) -> tuple[float, float]:
    """(lower, upper) deflections [rad] at which the limit terms of a progressive-law joint row
    (columns bmh.laws.JL_LO/JL_HI, PL_*) reach :data:`PROGRESSIVE_STOP_MOMENT_NM`: its rom
    bound moved out by ln(M_stop / M_ref) / rate (not moved in when the reference moment is
    above M_stop); +-inf on a side without a limit term."""
    from bmh.laws import PL_BHI, PL_BLO, PL_MHI, PL_MLO

    lo, hi = float(row[dyn.JL_LO]), float(row[dyn.JL_HI])
    m = PROGRESSIVE_STOP_MOMENT_NM
    lo_s = lo - max(0.0, math.log(m / row[PL_MLO]) / row[PL_BLO]) if row[PL_MLO] > 0.0 else -math.inf
    hi_s = hi + max(0.0, math.log(m / row[PL_MHI]) / row[PL_BHI]) if row[PL_MHI] > 0.0 else math.inf
    return lo_s, hi_s


def _stop_limits_deg(cm, lo_deg: np.ndarray, hi_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The end-stop angles [deg] of the occupant joints: the rom, but for a progressive-law
    joint its :func:`progressive_stop_angles`."""
    from bmh.laws import JOINT_PROGRESSIVE

    lo, hi = np.array(lo_deg, dtype=float), np.array(hi_deg, dtype=float)
    for k in range(lo.size):
        if int(cm.joints.code[k + 1]) == JOINT_PROGRESSIVE:
            a, b = progressive_stop_angles(cm.jl[k + 1])
            lo[k], hi[k] = math.degrees(a), math.degrees(b)
    return lo, hi


def _end_stop_laws(cm, njoints: int) -> list[StopLaw | None]:
    """The end-stop law of each occupant joint: (end-stop stiffness [N m/rad], hardening
    [N m/rad^2]) for the BMH joint law (:func:`bmh.laws.joint_static_torque`); for the
    progressive limb law a function (side, excursion x [rad] beyond the rom) -> the moment of
    that side's limit term there [N m] (:func:`bmh.laws.progressive_limit_torque` less its
    linear part); None for another law."""
    from bmh.laws import JOINT_BMH, JOINT_PROGRESSIVE, PL_BHI, PL_BLO, PL_MHI, PL_MLO

    out: list[StopLaw | None] = []
    for i in range(1, njoints + 1):
        code = int(cm.joints.code[i])
        if code == JOINT_BMH:
            out.append((float(cm.jl[i, dyn.JL_KEND]), float(cm.jl[i, dyn.JL_KHARD])))
        elif code == JOINT_PROGRESSIVE:
            row = [float(v) for v in cm.jl[i]]
            lo_s, hi_s = progressive_stop_angles(row)

            def limit(side: str, x: float, r: list[float] = row, lo_s: float = lo_s, hi_s: float = hi_s) -> float:
                if side == "extension":
                    return r[PL_MHI] * (math.exp(r[PL_BHI] * (hi_s + x - r[dyn.JL_HI])) - math.exp(-r[PL_BHI] * r[dyn.JL_HI]))
                return r[PL_MLO] * (math.exp(r[PL_BLO] * (r[dyn.JL_LO] - lo_s + x)) - math.exp(r[PL_BLO] * r[dyn.JL_LO]))
            out.append(limit)
        else:
            out.append(None)
    return out


def end_stop_engagements(t: np.ndarray, deflection: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                         names: list[str], limbs: set[str],
                         stop_laws: list[StopLaw | None] | None = None) -> list[dict[str, Any]]:
    """Every interval a joint spends beyond its ROM (``deflection`` [deg], samples x joints, at
    ``t`` [s]; limits ``lower`` / ``upper`` [deg]), as events sorted by start: ``joint``,
    ``side`` (extension above ``upper``, flexion below ``lower``), ``limb`` (in ``limbs``),
    ``start_s`` / ``end_s`` (first and last sample beyond), ``peak_excursion_deg`` and its
    time ``t_peak_s``, ``peak_end_stop_moment_nm``: ``k_end x + k_hard x^2`` at the largest
    excursion x [rad] (``stop_laws[k] = (k_end, k_hard)``, or a function (side, x) -> moment
    for a law whose stop is not of that form; None without). Intervals less
    than :data:`END_STOP_MERGE_S` apart are one engagement."""
    t = np.asarray(t, dtype=float)
    out: list[dict[str, Any]] = []
    for k, name in enumerate(names):
        for side, x in (("extension", deflection[:, k] - upper[k]), ("flexion", lower[k] - deflection[:, k])):
            beyond = x > 0.0
            if not beyond.any():
                continue
            edges = np.diff(np.concatenate(([0], beyond.astype(np.int8), [0])))
            starts = list(np.flatnonzero(edges == 1))
            ends = list(np.flatnonzero(edges == -1) - 1)  # last sample beyond
            runs = [[starts[0], ends[0]]]
            for s0, e0 in zip(starts[1:], ends[1:]):
                if t[s0] - t[runs[-1][1]] < END_STOP_MERGE_S:
                    runs[-1][1] = e0
                else:
                    runs.append([s0, e0])
            for i0, i1 in runs:
                ip = i0 + int(np.argmax(x[i0:i1 + 1]))
                xr_ = math.radians(float(x[ip]))
                law = stop_laws[k] if stop_laws is not None else None
                if law is None:
                    moment = None
                elif callable(law):
                    moment = float(law(side, xr_))
                else:
                    moment = float(law[0] * xr_ + law[1] * xr_ * xr_)
                out.append({"joint": name, "side": side, "limb": name in limbs,
                            "start_s": float(t[i0]), "end_s": float(t[i1]),
                            "peak_excursion_deg": float(x[ip]), "t_peak_s": float(t[ip]),
                            "peak_end_stop_moment_nm": moment})
    out.sort(key=lambda e: (e["start_s"], e["joint"], e["side"]))
    return out


def criteria_near_limb_end_stops(peaks: dict[str, float | None], engagements: list[dict[str, Any]],
                                 window_s: float = END_STOP_ARTEFACT_WINDOW_S) -> list[dict[str, Any]]:
    """The criteria (``peaks``: name -> time of its peak [s], None when it has none) whose peak
    lies within ``window_s`` of a limb end-stop engagement: from ``window_s`` before it starts
    to ``window_s`` after its largest excursion. One entry per criterion (the nearest
    engagement start): ``criterion``, ``t_s``, ``joint``, ``side``, ``engagement_start_s``,
    ``dt_ms`` (peak time minus engagement start)."""
    out = []
    limb = [e for e in engagements if e["limb"]]
    for crit, tp in peaks.items():
        if tp is None:
            continue
        near = [e for e in limb if e["start_s"] - window_s <= tp <= e["t_peak_s"] + window_s]
        if not near:
            continue
        e = min(near, key=lambda e: abs(tp - e["start_s"]))
        out.append({"criterion": crit, "t_s": float(tp), "joint": e["joint"], "side": e["side"],
                    "engagement_start_s": e["start_s"], "dt_ms": 1e3 * (float(tp) - e["start_s"])})
    return out


def end_stop_artefacts(peaks: dict[str, float | None], engagements: list[dict[str, Any]]) -> dict[str, Any]:
    """summary.json ``artefacts``: :func:`criteria_near_limb_end_stops` with its count and
    definition."""
    flags = criteria_near_limb_end_stops(peaks, engagements)
    return {"n_criteria_near_limb_end_stop": len(flags), "criteria_near_limb_end_stop": flags,
            "definition": f"a criterion whose peak lies from {END_STOP_ARTEFACT_WINDOW_S * 1e3:g} ms before a limb "
                          f"joint reaches its end stop until {END_STOP_ARTEFACT_WINDOW_S * 1e3:g} ms after its "
                          "largest excursion there (end_stops.engagements with limb = true): the peak may come "
                          "from the limb's stop impact (a model artefact), not from the seat"}


def seat_summary(cm, ds: xr.Dataset, ahr: dict | None = None) -> dict:
    """summary.json ``seat``: realised placement (backset_mm, height_mm of the head
    restraint, back_angle_deg, H-point), the peak seat-back rotation and an active head
    restraint's set-up and deployment (``ahr``: bmh.core.assemble.active_deployment)."""
    out: dict[str, Any] = {"backset_mm": None, "height_mm": None, "back_angle_deg": None}
    out.update({k: (dict(v) if isinstance(v, dict) else v) for k, v in cm.seat.items()})
    if ahr is not None:
        out["active_head_restraint"] = {**out.get("active_head_restraint", {}), **ahr}
    rot = ds["seatback_rot_deg"].values
    out["seatback_rot_max_deg"] = float(rot.max())
    out["seatback_rot_final_deg"] = float(rot[-1])
    out["head_restraint"] = cm.env.head_restraint is not None
    return out


#: seat contact groups (summary ``seat_contact``): predicate on (occupant surface, role of
#: the seat plane -- its name when it has no role --, body name, root body name) of a pair
CONTACT_GROUPS = {
    "seat_back": lambda surface, plane, body, root: plane == "seat_back",
    "pelvis_on_back": lambda surface, plane, body, root: plane == "seat_back" and body == root,
    "pelvis_on_pan": lambda surface, plane, body, root: plane == "seat_pan" and body == root,
    "thighs_on_pan": lambda surface, plane, body, root: plane == "seat_pan" and body != root,
    "seat_pan": lambda surface, plane, body, root: plane == "seat_pan",
}


def longest_gap_s(t: np.ndarray, f: np.ndarray, t_end: float, threshold: float = CONTACT_THRESHOLD_N) -> tuple[float, float | None]:
    """Longest interval within [0, t_end] during which ``f < threshold`` (contact lost);
    returns (duration [s], start [s] or None). Sampled: a run of k samples below the
    threshold lasts from its first sample to the first sample back in contact (or t_end);
    of runs of equal length the first counts. ``t`` ascending."""
    t = np.asarray(t, dtype=float)
    n = t.size
    m = int(np.searchsorted(t, t_end, side="right"))  # the samples with t <= t_end
    off = np.asarray(f, dtype=float)[:m] < threshold
    if m == 0 or not off.any():
        return 0.0, None
    edges = np.diff(np.concatenate(([0], off.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)  # first sample back in contact (m: none within t_end)
    stops = np.where(ends < m, t[np.minimum(ends, n - 1)], min(t_end, t[-1]))
    dur = stops - t[starts]
    k = int(np.argmax(dur))
    if not dur[k] > 0.0:
        return 0.0, None
    return float(dur[k]), float(t[starts[k]])


def contact_groups(raw: RawResult) -> dict[str, np.ndarray]:
    """Normal force [N] per contact group (:data:`CONTACT_GROUPS`) over time."""
    cm = raw.cm
    root = cm.body_names[0]
    role = {p.name: (p.role or p.name) for p in cm.env.planes}  # seat parts by role, not by name
    out = {}
    for name, pred in CONTACT_GROUPS.items():
        cols = [k for k, ((s, p), b) in enumerate(zip(cm.pair_names, cm.pr_body))
                if pred(s, role.get(p, p), cm.body_names[b], root)]
        out[name] = raw.cn[:, cols].sum(axis=1) if cols else np.zeros(raw.t.size)
    return out


def seat_contact_summary(raw: RawResult, t_load: float) -> dict:
    """summary.json ``seat_contact``: per contact group (:data:`CONTACT_GROUPS`) the normal
    force at t = 0 and the longest loss of contact (force < CONTACT_THRESHOLD_N) while the
    sled accelerates (``t <= t_load``, the pulse duration) and over the whole run; and the
    worst loss during the pulse among the groups in contact at t = 0 (a group that does not
    touch the seat at the start cannot lose it)."""
    t = np.asarray(raw.t, dtype=float)
    out: dict = {}
    worst, worst_group = 0.0, None
    for name, f in contact_groups(raw).items():
        gap, start = longest_gap_s(t, f, t_load)
        gap_all, start_all = longest_gap_s(t, f, float(t[-1]))
        initially = bool(f[0] >= CONTACT_THRESHOLD_N)
        out[name] = {"initial_force_n": float(f[0]), "in_contact_at_start": initially,
                     "longest_loss_during_pulse_s": gap, "loss_start_s": start,
                     "longest_loss_whole_run_s": gap_all, "loss_start_whole_run_s": start_all}
        if initially and (worst_group is None or gap > worst):
            worst, worst_group = gap, name
    out["worst_loss_during_pulse_s"] = worst
    out["worst_group"] = worst_group
    out["definition"] = ("contact lost = total normal force of the group < 1 N; during the pulse = from 0 to "
                         "pulse.duration_s; worst = over the groups in contact at t = 0")
    return out


#: least peak of the pelvis seat-back force [N] for a separation event: the pelvis must have
#: been pressed into the seat back before it can leave it. Why 10 N: ten times the contact
#: threshold, so a pelvis that only touches the back (a few N, as at t = 0 in JARI: 4.6 N)
#: cannot "separate" by a wobble around 1 N in the first samples; a rear impact presses it
#: with hundreds of N (JARI 818 N, generic_seat 2.5 kN). Estimate, not a paper value.
PELVIS_LOADED_N = 10.0


def pelvis_separation_time(t: np.ndarray, f: np.ndarray) -> float | None:
    """First time after the peak of the pelvis seat-back force at which it falls below
    CONTACT_THRESHOLD_N (the pelvis loses contact with the seat back); None if never, or
    if the peak stays below PELVIS_LOADED_N (the pelvis was never pressed into the back)."""
    if f.max() < PELVIS_LOADED_N:
        return None
    ip = int(np.argmax(f))
    below = np.flatnonzero(f[ip:] < CONTACT_THRESHOLD_N)
    if below.size == 0:
        return None
    return float(t[ip + below[0]])


#: head rotation relative to T1 [deg] above which the head counts as extended relative to
#: T1 (ends the S-shape window of :func:`max_head_retraction`). Why 2 deg: it must lie
#: above the noise of the quantity -- the head-T1 angle of a run starts at exactly 0 and
#: wanders by hundredths of a degree around 0 before the neck is loaded (with a 0 deg
#: threshold the window could end at a few ms when such a wobble turns positive), and a
#: volunteer's film-target head angle is resolved to about a degree -- and well below the
#: extension that follows (25-60 deg at 9.3 km/h without head restraint), so that it marks
#: the onset of extension, not a stage of it. Estimate, not a paper value.
RETRACTION_EXTENSION_THRESHOLD_DEG = 2.0
#: least rearward travel of the OC relative to T1 [m] (from its value at t = 0) that counts
#: as a head retraction (:func:`max_head_retraction`). Why 1 mm: far above the numerical
#: noise of the quantity before the neck is loaded (1e-17 to 1e-12 m in the first samples),
#: about the resolution of a volunteer's film-target positions, and far below a real
#: retraction (JARI 9.3 km/h: 15 mm). Without it a head that only moves forward relative to
#: T1 (pushed by a close head restraint) had its "retraction" at 0.2 ms. Estimate.
RETRACTION_MIN_M = 1e-3


def max_head_retraction(t: np.ndarray, oc_rel_t1_x_m: np.ndarray, head_rel_t1_rot_deg: np.ndarray,
                        threshold_deg: float = RETRACTION_EXTENSION_THRESHOLD_DEG) -> dict:
    """Maximum head retraction = the most prominent S-shape (seed paper §4: "the maximum
    head retraction relative to the upper torso (also defined as the most prominent
    S-shape)"): the most rearward OC relative to T1 (minimum of ``oc_rel_t1_x_m``) while
    the head is not yet extended relative to T1, i.e. from the start until
    ``head_rel_t1_rot_deg`` first exceeds ``threshold_deg`` (the whole run if it never
    does). Once the head extends, the neck turns from the S into a C shape and a rearward
    OC is extension, not retraction.

    Returns ``time_s`` (the event; None when the OC never gets RETRACTION_MIN_M rearward
    of its initial position relative to T1 in the window: no retraction -- so the event
    cannot fire at the first samples), ``value_m`` (the most rearward OC x relative to T1
    in the window, < 0 = rearward), ``window_end_s`` (first time the head is extended past
    the threshold, None if never), ``at_window_end`` (the minimum lies on the window end:
    the OC was still moving rearward when the head began to extend), ``threshold_deg``,
    ``min_rearward_m`` and ``definition``.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(oc_rel_t1_x_m, dtype=float)
    h = np.asarray(head_rel_t1_rot_deg, dtype=float)
    above = np.flatnonzero(h > threshold_deg)
    end = int(above[0]) if above.size else t.size  # first sample outside the window
    end = max(end, 1)
    k = int(np.argmin(x[:end]))
    retracted = bool(x[k] - x[0] <= -RETRACTION_MIN_M)
    return {"time_s": float(t[k]) if retracted else None, "value_m": float(x[k]),
            "window_end_s": float(t[end]) if above.size else None,
            "at_window_end": bool(retracted and above.size and k == end - 1),
            "threshold_deg": float(threshold_deg),
            "min_rearward_m": RETRACTION_MIN_M,
            "definition": "most rearward oc_rel_t1_x_m while head_rel_t1_rot_deg <= threshold_deg "
                          "(from the start until the head first extends past the threshold relative to T1); "
                          "null when it is less than min_rearward_m rearward of its value at t = 0"}
