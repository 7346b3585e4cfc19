"""Seating: the occupant's posture for a seat at any adjustment (part of the initial balance).

An environment's ``[posture]`` is the posture its occupant was set up in for one seat
adjustment: the seat-back angle and cushion angle of its ``[seating]`` table
(``back_angle``, ``cushion_angle``). When the seat is adjusted away from them (a
``--set`` of the seat-back or cushion ``normal_angle``, a study factor, another seat file
with the same table), the occupant is seated into it the way the protocols' positioning
does it -- the torso reclined with the seat back, the pelvis in the bight, the thighs on
the cushion, the feet on the floor -- before the root pose is solved
(:func:`bmh.core.assemble.equilibrate`; docs/model.md "Seating"):

* **torso**: the seat back's change ``d_back`` (rad, + reclined) turns the torso line (hip
  joint centre = H-point to the lowest neck joint, C7-T1) by exactly ``d_back``. A share
  of it (:data:`PELVIS_SHARE` of the rule) is a turn of the pelvis with everything above
  it about the H-point (the hip takes it back: the thighs stay); the rest is bent into the
  spine joints between the pelvis and the neck (the joints on the path from the root body
  to the head that are not neck joints) in proportion to each joint's ROM width.
* **head**: the neck joints take back the recline above them in proportion to their ROM
  widths: the head keeps its orientation relative to the horizontal (up to the pelvis'
  settling in the balance).
* **arms**: the shoulder takes back the recline of the body it hangs from.
* **thighs**: the cushion's change ``d_cushion`` (rad, + front up) turns the hip by
  ``d_cushion``; the knee turns so that the heel (point ``heel``) keeps its height below
  the hip joint centre (:func:`knee_for_heel_height`); where it cannot, the thigh turns as
  far as the straight-hanging leg still reaches that height.
* **placement**: the balance starts from the pelvis turned by its share and moved along x
  until its back surfaces touch the seat back (:func:`placement`).

The rules (:data:`RULES`: pelvis share, hips relaxed or held) are tried in turn until a
balance carries the occupant on the cushion, the back and the floor
(:func:`contacts_from`). The seated angles become the posture: the joints' laws measure
their deflection from them and the tone holds them. With no ``[seating]`` table, or with
the seat at the ``[seating]`` angles (within :data:`SAME_ANGLE`), nothing changes (the
shipped cases are bit-identical to the posture-only balance).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from bmh.core import dynamics as dyn
from bmh.errors import SimulationError

#: seat angles closer than this [rad] to the set-up adjustment are the set-up adjustment
#: (a cushion angle given as a plane normal 90 deg + a and as a differ by rounding only)
SAME_ANGLE = 1e-9


@dataclass
class Seating:
    """The seating of one case: the seat's deviation from the posture's set-up and the
    posture change it gives (joint row -> added angle [rad])."""

    back_angle: float | None  # [rad] seat-back face from vertical (+ reclined), None: no back
    cushion_angle: float | None  # [rad] cushion from horizontal (+ front up), None: no pan
    d_back: float = 0.0  # [rad] seat-back angle minus the posture's set-up angle
    d_cushion: float = 0.0  # [rad] cushion angle minus the posture's set-up angle
    dq: dict[int, float] = field(default_factory=dict)
    rule: str = "mixed"  # the recline rule (RULES)
    hips_relaxed: bool = False  # the hips relaxed in the balance (RELAXED)
    thigh_turn: float = 0.0  # [rad] hip turn given to the thigh (d_cushion, less where the foot would leave the floor)
    pelvis_turn: float = 0.0  # [rad] expected turn of the pelvis (root) with the recline: the balance starts there
    recline: float = 0.0  # [rad] spine bending (sum over the spine joints) of the recline

    @property
    def active(self) -> bool:
        return self.d_back != 0.0 or self.d_cushion != 0.0


def seat_angles(env) -> tuple[float | None, float | None]:
    """(seat-back angle, cushion angle) [rad] of the environment: the first plane with
    the role ``seat_back`` (normal angle = angle from vertical) and ``seat_pan`` (normal
    angle - 90 deg = angle from horizontal, + front up); None where there is none."""
    back = next((p.normal_angle for p in env.planes if p.role == "seat_back"), None)
    pan = next((p.normal_angle - np.pi / 2 for p in env.planes if p.role == "seat_pan"), None)
    return back, pan


def _chain(cm, body: int) -> list[int]:
    """Body rows from the root's child up to ``body`` (each row is the child of its joint)."""
    out = []
    while body > 0:
        out.append(body)
        body = int(cm.parent[body])
    return out[::-1]


def _rom_width(cm, row: int) -> float:
    j = cm.model.joints[row - 1]
    return float(j.rom[1] - j.rom[0])


def _posture_q(cm) -> np.ndarray:
    """State vector of the environment's posture with the root at the reference placement."""
    q = np.zeros(cm.ndof)
    for i in range(1, cm.nocc):
        q[i + 2] = cm.jl[i, dyn.JL_QREF]
    return q


def knee_for_heel_height(knee: np.ndarray, heel: np.ndarray, turn: float) -> float:
    """Knee turn [rad] that keeps the heel at its height when the thigh turns by ``turn``
    about the hip joint centre (at the origin); ``knee``, ``heel``: (x, h) [m] relative to
    the hip. Raises ValueError when the heel cannot reach its height."""
    c, s = np.cos(turn), np.sin(turn)
    k1 = np.array([c * knee[0] - s * knee[1], s * knee[0] + c * knee[1]])
    r = heel - knee
    rr = float(np.hypot(*r))
    psi = float(np.arctan2(r[1], r[0]))
    arg = (heel[1] - k1[1]) / rr
    if abs(arg) > 1.0:
        raise ValueError(arg)
    beta = float(np.arcsin(arg)) - psi  # shank turn in the world from its posture
    return beta - turn


#: joints relaxed in the balance of a seated occupant (no tone; their angle an unknown, as
#: the environment's meta.relaxed_joints): the thighs rest on the cushion under gravity
RELAXED = ("hip",)
#: the recline rules with the hips relaxed or not, tried in this order until a balance
#: seats the occupant (:func:`contacts_from`; module docstring)
RULES = (("mixed", True), ("mixed", False), ("spine", True), ("spine", False), ("pelvis", True),
         ("pelvis", False))
#: share of the recline taken by the pelvis turning about the H-point, per rule (the spine
#: bends for the rest)
PELVIS_SHARE = {"mixed": 0.5, "spine": 0.0, "pelvis": 1.0}


def seating_for(cm, rule: str = RULES[0][0]) -> Seating:
    """The posture change that seats the occupant of ``cm`` into its seat by the recline
    ``rule`` (one of :data:`RULES`; see the module docstring)."""
    env = cm.env
    back, pan = seat_angles(env)
    st = Seating(back, pan, rule=rule)
    ref = env.seating
    if ref is None or cm.tree.root_fixed:
        return st
    if back is not None and ref.back_angle is not None:
        st.d_back = float(back - ref.back_angle)
    if pan is not None and ref.cushion_angle is not None:
        st.d_cushion = float(pan - ref.cushion_angle)
    # the set-up adjustment itself, up to the rounding of the angle's conversion to radians
    if abs(st.d_back) <= SAME_ANGLE:
        st.d_back = 0.0
    if abs(st.d_cushion) <= SAME_ANGLE:
        st.d_cushion = 0.0
    if not st.active:
        return st
    if st.d_back != 0.0:
        _recline(cm, st, rule)
    if st.d_cushion != 0.0:
        _legs(cm, st)
    return st


def _recline(cm, st: Seating, rule: str) -> None:
    """The torso's recline by ``st.d_back`` (into ``st.dq``), by the rule ``rule``."""
    model = cm.model
    names = cm.body_names
    try:
        head = names.index(model.landmark("head_top").body)
    except KeyError:
        head = names.index("head") if "head" in names else -1
    if head < 0:
        raise SimulationError("seating: the seat back is adjusted but the occupant has no head "
                              "(landmark role 'head_top'), expected one to find the spine")
    path = _chain(cm, head)
    spine = [r for r in path if not model.joints[r - 1].neck]
    neck = [r for r in path if model.joints[r - 1].neck]
    if not spine:
        raise SimulationError("seating: no spine joint between the pelvis and the neck to recline the torso")
    share = PELVIS_SHARE[rule]
    recline_at = {0: 0.0}  # turn of each body of the path relative to the root body
    if share > 0.0:
        # the pelvis and the spine above it turn as one by share x d_back about the hip
        # joint centre (the H-point, as the H-point machine's back pan turns), the thighs
        # keep their place on the cushion (the hip takes it back)
        jn = [j.name for j in model.joints]
        if "hip" not in jn:
            raise SimulationError("seating: the seat back is adjusted but the occupant has no 'hip' joint "
                                  "to recline the torso about")
        hip = jn.index("hip") + 1
        st.pelvis_turn = share * st.d_back
        st.dq[hip] = st.dq.get(hip, 0.0) - st.pelvis_turn
    rest = st.d_back - st.pelvis_turn
    if rest != 0.0:
        # the spine joints bend (shares: their ROM widths) by the recline that turns the
        # torso line (H-point to C7-T1) by the rest -- their pivots are above the hip, so
        # the spine bends more than that (Newton on the kinematics)
        ws = np.array([_rom_width(cm, r) for r in spine])
        ws = ws / ws.sum()
        q = _posture_q(cm)
        ta0 = torso_angle(cm, q)
        phi = rest
        if ta0 is not None:
            for _ in range(30):
                qq = q.copy()
                qq[np.array(spine) + 2] += ws * phi
                f = _torso_angle(cm, qq) - ta0 - rest
                if abs(f) < 1e-13:
                    break
                qq[np.array(spine) + 2] += ws * 1e-7
                df = (_torso_angle(cm, qq) - ta0 - rest - f) / 1e-7
                phi -= f / df
        st.recline = float(phi)
        for r, w in zip(spine, ws, strict=True):
            st.dq[r] = st.dq.get(r, 0.0) + phi * w
    acc = 0.0
    for r in path:
        acc += st.dq.get(r, 0.0)
        recline_at[r] = acc
    for r in recline_at:  # in the world: the pelvis' own turn under every body
        recline_at[r] += st.pelvis_turn
    if neck:
        wn = np.array([_rom_width(cm, r) for r in neck])
        wn = wn / wn.sum()
        total = recline_at[int(cm.parent[neck[0]])]
        for r, w in zip(neck, wn, strict=True):
            st.dq[r] = st.dq.get(r, 0.0) - total * w
    for k, j in enumerate(model.joints, start=1):  # arms: joints named shoulder
        if j.name == "shoulder":
            st.dq[k] = st.dq.get(k, 0.0) - recline_at.get(int(cm.parent[k]), 0.0)


def _legs(cm, st: Seating) -> None:
    """The thighs on a cushion turned by ``st.d_cushion``, the heel at its height (into ``st.dq``)."""
    model = cm.model
    names = cm.body_names
    jn = [j.name for j in model.joints]
    if "hip" not in jn or "knee" not in jn:
        raise SimulationError("seating: the cushion is adjusted but the occupant has no 'hip' and 'knee' "
                              "joints to seat the thighs on it")
    hip, knee = jn.index("hip") + 1, jn.index("knee") + 1
    heel_pt = next((p for p in model.points if p.name == "heel" or p.role == "heel"), None)
    if heel_pt is None:
        raise SimulationError("seating: the cushion is adjusted but the occupant has no 'heel' point "
                              "to keep the foot on the floor")
    # hip, knee and heel at the environment's posture (root at the reference placement)
    q = _posture_q(cm)
    ws = _frames(cm, q)
    hb = names.index(heel_pt.body)
    loc = np.asarray(heel_pt.at, dtype=float) - cm.origin_ref[hb]
    c, s_ = np.cos(ws.th[hb]), np.sin(ws.th[hb])
    heel_w = ws.o[hb] + np.array([c * loc[0] - s_ * loc[1], s_ * loc[0] + c * loc[1]])
    kn = ws.o[knee] - ws.o[hip]
    he = heel_w - ws.o[hip]
    turn = st.d_cushion
    try:
        kt = knee_for_heel_height(kn, he, turn)
    except ValueError:
        # the heel cannot keep its height (the knee rises too far): the thigh turns as
        # far as the leg, hanging straight from the knee to the heel, still reaches it
        # -- it rests on the cushion's front, the foot stays on the floor
        lo, hi = 0.0, turn
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            try:
                knee_for_heel_height(kn, he, mid)
                lo = mid
            except ValueError:
                hi = mid
        turn = lo
        kt = knee_for_heel_height(kn, he, turn)
    st.thigh_turn = float(turn)
    st.dq[hip] = st.dq.get(hip, 0.0) + turn
    st.dq[knee] = st.dq.get(knee, 0.0) + kt


def placement(cm, st: Seating) -> np.ndarray:
    """Root pose (x, h, theta) the balance of a seated occupant starts from (and where the
    friction anchors are taken): the pelvis turned by ``st.pelvis_turn`` and moved along x
    until its surfaces paired with the seat back just touch it -- the occupant pushed
    back into the bight, as the protocols' positioning does. (0, 0, 0) when not seated
    or when the pelvis has no surface paired with the seat back."""
    root0 = np.array([0.0, 0.0, st.pelvis_turn])
    if not st.active:
        return root0
    q = _posture_q(cm)
    q[2] = st.pelvis_turn
    ws = _frames(cm, q)
    c = cm.contacts
    gaps, nx = [], 0.0
    for k in range(c.body.size):
        pl = int(c.plane[k])
        if int(c.body[k]) != 0 or cm.plane_roles[pl] != "seat_back":
            continue
        pb = int(c.pl_body[pl])
        po = c.pl_pt[pl] + (cm.origin_ref[pb] if pb >= 0 else 0.0)  # seat bodies at their design angle
        n = c.pl_n[pl]
        cb, sb = np.cos(ws.th[0]), np.sin(ws.th[0])
        for loc in (c.a[k], c.b[k]):
            p = ws.o[0] + np.array([cb * loc[0] - sb * loc[1], sb * loc[0] + cb * loc[1]])
            gaps.append(float((p - po) @ n))
        nx = float(n[0])
    if gaps and nx > 0.1:
        root0[0] = -min(gaps) / nx
    return root0


#: a contact group carries the occupant when its normal force exceeds this [N]
CONTACT_MIN_N = 1.0


def describe(cm, st: Seating) -> str:
    """The seat geometry of a case in words (for an error that names it)."""
    parts = []
    if st.back_angle is not None:
        parts.append(f"seat back {np.degrees(st.back_angle):.4g} deg from vertical")
    if st.cushion_angle is not None:
        parts.append(f"cushion {np.degrees(st.cushion_angle):.4g} deg front up")
    hr = cm.env.head_restraint
    if hr is not None:
        parts.append(f"head restraint backset {hr.backset * 1e3:.4g} mm, height {hr.height * 1e3:.4g} mm")
    ref = cm.env.seating
    if st.active and ref is not None:
        setup = "/".join(f"{np.degrees(a):.4g}" for a in (ref.back_angle, ref.cushion_angle) if a is not None)
        parts.append(f"posture set up at {setup} deg, seated with the torso reclined "
                     f"{np.degrees(st.d_back):+.3g} deg and the thighs turned {np.degrees(st.d_cushion):+.3g} deg")
    elif ref is None and not cm.tree.root_fixed:
        parts.append("no [seating] table: the posture is kept as written")
    return f"{cm.env.name} seat: " + ", ".join(parts) if parts else f"{cm.env.name}: no seat planes"


def torso_line(cm, q: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(hip joint centre, lowest neck joint centre) in the world at ``q`` [m], None when the
    occupant has no joint named ``hip`` or no neck joint on the path to the head."""
    jn = [j.name for j in cm.model.joints]
    neck = [k for k, j in enumerate(cm.model.joints, start=1) if j.neck]
    if "hip" not in jn or not neck:
        return None
    hip = jn.index("hip") + 1
    low = min(neck, key=lambda r: len(_chain(cm, r)))  # the neck joint nearest the root
    ws = _frames(cm, q)
    return ws.o[hip].copy(), ws.o[low].copy()


class _Frames(NamedTuple):
    o: np.ndarray  # [nb, 2] body-frame origins [m]
    th: np.ndarray  # [nb] body angles [rad]


def _frames(cm, q: np.ndarray) -> _Frames:
    """Body-frame origins and angles at ``q`` from :func:`bmh.core.dynamics.postprocess` on a
    one-sample record: the kernel a run compiles anyway for its responses (calling
    ``dyn.kinematics`` from Python would compile a kernel of its own on a first run)."""
    nb = cm.parent.size
    out = dyn.make_output(1, q.size, nb, cm.pr_body.size)
    out.q[0] = q
    pos, ang = np.zeros((1, nb, 2)), np.zeros((1, nb))
    dyn.postprocess(out, cm.tree, cm.workspace(), np.arange(nb, dtype=np.int64), np.zeros((nb, 2)),
                    np.zeros(0, dtype=np.int64), pos, np.zeros((1, nb, 2)), ang, np.zeros((1, 0, 3)))
    return _Frames(pos[0], ang[0])


def torso_angle(cm, q: np.ndarray) -> float | None:
    """Torso angle [rad] at ``q``: the line from the hip joint centre (H-point) to the lowest
    neck joint centre (C7-T1), from vertical, + reclined (rearward at the top)."""
    line = torso_line(cm, q)
    if line is None:
        return None
    d = line[1] - line[0]
    return float(np.arctan2(-d[0], d[1]))


def _torso_angle(cm, q: np.ndarray) -> float:
    a = torso_angle(cm, q)
    assert a is not None
    return a


def contacts_from(cm, cn: np.ndarray) -> dict[str, bool]:
    """Which seat contacts carry load (normal forces ``cn`` of the pairs at the
    equilibrium): the pelvis on the pan and on the back (in the bight), the thighs on the
    pan, the feet on the floor (every pair of a plane with the role floor)."""
    roles = np.array([cm.plane_roles[p] for p in cm.contacts.plane])
    body = cm.contacts.body
    return {"pelvis_on_pan": float(cn[(body == 0) & (roles == "seat_pan")].sum()) > CONTACT_MIN_N,
            "pelvis_on_back": float(cn[(body == 0) & (roles == "seat_back")].sum()) > CONTACT_MIN_N,
            "thighs_on_pan": float(cn[(body != 0) & (roles == "seat_pan")].sum()) > CONTACT_MIN_N,
            "feet_on_floor": float(cn[roles == "floor"].sum()) > CONTACT_MIN_N}


def seat_report(cm, st: Seating, contacts: dict[str, bool]) -> dict:
    """summary.json ``seat`` keys of the seating (static measurement at t = 0)."""
    out: dict = {"seated": st.active, "seating_rule": st.rule if st.active else "posture",
                 "hips_relaxed": st.hips_relaxed,
                 "contacts": dict(contacts), "recline_deg": float(np.degrees(st.d_back)),
                 "spine_recline_deg": float(np.degrees(st.recline)),
                 "pelvis_turn_deg": float(np.degrees(st.pelvis_turn)),
                 "thigh_turn_deg": float(np.degrees(st.thigh_turn))}
    if st.cushion_angle is not None:
        out["cushion_angle_deg"] = float(np.degrees(st.cushion_angle))
    ta = torso_angle(cm, cm.q0)
    if ta is not None:
        out["torso_angle_deg"] = float(np.degrees(ta))
    names = cm.body_names
    if "head" in names:
        head = names.index("head")
        rot = cm.q0[2] + sum(cm.q0[r + 2] for r in _chain(cm, head))
        # rotation of the head from its reference-posture orientation (+ extension)
        out["head_angle_deg"] = float(np.degrees(rot))
    return out
