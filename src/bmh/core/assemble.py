"""Build the core's arrays from the specs, find the initial static equilibrium, run.

The initial state (issue: "at rest in static equilibrium on the seat under gravity"):
with every joint held at its initial posture angle, the root pose (x, h, theta) is solved
so that the whole body is in equilibrium on the seat (contact pressures on their loading
curves, no friction at rest). Each joint then needs a constant torque to hold the
posture: this *tone* torque (the posture-holding muscle tone of a seated volunteer) is
computed from the same equilibrium and added to the joint law. The state then has zero
acceleration, so a run with a zero pulse stays where it is. The joint laws' deflection is
measured from the initial posture (ROM and stiffness apply from there).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from bmh.core import dynamics as dyn
from bmh.core import seating
from bmh.env.pulse import pulse_onset
from bmh.errors import ModelDefinitionError, SimulationError
from bmh.laws import (
    AH_BODY,
    AH_LOAD,
    AH_PHI,
    AH_TDEP,
    AH_TFIRE,
    BP_ABODY,
    BP_AH,
    BP_AX,
    BP_BBODY,
    BP_BH,
    BP_BODY,
    BP_BODY2,
    BP_BX,
    BP_C,
    BP_K,
    BP_P2H,
    BP_P2X,
    BP_PH,
    BP_PX,
    BP_RETRACT,
    BP_SLACK,
    CONTACT_LAWS,
    CV_NL,
    CV_NU,
    CV_OL,
    CV_OU,
    CV_SR,
    DEFAULT_CONTACT_LAW,
    HINGE_LAWS,
    JL_TAB0,
    JL_X0,
    JOINT_AHR,
    JOINT_LAWS,
    JOINT_RECLINER,
    JOINT_RECLINER_CURVE,
    MG_FECC,
    MG_KHILL,
    MG_LO,
    MG_ME,
    MG_MF,
    MG_REF,
    MG_TACT,
    MG_TDEACT,
    MG_THSAT,
    MG_TON,
    MG_UP,
    MG_WMAX,
    N_CONTACT_X,
    N_RECLINER_PTS,
    RC_NL,
    RC_NU,
    RL_K,
    RL_K2,
    RL_MY,
    contact_plugin_columns,
    contact_plugins,
    joint_plugins,
    law_columns,
    plugin_columns,
)
from bmh.model.spec import OCCUPANT_PLANE_PREFIX, EnvironmentSpec, ModelSpec
from bmh.units import G0

PULSE_TABLE_DT = 1e-5  # [s] resolution of the pulse table used inside the core
#: starting root poses (x [m], h [m], theta [rad]) of the equilibrium solve, tried in turn
EQUILIBRIUM_STARTS = ((0.0, 0.0, 0.0), (0.0, -0.01, 0.0), (0.0, -0.02, 0.0), (-0.01, -0.02, 0.02),
                      (0.01, -0.02, -0.02), (0.0, -0.03, 0.05), (0.0, -0.03, -0.05))
#: largest settling of the root from the reference placement that counts as "seated in the
#: environment's posture" (|x|, |h| [m], |theta| [rad]); the seat planes are placed under the
#: reference posture, so a real equilibrium is a few cm and degrees away. A root solution
#: beyond this (e.g. the occupant lying on the seat back) is rejected, not simulated.
EQUILIBRIUM_MAX_SETTLE = (0.08, 0.08, 0.20)
#: the same for an occupant seated into an adjusted seat (bmh.core.seating): estimate --
#: the torso reclines about the spine while a seat back given by a face angle turns about
#: that face's point, so the pelvis slides along the cushion to stay in the bight (89-94 mm
#: forward for the generic seat's back at 35 deg instead of 25, bmh50m); 150 mm forward or
#: back still rejects an occupant lying on the back
SEATED_MAX_SETTLE = (0.15, 0.08, 0.20)
#: largest turn of a relaxed joint from its posture angle in the initial balance [rad]
RELAXED_MAX_TURN = 0.35


@dataclass
class CoreModel:
    """Arrays of one (occupant, environment) case, ready for the compiled core.

    The arrays travel to the core as the bundles ``tree``, ``joints`` and ``contacts``
    (NamedTuples of :mod:`bmh.core.dynamics`); the attributes ``parent``, ``jl``,
    ``pr_body``... are views of the same arrays (writing into them changes the case).
    Bodies ``0 .. nocc-1`` are the occupant's, the rest the environment's (seat back...).
    """

    model: ModelSpec
    env: EnvironmentSpec
    body_names: list[str]
    tree: dyn.Tree
    joints: dyn.Joints | dyn.JointsWithPlugins
    contacts: dyn.Contacts | dyn.ContactsWithLaws
    origin_ref: np.ndarray  # reference-posture origin of each body frame (world)
    pair_names: list[tuple[str, str]]
    tab_dt: float
    tab_a: np.ndarray
    g: float = G0
    q0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mem0: dyn.Memory | None = None
    #: the initial balance's unknowns (root x, h, theta and the relaxed joints' angles)
    x_eq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    nocc: int = 0
    plane_names: list[str] = field(default_factory=list)
    plane_roles: list[str] = field(default_factory=list)
    #: realised seat placement (summary.json ``seat``), set by :func:`equilibrate`
    seat: dict = field(default_factory=dict)
    #: pulse onset [s] (:func:`bmh.env.pulse.pulse_onset`): the joints' damping times
    #: t1..t4 in ``jl`` count from it (they are stored as onset + the model's values)
    pulse_onset_s: float = 0.0
    #: the active muscle groups' parameter rows [ng, N_MG] (bmh.laws MG_*; read only): the
    #: model file's [muscles] tables, their onset times counted from the pulse onset
    muscle_p: np.ndarray = field(default_factory=lambda: np.zeros((0, dyn.N_MG)))
    muscle_names: list[str] = field(default_factory=list)
    #: the belt segments' parameter rows [ns, N_BP] (bmh.laws BP_*; read only) and names
    belt_p: np.ndarray = field(default_factory=lambda: np.zeros((0, dyn.N_BP)))
    belt_names: list[str] = field(default_factory=list)

    @property
    def ndof(self) -> int:
        return self.tree.parent.size + 2

    # views of the bundles (names of the earlier flat layout)
    parent = property(lambda self: self.tree.parent)
    jpos = property(lambda self: self.tree.jpos)
    cgl = property(lambda self: self.tree.cgl)
    mass = property(lambda self: self.tree.mass)
    inertia = property(lambda self: self.tree.inertia)
    jl = property(lambda self: self.joints.p)
    pr_body = property(lambda self: self.contacts.body)
    pr_a = property(lambda self: self.contacts.a)
    pr_b = property(lambda self: self.contacts.b)
    pr_w = property(lambda self: self.contacts.w)
    pr_law = property(lambda self: self.contacts.law)
    pr_plane = property(lambda self: self.contacts.plane)
    pl_pt = property(lambda self: self.contacts.pl_pt)
    pl_n = property(lambda self: self.contacts.pl_n)
    law = property(lambda self: self.contacts.claw)
    mem_p0 = property(lambda self: self.mem0.p if self.mem0 is not None else np.zeros(0))
    mem_d0 = property(lambda self: self.mem0.d if self.mem0 is not None else np.zeros(0))
    mem_u0 = property(lambda self: self.mem0.u if self.mem0 is not None else np.zeros(0))

    def local(self, body: str, point_xh: tuple[float, float]) -> np.ndarray:
        b = self.body_names.index(body)
        return np.asarray(point_xh) - self.origin_ref[b]

    def workspace(self) -> dyn.Workspace:
        return dyn.make_workspace(self.tree.parent.size, self.contacts.body.size)

    def muscles(self, nrec: int) -> dyn.Muscles | dyn.NoMuscles:
        """The muscle groups with a fresh state (no activation yet) and room for nrec samples:
        every evaluation or run starts from its own (the case itself holds no run state)."""
        if self.muscle_p.shape[0] == 0:  # the type that compiles no muscle code
            return dyn.NO_MUSCLES
        return dyn.make_muscles(self.muscle_p, nrec)

    def belts(self, nrec: int) -> dyn.Belts | dyn.NoBelts:
        """The belt segments with a fresh state (free lengths taken at the first accepted step)
        and room for nrec samples."""
        if self.belt_p.shape[0] == 0:  # the type that compiles no belt code
            return dyn.NO_BELTS
        return dyn.make_belts(self.belt_p, nrec)

    def system(self, nrec: int) -> dyn.System:
        """The case as the core takes it, with fresh muscle and belt states for one run."""
        return dyn.System(self.tree, self.joints, self.contacts, self.muscles(nrec), self.belts(nrec))

    def env_body(self, role: str) -> int | None:
        """Index of the environment body with this role (None if there is none)."""
        for bs in self.env.bodies:
            if bs.role == role:
                return self.body_names.index(bs.name)
        return None

    def pairs_with_role(self, role: str) -> np.ndarray:
        """Boolean mask of the contact pairs whose plane has this role."""
        return np.array([self.plane_roles[p] == role for p in self.contacts.plane], dtype=bool)


#: faces of a head restraint (front, rounded top and bottom edges as chamfers)
HR_FACES = ("front", "top_edge", "bottom_edge")
_FAR = 1e3  # [m] where the head restraint waits while the occupant's equilibrium is solved


def _expand_surfaces(model: ModelSpec, names) -> list[str]:
    """Surface names, contour names replaced by their chord surfaces."""
    out = []
    contours = {c.name: c for c in model.contours}
    for n in names:
        if n in contours:
            out += [f"{n}_{i + 1}" for i in range(contours[n].segments)]
        else:
            out.append(n)
    return out


def pulse_table(env: EnvironmentSpec, pulse_scale: float = 1.0) -> np.ndarray:
    """The sled pulse on the core's uniform table (step PULSE_TABLE_DT, 0 outside)."""
    t = np.asarray(env.pulse.time_s)
    a = np.asarray(env.pulse.accel_m_s2) * pulse_scale
    nt = int(np.ceil(t[-1] / PULSE_TABLE_DT)) + 2
    tab_t = np.arange(nt) * PULSE_TABLE_DT
    tab_a = np.interp(tab_t, t, a, left=0.0, right=0.0)
    if t[0] == 0.0:
        tab_a[0] = a[0]
    return tab_a


def pulse_onset_of(env: EnvironmentSpec) -> float:
    """The onset [s] of the environment's pulse (:func:`bmh.env.pulse.pulse_onset`)."""
    return float(pulse_onset(np.asarray(env.pulse.time_s), np.asarray(env.pulse.accel_m_s2)))


def build(model: ModelSpec, env: EnvironmentSpec, *, pulse_scale: float = 1.0) -> CoreModel:
    """Arrays for the core; the initial state is not solved yet (see :func:`equilibrate`)."""
    names = [b.name for b in model.bodies]
    nocc = len(names)
    nb = nocc + len(env.bodies)
    parent = np.full(nb, -1, dtype=np.int64)
    root_of = np.zeros(nb, dtype=np.int64)
    origin = np.zeros((nb, 2))
    jl = np.zeros((nb, dyn.N_JL))
    jcode = np.zeros(nb, dtype=np.int64)
    posture = dict(env.posture)
    # the model's time-dependent parts (the damping schedule) count from the pulse onset,
    # not from t = 0: the occupant is at rest until the pulse starts (docs/conventions.md)
    onset = pulse_onset_of(env)
    for i, j in enumerate(model.joints, start=1):
        assert j.child == names[i]
        parent[i] = names.index(j.parent)
        origin[i] = j.centre
        jcode[i] = JOINT_LAWS[j.law].code
        jl[i, dyn.JL_K] = j.stiffness
        jl[i, dyn.JL_LO], jl[i, dyn.JL_HI] = j.rom
        jl[i, dyn.JL_KEND] = j.end_stiffness
        jl[i, dyn.JL_KHARD] = j.end_hardening
        jl[i, dyn.JL_CA], jl[i, dyn.JL_CB], jl[i, dyn.JL_CC] = j.damping
        jl[i, dyn.JL_T1:dyn.JL_T4 + 1] = np.asarray(j.damping_times, dtype=float) + onset
        jl[i, dyn.JL_QREF] = posture.get(j.name, 0.0)
        law_params = dict(j.params)
        for k, key in enumerate(law_columns(j.law)):  # a law's own parameters (plug-in or built-in)
            jl[i, JL_X0 + k] = law_params[key]
    jpos = np.zeros((nb, 2))
    for i in range(1, nocc):
        jpos[i] = origin[i] - origin[parent[i]]
    cgl = np.zeros((nb, 2))
    cgl[:nocc] = np.array([np.asarray(b.cg) - origin[i] for i, b in enumerate(model.bodies)])
    mass = np.zeros(nb)
    inertia = np.zeros(nb)
    mass[:nocc] = [b.mass for b in model.bodies]
    inertia[:nocc] = [b.inertia for b in model.bodies]
    # environment bodies: hinged to the sled (design position = angle 0 at t = 0)
    for i, bs in enumerate(env.bodies, start=nocc):
        names.append(bs.name)
        origin[i] = bs.hinge
        if bs.parent is None:  # hinged to the sled
            jpos[i] = bs.hinge
            root_of[i] = i
        else:  # hinged to another seat body (defined before it)
            parent[i] = names.index(bs.parent)
            jpos[i] = np.asarray(bs.hinge) - origin[parent[i]]
            root_of[i] = root_of[parent[i]]
        cgl[i] = np.asarray(bs.cg) - np.asarray(bs.hinge)
        mass[i] = bs.mass
        inertia[i] = bs.inertia
        lp = dict(bs.law_params)
        jcode[i] = HINGE_LAWS[bs.law].code
        if bs.law == "recliner":
            jl[i, RL_K] = lp["stiffness"]
            jl[i, RL_MY] = lp["yield_moment"]
            jl[i, RL_K2] = lp["post_yield_stiffness"]
            jl[i, dyn.JL_CA] = jl[i, dyn.JL_CB] = jl[i, dyn.JL_CC] = lp["damping"]
        elif bs.law == "recliner_curve" and bs.curve is not None:
            jl[i, dyn.JL_CA] = jl[i, dyn.JL_CB] = jl[i, dyn.JL_CC] = lp["damping"]
            _put_recliner_curve(jl[i], bs.curve)
        elif bs.law == "active_head_restraint":
            ah = env.head_restraint.active if env.head_restraint is not None else None
            assert ah is not None and ah.body == bs.name
            # the servo's stiffness and damping (JL_K, JL_CA..) are set with the pivot, when
            # the pad is placed (place_head_restraint); until then the hinge is free
            jl[i, AH_PHI] = -ah.forward_tilt  # forward tilt = flexion = - SAE y rotation
            jl[i, AH_TDEP] = ah.deployment_time
            jl[i, AH_LOAD] = ah.trigger_load if ah.trigger_load is not None else np.inf
            jl[i, AH_TFIRE] = ah.trigger_time if ah.trigger_time is not None else -1.0
            jl[i, AH_BODY] = names.index(ah.parent)

    surf = {s.name: s for s in model.surfaces}
    law_names = [lw.name for lw in model.laws] + [f.name for f in env.foams]
    foam_row = {f.name: len(model.laws) + i for i, f in enumerate(env.foams)}
    # planes: the environment's, then the head restraint's faces (placed by equilibrate)
    planes = [_with_the_cushion(env, p) for p in env.planes]
    # the occupant's own planes an environment pair names (occupant.NAME: the model's [contact_planes])
    own_planes = {p.name: p for p in model.planes}
    for i, (sname, pname) in enumerate(env.pairs):
        if pname.startswith(OCCUPANT_PLANE_PREFIX) and pname not in {p.name for p in planes}:
            if pname not in own_planes:
                raise ModelDefinitionError(
                    f"contacts.pairs[{i}]: plane {pname!r} is not a plane of the occupant model {model.name!r} "
                    f"(its contact_planes: {sorted(own_planes) or 'none'})")
            planes.append(own_planes[pname])
    plane_names = [p.name for p in planes]
    plane_roles = [p.role for p in planes]
    pl_body = [-1 if p.body is None else names.index(p.body) for p in planes]
    pl_pt = [np.asarray(p.point, dtype=float) - (origin[names.index(p.body)] if p.body else 0.0) for p in planes]
    pl_n = [[np.cos(p.normal_angle), np.sin(p.normal_angle)] for p in planes]
    pl_ext = [list(p.extent) if p.bounded and p.extent is not None else [-1e300, 1e300] for p in planes]
    pl_bounded = [p.bounded for p in planes]
    pl_foam = [foam_row[p.foam] if p.foam else -1 for p in planes]
    pl_depth = [np.inf for p in planes]  # seat faces and planes: no depth limit
    pr = list(env.pairs)
    pr_plane = [plane_names.index(p) for _, p in pr]
    hr = env.head_restraint
    if hr is not None:
        hb = -1 if hr.body is None else names.index(hr.body)
        for face in HR_FACES:
            plane_names.append(f"{hr.name}.{face}")
            plane_roles.append("head_restraint")
            pl_body.append(hb)
            pl_pt.append(np.array([_FAR, _FAR]))
            pl_n.append([1.0, 0.0])
            pl_ext.append([0.0, 0.0])
            pl_bounded.append(True)
            pl_foam.append(foam_row[hr.foam] if hr.foam else -1)
            pl_depth.append(hr.thickness)  # the pad: nothing deeper behind a face is in it
        for sname in _expand_surfaces(model, hr.surfaces):
            for fi, _face in enumerate(HR_FACES):
                pr.append((sname, hr.name))
                pr_plane.append(len(plane_names) - len(HR_FACES) + fi)
    pr_body = np.array([names.index(surf[s].body) for s, _ in pr], dtype=np.int64)
    pr_a = np.array([np.asarray(surf[s].top) - origin[names.index(surf[s].body)] for s, _ in pr]).reshape(-1, 2)
    pr_b = np.array([np.asarray(surf[s].bottom) - origin[names.index(surf[s].body)] for s, _ in pr]).reshape(-1, 2)
    pr_w = np.array([surf[s].breadth for s, _ in pr], dtype=float)
    pr_law = np.array([law_names.index(surf[s].law) for s, _ in pr], dtype=np.int64)
    law = np.array([[lw.loading_linear, lw.loading_quadratic, lw.unloading_ratio, lw.unloading_offset,
                     lw.hysteresis_slope, lw.damping, lw.friction, lw.friction_velocity,
                     lw.friction_stick_length] for lw in (*model.laws, *env.foams)]).reshape(-1, dyn.N_CL)
    law_ext = _contact_law_tables((*model.laws, *env.foams))
    tab_a = pulse_table(env, pulse_scale)
    tree = dyn.Tree(parent, jpos, cgl, mass, inertia, root_of, int(env.root_fixed))
    uses_plugins = any(plugin_columns(j.law) for j in model.joints)
    joints = dyn.JointsWithPlugins(jcode, jl, joint_plugins()) if uses_plugins else dyn.Joints(jcode, jl)
    plain = dyn.Contacts(
        pr_body, pr_a, pr_b, pr_w, pr_law, np.array(pr_plane, dtype=np.int64),
        np.array(pl_pt, dtype=float).reshape(-1, 2), np.array(pl_n, dtype=float).reshape(-1, 2), law,
        np.array(pl_body, dtype=np.int64), np.array(pl_ext, dtype=float).reshape(-1, 2),
        np.array(pl_bounded, dtype=np.bool_), np.array(pl_foam, dtype=np.int64), np.array(pl_depth, dtype=float))
    contacts: dyn.Contacts | dyn.ContactsWithLaws = plain
    if law_ext is not None:  # a law other than the Fig. 7 law: the dispatching table type
        contacts = dyn.ContactsWithLaws(*plain, *law_ext, contact_plugins())
    return CoreModel(model, env, names, tree, joints, contacts, origin, pr, PULSE_TABLE_DT, tab_a,
                     nocc=nocc, plane_names=plane_names, plane_roles=plane_roles, pulse_onset_s=onset,
                     muscle_p=muscle_rows(model, names, onset), muscle_names=[m.name for m in model.muscles],
                     belt_p=belt_rows(model, env, names, origin), belt_names=[b.name for b in env.belt])


def belt_rows(model: ModelSpec, env: EnvironmentSpec, names: list[str], origin: np.ndarray) -> np.ndarray:
    """The parameter rows (bmh.laws BP_*) of the environment's belt segments: each runs from its
    anchor to the occupant's landmark of the segment's role (checked at load: bmh.model.load)."""
    rows = np.zeros((len(env.belt), dyn.N_BP))
    for k, seg in enumerate(env.belt):
        pt = model.landmark(seg.landmark)
        b = names.index(pt.body)
        rows[k, BP_BODY] = b
        rows[k, BP_PX], rows[k, BP_PH] = np.asarray(pt.at) - origin[b]
        if seg.anchor_body is None:
            rows[k, BP_ABODY] = -1
            rows[k, BP_AX], rows[k, BP_AH] = seg.anchor
        else:
            a = names.index(seg.anchor_body)
            rows[k, BP_ABODY] = a
            rows[k, BP_AX], rows[k, BP_AH] = np.asarray(seg.anchor) - origin[a]
        rows[k, BP_K] = seg.stiffness
        rows[k, BP_C] = seg.damping
        rows[k, BP_SLACK] = seg.slack
        rows[k, BP_RETRACT] = 1.0 if seg.retractor else 0.0
        rows[k, BP_BODY2] = -1
        if seg.landmark2 is not None:
            pt2 = model.landmark(seg.landmark2)
            rows[k, BP_BODY2] = names.index(pt2.body)
            rows[k, BP_P2X], rows[k, BP_P2H] = np.asarray(pt2.at) - origin[names.index(pt2.body)]
        if seg.buckle is None:
            rows[k, BP_BBODY] = -2
        elif seg.buckle_body is None:
            rows[k, BP_BBODY] = -1
            rows[k, BP_BX], rows[k, BP_BH] = seg.buckle
        else:
            a = names.index(seg.buckle_body)
            rows[k, BP_BBODY] = a
            rows[k, BP_BX], rows[k, BP_BH] = np.asarray(seg.buckle) - origin[a]
    return rows


def muscle_rows(model: ModelSpec, names: list[str], onset: float) -> np.ndarray:
    """The parameter rows (bmh.laws MG_*) of the model's muscle groups; the onset time is the
    pulse onset plus the group's delay."""
    rows = np.zeros((len(model.muscles), dyn.N_MG))
    for g, m in enumerate(model.muscles):
        x = dict(m.params)
        rows[g, MG_UP] = names.index(m.upper)
        rows[g, MG_LO] = names.index(m.lower)
        rows[g, MG_REF] = names.index(m.lower) if m.sense == "relative" else -1
        rows[g, MG_TON] = onset + x["onset_delay"]
        rows[g, MG_MF] = x["max_flexion_moment"]
        rows[g, MG_ME] = x["max_extension_moment"]
        rows[g, MG_THSAT] = x["full_activation_angle"]
        rows[g, MG_TACT] = x["activation_time"]
        rows[g, MG_TDEACT] = x["deactivation_time"]
        rows[g, MG_WMAX] = x["max_angular_velocity"]
        rows[g, MG_FECC] = x["eccentric_factor"]
        rows[g, MG_KHILL] = x["force_velocity_curvature"]
    return rows


def _put_recliner_curve(row: np.ndarray, curve: Any) -> None:
    """A measured moment-rotation curve into its joint-law row (bmh.laws.recliner_curve_moment:
    counts in RC_NL, RC_NU, tables padded to N_RECLINER_PTS from JL_TAB0)."""
    n = N_RECLINER_PTS
    for k, (xs, ys) in enumerate((curve.loading, curve.unloading)):
        o = JL_TAB0 + 2 * n * k
        row[o:o + len(xs)] = xs
        row[o + n:o + n + len(ys)] = ys
    row[RC_NL] = len(curve.loading[0])
    row[RC_NU] = len(curve.unloading[0])
    # the initial (elastic) slope in the recliner's stiffness column: not read by the curve
    # law, but by what reads a hinge's stiffness (the MJCF export, bmh.io.mjcf)
    (x0, x1), (y0, y1) = curve.loading[0][:2], curve.loading[1][:2]
    row[RL_K] = (y1 - y0) / (x1 - x0)


def _contact_law_tables(laws: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(codes, own-parameter rows, curve tables) of the contact laws (bmh.laws.CONTACT_LAWS;
    dyn.ContactsWithLaws), or None when every law is the Fig. 7 law (a plain dyn.Contacts).
    A measured foam curve enters as pressure = force / indenter_area at deflection =
    penetration (docs/model.md, "Measured curves")."""
    if all(lw.law == DEFAULT_CONTACT_LAW for lw in laws):
        return None
    code = np.array([CONTACT_LAWS[lw.law].code for lw in laws], dtype=np.int64)
    lx = np.zeros((len(laws), N_CONTACT_X))
    tab: list[float] = []
    for i, lw in enumerate(laws):
        own = dict(lw.params)
        if lw.curve is not None:
            area = own["indenter_area"]
            for col_o, col_n, (xs, ys) in ((CV_OL, CV_NL, lw.curve.loading), (CV_OU, CV_NU, lw.curve.unloading)):
                lx[i, col_o] = len(tab)
                lx[i, col_n] = len(xs)
                tab.extend(xs)
                tab.extend(y / area for y in ys)
            ux, uy = np.asarray(lw.curve.unloading[0]), np.asarray(lw.curve.unloading[1]) / area
            lx[i, CV_SR] = float(np.max(np.diff(uy) / np.diff(ux)))
        else:
            for c, key in enumerate(contact_plugin_columns(lw.law)):
                lx[i, c] = own[key]
    return code, lx, np.array(tab if tab else [0.0], dtype=float)


def fresh_memory(cm: CoreModel) -> dyn.Memory:
    """Law memory of a first touch: pressures on their loading curves, friction anchors
    taken at the current position (no tangential preload), no permanent set."""
    npr = cm.pr_body.size
    return dyn.Memory(np.full((npr, 2), 1e300), np.zeros((npr, 2)), np.full(npr, np.nan),
                      np.full((npr, 2), 1e300), np.zeros((npr, 2)), np.zeros(cm.parent.size))


def generalized_forces(cm: CoreModel, q: np.ndarray, v: np.ndarray, t: float = 0.0, *,
                       a_sled: float = 0.0, mem: dyn.Memory | None = None, mem_p=None, mem_d=None,
                       mem_u=None, commit=False, with_contact=True,
                       mass_matrix: bool = False) -> dict[str, np.ndarray]:
    """Evaluate Q, D and the contact and body forces at one state (Python access): the
    workspace arrays by name (:class:`bmh.core.dynamics.Workspace`). ``commit``: the law
    memory ``mem`` takes this state.

    The evaluation is the first one of the simulation kernel run for zero Euler steps
    (:func:`bmh.core.dynamics.simulate`; the same arithmetic as
    :func:`bmh.core.dynamics.assemble`, which it inlines): the kernel every run needs, so
    the equilibrium and the seat placement compile nothing of their own on a first run (a
    separate assemble kernel was about a sixth of its compilation). That kernel factorises
    the mass matrix in place, so ``M`` is returned only with ``mass_matrix=True`` (or a
    non-zero ``a_sled``), which calls :func:`bmh.core.dynamics.assemble` itself (compiled on
    its first use).
    """
    ws = cm.workspace()
    if mem is None:
        f = fresh_memory(cm)
        mem = f._replace(p=f.p if mem_p is None else mem_p, d=f.d if mem_d is None else mem_d,
                         u=f.u if mem_u is None else mem_u)
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    if mass_matrix or a_sled != 0.0:
        dyn.assemble(t, q, v, a_sled, cm.g, cm.tree, cm.joints, cm.contacts, mem, commit, ws, with_contact,
                     cm.muscles(0), cm.belts(0))
        return ws._asdict()
    # the kernel always commits (at the step start, after the forces are evaluated): without
    # commit it works on a copy of the memory, which leaves the forces the same
    run_mem = mem if commit else _copy_mem(mem)
    out = dyn.make_output(1, q.size, cm.parent.size, cm.pr_body.size)
    dyn.simulate(q, v, dyn.Steps(float(t), 0.0, 0, 1, 0, bool(with_contact)), dyn.Base(1.0, np.zeros(2), float(cm.g)),
                       cm.system(1), run_mem, ws, out)
    forces = ws._asdict()
    del forces["M"]  # its Cholesky factor by now
    return forces


def copy_model(cm: CoreModel) -> CoreModel:
    """A copy of a compiled case whose arrays may be written (every array of the tree,
    joint and contact tables and the reference origins), without its equilibrium (q0,
    memory, seat placement); the large pulse table is shared (read only)."""
    def cp(nt: Any) -> Any:
        return nt._replace(**{k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in nt._asdict().items()})

    return replace(cm, tree=cp(cm.tree), joints=cp(cm.joints), contacts=cp(cm.contacts),
                   origin_ref=cm.origin_ref.copy(), q0=np.zeros(0), mem0=None, seat={})


def equilibrate(cm: CoreModel, x0: np.ndarray | None = None) -> CoreModel:
    """Solve the initial static equilibrium and the joint tone: a new case with q0, the
    memory, the tone and the placed head restraint (``cm`` itself is not changed).

    ``x0``: a root pose (x, h, theta) to try first (e.g. the solution of a nearby case).

    The occupant is first seated into the seat when it is adjusted away from the one its
    posture is set up for (:mod:`bmh.core.seating`; the rules are tried in turn).

    Environment bodies stay at their design position (the seat back at its design angle
    with the occupant in it): their hinge law gets the preload that holds them there
    (the recliner's unloaded angle is set so its moment balances the occupant and the
    back's weight). The head restraint is placed afterwards, from the occupant's head at
    equilibrium (:func:`place_head_restraint`).
    """
    cm = copy_model(cm)
    # seating (bmh.core.seating): a seat adjusted away from the one the posture is set up
    # for changes the posture first (the torso reclines with the back, the thighs follow
    # the cushion); at the set-up adjustment nothing changes
    base = cm
    first: SimulationError | None = None
    found: list[tuple[CoreModel, seating.Seating]] = []
    for rule, relax in seating.RULES:
        cm = copy_model(base)
        st = seating.seating_for(cm, rule)
        st.hips_relaxed = bool(st.active and relax)
        for row, d in st.dq.items():
            cm.jl[row, dyn.JL_QREF] += d
        try:
            # a seated occupant starts from its placement (a warm start x0 is the solution of
            # another posture; seated, the cold and the warm start are the same solve)
            got = _balance(cm, None if st.active else x0, SEATED_MAX_SETTLE if st.active else EQUILIBRIUM_MAX_SETTLE,
                           seating.placement(cm, st), seating.RELAXED if st.hips_relaxed else ())
        except SimulationError as exc:
            first = first or SimulationError(f"{exc} [{seating.describe(cm, st)}]")
            if not st.active:  # the posture as written: there is no other rule to try
                break
            continue
        found.append((got, st))
        if not st.active or all(seat_contacts(got).values()):
            break
    if not found:
        assert first is not None
        raise first
    # the first rule whose balance seats the occupant (pelvis on the pan and the back, back
    # loaded, feet on the floor), else the first balance found
    out, st = next(((c, s_) for c, s_ in found if not s_.active or all(seat_contacts(c).values())), found[0])
    out.seat.update(seating.seat_report(out, st, seat_contacts(out)))
    if out.mem0 is not None and not out.tree.root_fixed:
        # the balance as measured back on the finished case (tone, hinge preloads, head restraint)
        w = generalized_forces(out, out.q0, np.zeros(out.ndof), mem=_copy_mem(out.mem0))
        out.seat["residual_force_n"] = float(np.max(np.abs(w["Q"][:2])))
        out.seat["residual_moment_nm"] = float(np.max(np.abs(w["Q"][2:])))
    return out


def seat_contacts(cm: CoreModel) -> dict[str, bool]:
    """Which seat contacts carry load at the equilibrium of ``cm`` (:func:`bmh.core.seating.contacts_from`)."""
    if cm.mem0 is None or cm.tree.root_fixed:
        return {}
    w = generalized_forces(cm, cm.q0, np.zeros(cm.ndof), mem=_copy_mem(cm.mem0))
    return seating.contacts_from(cm, w["cn"])


def _balance(cm: CoreModel, x0: np.ndarray | None, max_settle: tuple[float, float, float],
             root0: np.ndarray, also_relaxed: tuple[str, ...] = ()) -> CoreModel:
    """(Part of :func:`equilibrate`, on the case it is building.) The balance at the posture of ``cm``.

    Steps: the unknowns (root pose and relaxed joints) and their residual, the solve from
    a few starts (:func:`_solve_balance`), then the tone and the seat hinges' preload at the
    solution (:func:`_hold_the_balance`)."""
    n = cm.ndof
    nocc = cm.nocc
    q = np.zeros(n)
    for i in range(1, nocc):
        q[i + 2] = cm.jl[i, dyn.JL_QREF]
    cm.jl[:, dyn.JL_TONE] = 0.0
    for i in range(nocc, cm.parent.size):
        cm.jl[i, dyn.JL_QREF] = 0.0
    v = np.zeros(n)
    mass = cm.mass[:nocc].sum()
    scale = np.array([mass * cm.g, mass * cm.g, mass * cm.g * 0.3])
    # friction anchors at the placement pose (root at the reference position): settling
    # into equilibrium loads the friction "bristles" like sitting down does
    anchors = fresh_memory(cm).u
    if cm.tree.root_fixed:
        return _equilibrate_fixed_root(cm, q, v)
    q[:3] = root0  # the placement (0 but for a seated occupant: bmh.core.seating.placement)
    generalized_forces(cm, q, v, mem_u=anchors, commit=True)
    # relaxed joints (environment meta.relaxed_joints): no tone; their angle is an unknown
    # of the balance (zero joint moment at zero spring deflection: the joint's reference
    # angle follows the trial angle), so the limbs they carry rest on the seat under gravity
    relaxed = [k + 1 for k, j in enumerate(cm.model.joints) if j.name in (*cm.env.relaxed_joints, *also_relaxed)]
    dofs = np.array([0, 1, 2, *[i + 2 for i in relaxed]], dtype=int)
    scale = np.concatenate([scale, np.full(len(relaxed), mass * cm.g * 0.3)])
    q_posture = q[dofs[3:]].copy()

    def residual(x):
        qq = q.copy()
        qq[dofs] = x
        for m, i in enumerate(relaxed):
            cm.jl[i, dyn.JL_QREF] = x[3 + m]
        return generalized_forces(cm, qq, v, mem_u=anchors.copy())["Q"][dofs] / scale

    # Powell's hybrid method from a few placements (the contact set changes with the pose,
    # so one start can stall at a kink); a least-squares solve as the last resort
    settle = np.array(max_settle)
    lo = np.concatenate([root0 - settle, q_posture - RELAXED_MAX_TURN])
    hi = np.concatenate([root0 + settle, q_posture + RELAXED_MAX_TURN])

    residual(np.concatenate([root0, q_posture]))  # as before the solve: the relaxed joints at the posture
    starts = [np.concatenate([np.asarray(st, dtype=float) + root0, q_posture]) for st in EQUILIBRIUM_STARTS]
    if x0 is not None:  # a root pose (3) or a full solution of a nearby case
        x0 = np.asarray(x0, dtype=float)
        starts.insert(0, x0 if x0.size == dofs.size else np.concatenate([x0[:3], q_posture]))
    x, res, why, far = _solve_balance(residual, starts, np.concatenate([root0, q_posture]), lo, hi)
    if not _balance_solved(res):
        for m, i in enumerate(relaxed):
            cm.jl[i, dyn.JL_QREF] = q_posture[m]
        extra = ""
        if far is not None:
            extra = (f"; the only balance found is {far[0] * 1e3:.0f} mm / {far[1] * 1e3:.0f} mm / "
                     f"{np.degrees(far[2]):.0f} deg (x / up / rotation) away from the reference "
                     f"placement" + "".join(f", {cm.body_names[i]} joint {np.degrees(far[3 + m] - q_posture[m]):.0f} deg"
                                             for m, i in enumerate(relaxed))
                     + f" from the posture, beyond the {settle[0] * 1e3:.0f} mm / {np.degrees(settle[2]):.0f} deg "
                     f"a seated occupant settles (relaxed joints: {np.degrees(RELAXED_MAX_TURN):.0f} deg)")
        raise SimulationError(
            "initial equilibrium on the seat not found "
            f"(residual {np.max(np.abs(res)):.3g} of body weight: {why}{extra}); "
            "check the seat planes and contact surfaces of the environment"
        )
    return _hold_the_balance(cm, q, v, x, dofs, relaxed, q_posture, anchors)


def _balance_solved(res: np.ndarray) -> bool:
    """Judged by the residual (hybr may say "not converged" at 1e-15)."""
    return bool(np.max(np.abs(res)) <= 1e-9)


def _solve_balance(residual: Any, starts: list[np.ndarray], fallback: np.ndarray, lo: np.ndarray,
                   hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, str, np.ndarray | None]:
    """Powell's hybrid method from each start in turn until a balance within [lo, hi] (a seated
    balance: root near the placement, relaxed joints near the posture); a bounded
    least-squares solve from ``fallback`` as the last resort. Returns (x, residual, the
    solver's message, a balance found outside the bounds or None)."""
    from scipy import optimize  # here, not at the top: ~0.15-0.3 s to import, only a seated balance needs it

    far = None
    for start in starts:
        sol = optimize.root(residual, start, method="hybr", options={"xtol": 1e-13})
        x, res = sol.x, residual(sol.x)
        why = " ".join(str(sol.message).split())
        if _balance_solved(res):
            if bool(np.all(x >= lo) and np.all(x <= hi)):
                return x, res, why, far
            far = x.copy()
    sol = optimize.least_squares(residual, fallback, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    x, res = sol.x, residual(sol.x)
    return x, res, " ".join(str(sol.message).split()), far


def _hold_the_balance(cm: CoreModel, q: np.ndarray, v: np.ndarray, x: np.ndarray, dofs: np.ndarray,
                      relaxed: list[int], q_posture: np.ndarray, anchors: np.ndarray) -> CoreModel:
    """At the solved balance ``x``: the initial state, the joints' tone that holds the posture,
    the seat hinges' preload, the head restraint's placement and the seat summary."""
    nocc = cm.nocc
    # the relaxed joints keep their posture as the reference of their law: the tone computed
    # below then cancels the law's moment at the solved angle, so the joint still carries no
    # net moment at rest (relaxed) and the ROM stays measured from the posture
    for m, i in enumerate(relaxed):
        cm.jl[i, dyn.JL_QREF] = q_posture[m]
    q[dofs] = x
    cm.x_eq = x.copy()
    f = fresh_memory(cm)
    mem = f._replace(u=anchors.copy())
    w = generalized_forces(cm, q, v, mem=mem, commit=True)
    if not np.any(w["cn"] > 0):
        raise SimulationError("initial equilibrium: the occupant touches no seat surface")
    # tone: joint torque that holds the posture (Q of the joints with no spring deflection)
    cm.jl[:, dyn.JL_TONE] = 0.0
    cm.jl[1:nocc, dyn.JL_TONE] = -w["Q"][3:nocc + 2]
    # environment hinges: the preload deflection that balances the static load
    for i in range(nocc, cm.parent.size):
        load = w["Q"][i + 2]
        if cm.joints.code[i] == JOINT_RECLINER:
            k, my = cm.jl[i, RL_K], cm.jl[i, RL_MY]
            if abs(load) >= my:
                raise SimulationError(
                    f"seat body {cm.body_names[i]!r}: its static load {load:.4g} N m at rest reaches the "
                    f"recliner's yield moment {my:.4g} N m; expected a back that holds the occupant at rest")
            cm.jl[i, dyn.JL_QREF] = -load / k
        elif cm.joints.code[i] == JOINT_RECLINER_CURVE:
            cm.jl[i, dyn.JL_QREF] = -_recliner_curve_preload(cm, i, load)
    cm.q0 = q
    cm.mem0 = mem
    cm.seat = {}
    if cm.env.head_restraint is not None:
        place_head_restraint(cm)
    _seat_summary(cm)
    return cm


def _recliner_curve_preload(cm: CoreModel, i: int, load: float) -> float:
    """The rotation [rad] of a measured-curve recliner that carries the static load [N m]
    at rest: on its loading branch (mirrored for a forward load)."""
    row = cm.jl[i]
    nl = int(row[RC_NL])
    xs = row[JL_TAB0:JL_TAB0 + nl]
    ys = row[JL_TAB0 + N_RECLINER_PTS:JL_TAB0 + N_RECLINER_PTS + nl]
    if abs(load) >= ys[-1]:
        raise SimulationError(
            f"seat body {cm.body_names[i]!r}: its static load {load:.4g} N m at rest reaches the largest "
            f"moment of its measured recliner curve ({ys[-1]:.4g} N m); expected a back that holds the "
            "occupant at rest within the measured range")
    return float(np.sign(load) * np.interp(abs(load), ys, xs))


def _equilibrate_fixed_root(cm: CoreModel, q: np.ndarray, v: np.ndarray) -> CoreModel:
    """Fixed root: the root stays where the reference posture puts it; only the tone
    that holds the posture under gravity is solved (no seat)."""
    mem = fresh_memory(cm)
    w = generalized_forces(cm, q, v, mem=mem, commit=True)
    cm.jl[:, dyn.JL_TONE] = 0.0
    cm.jl[1:cm.nocc, dyn.JL_TONE] = -w["Q"][3:cm.nocc + 2]
    cm.q0 = q
    cm.mem0 = mem
    cm.seat = {}
    return cm


def _world(cm: CoreModel, q: np.ndarray, body: int, local: np.ndarray) -> np.ndarray:
    """World position [m] of the point ``local`` of ``body`` at q. The body's origin and
    angle come from :func:`bmh.core.dynamics.postprocess` on a one-sample record (the kernel
    the responses compile anyway: no kernel of its own on a first run)."""
    nb = cm.parent.size
    out = dyn.make_output(1, q.size, nb, cm.pr_body.size)
    out.q[0] = q
    pos, ang = np.zeros((1, 1, 2)), np.zeros((1, nb))
    dyn.postprocess(out, cm.tree, cm.workspace(), np.array([body], dtype=np.int64), np.zeros((1, 2)),
                    np.zeros(0, dtype=np.int64), pos, np.zeros((1, 1, 2)), ang, np.zeros((1, 0, 3)))
    c, s = np.cos(ang[0, body]), np.sin(ang[0, body])
    return pos[0, 0] + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])


def place_head_restraint(cm: CoreModel) -> None:
    """(Part of :func:`equilibrate`, on the case it is building.) Put the head-restraint faces where the environment's backset and height say, for the
    occupant's head at equilibrium (cm.q0); checks the placement.

    Backset: horizontal distance from the rearmost point of the head contour to the front
    face, at that point's height. Height: the top of the front face (its upper rounded
    edge ends there) relative to the top of the head (landmark role ``head_top``), + up.
    The rounded edges (radius round_radius) are chamfer faces at +-45 deg to the front.
    """
    hr = cm.env.head_restraint
    if hr is None or cm.mem0 is None:
        raise RuntimeError("place_head_restraint: needs a head restraint and the equilibrium's memory")
    model = cm.model
    contours = [c for c in model.contours if c.name in hr.surfaces]
    if not contours:
        raise ModelDefinitionError(
            f"head_restraint.surfaces: {list(hr.surfaces)}, expected a contact contour of the head "
            "(the backset is measured from the back of the head contour)")
    ct = contours[0]
    hb = cm.body_names.index(ct.body)
    centre = _world(cm, cm.q0, hb, np.asarray(ct.centre) - cm.origin_ref[hb])
    r = ct.radius
    rear = centre - np.array([r, 0.0])
    try:
        top_pt = model.landmark("head_top")
    except KeyError:
        raise ModelDefinitionError("points: no point with the landmark role 'head_top', expected one "
                                   "(the head-restraint height is measured from the top of the head)") from None
    tb = cm.body_names.index(top_pt.body)
    head_top = _world(cm, cm.q0, tb, np.asarray(top_pt.at) - cm.origin_ref[tb])
    al = hr.normal_angle
    n = np.array([np.cos(al), np.sin(al)])
    t = np.array([-n[1], n[0]])
    if t[1] <= 0.1:
        raise ModelDefinitionError(f"head_restraint.normal_angle: {np.degrees(al):.4g} deg, expected a front "
                                   "face facing forward (-60..60 deg)")
    f0 = np.array([rear[0] - hr.backset, rear[1]])  # on the front face, at the height of the rear point
    h_top = head_top[1] + hr.height
    s_top = (h_top - f0[1]) / t[1]
    rr = hr.round_radius
    faces = {  # (point on the face, normal, extent along its tangent from the point)
        "front": (f0, n, (s_top - hr.pad_height + rr, s_top - rr)),
    }
    for face, sign in (("top_edge", 1.0), ("bottom_edge", -1.0)):
        s_end = s_top - rr if sign > 0 else s_top - hr.pad_height + rr
        p1 = f0 + s_end * t  # end of the flat front face
        p2 = f0 + (s_end + sign * rr) * t - rr * n  # on the top / bottom face, rr behind the front
        d = p2 - p1
        nn = sign * np.array([d[1], -d[0]]) / np.hypot(*d)  # outward: away from the pad
        if nn @ n < 0:
            nn = -nn
        tt = np.array([-nn[1], nn[0]])
        e1, e2 = 0.0, float((p2 - p1) @ tt)
        faces[face] = (p1, nn, (min(e1, e2), max(e1, e2)))
    # reach: the top may be at most max_reach above the top of the seat-back frame
    body = None if hr.body is None else cm.body_names.index(hr.body)
    bs = None if hr.body is None else next(b for b in cm.env.bodies if b.name == hr.body)
    while bs is not None and bs.top is None and bs.parent is not None:  # the frame it is mounted on
        bs = next(b for b in cm.env.bodies if b.name == bs.parent)
    if bs is not None:
        if bs.top is not None and h_top - bs.top[1] > hr.max_reach + 1e-12:
            raise ModelDefinitionError(
                f"head_restraint.height: {hr.height * 1e3:.4g} mm puts the head-restraint top "
                f"{(h_top - bs.top[1]) * 1e3:.0f} mm above the top of {bs.name!r}, beyond its reach "
                f"of {hr.max_reach * 1e3:.4g} mm (head_restraint.max_reach)")
    front_top = f0 + (s_top - rr) * t
    if hr.active is not None:  # the pad's own body: its pivot from the stated travel
        assert body is not None
        _place_active_pivot(cm, body, front_top, f0 + (s_top - 0.5 * hr.pad_height) * t - 0.5 * hr.thickness * n)
    origin = np.zeros(2) if body is None else cm.origin_ref[body]  # design position: angle 0
    base = len(cm.plane_names) - len(HR_FACES)
    for i, face in enumerate(HR_FACES):
        pt, nn, ext = faces[face]
        cm.contacts.pl_pt[base + i] = pt - origin
        cm.contacts.pl_n[base + i] = nn
        cm.contacts.pl_ext[base + i] = ext
    # inside the head? -- any chord edge of the head contour behind a face, within its extent
    w = generalized_forces(cm, cm.q0, np.zeros(cm.ndof), mem=_copy_mem(cm.mem0))
    hrmask = cm.pairs_with_role("head_restraint")
    if np.any(w["cn"][hrmask] > 0):
        raise ModelDefinitionError(
            f"head_restraint.backset: {hr.backset * 1e3:.4g} mm (height {hr.height * 1e3:.4g} mm, face angle "
            f"{np.degrees(al):.4g} deg) puts the head restraint inside the head at the initial posture; "
            "expected a placement clear of the head contour")
    cm.seat.update({
        "backset_mm": float(hr.backset * 1e3),
        "height_mm": float((h_top - head_top[1]) * 1e3),
        "head_restraint_top_xz_mm": [float(front_top[0] * 1e3), float(-h_top * 1e3)],
        "head_back_xz_mm": [float(rear[0] * 1e3), float(-rear[1] * 1e3)],
        "head_top_xz_mm": [float(head_top[0] * 1e3), float(-head_top[1] * 1e3)],
        "definition": "backset: horizontal distance from the rearmost point of the head contour to the "
                      "head-restraint front face at t = 0; height: top of the head restraint above the "
                      "top of the head (+ up); back angle: seat-back face from vertical (+ reclined)",
    })
    # realised backset measured back on the placed face (independent of the construction)
    d = (cm.contacts.pl_pt[base] + origin - rear) @ n
    cm.seat["backset_mm"] = float(-d / n[0] * 1e3)
    if hr.active is not None and body is not None:
        _active_preloads(cm, body)


#: natural frequency [Hz] of the servo that holds an active head restraint on its prescribed
#: angle (critically damped): estimate -- fast against the 15-30 ms deployment assumed for the built-in seat (its lag,
#: 2 / omega ~ 1 ms on a ramp, vanishes at the end of the smooth ramp, whose rate is 0 there),
#: slow against the step (omega dt = 0.19 at the built-in seats' 0.1 ms); its stiffness is also
#: the lock's (a 600 N head load 0.25 m from the pivot turns it ~0.5 mrad: k = 2.8e5 N m/rad for
#: generic_seat_active_hr)
AHR_SERVO_HZ = 300.0
#: largest omega dt of that servo a run accepts: estimate -- the explicit spring of the
#: semi-implicit Euler step is stable to omega dt < 2; a quarter of that keeps the tracking
#: error of the step itself small (0.27 ms steps at most)
AHR_MAX_OMEGA_DT = 0.5


def _place_active_pivot(cm: CoreModel, b: int, top: np.ndarray, pad_centre: np.ndarray) -> None:
    """(Part of :func:`place_head_restraint`.) The pivot of an active head restraint (body
    ``b``): the point about which turning the pad by -forward_tilt moves the top of its front
    face ``top`` [m] by (travel_forward, travel_up); the body's hinge moves there, its CG to
    the pad centre, and the servo gets its stiffness and damping (:data:`AHR_SERVO_HZ`)."""
    ah = cm.env.head_restraint.active  # type: ignore[union-attr]
    assert ah is not None
    phi = cm.jl[b, AH_PHI]
    c, s_ = np.cos(phi), np.sin(phi)
    r = np.linalg.solve(np.array([[c - 1.0, -s_], [s_, c - 1.0]]), np.array([ah.travel_forward, ah.travel_up]))
    pivot = top - r  # r: from the pivot to the top of the front face
    p = cm.parent[b]
    cm.tree.jpos[b] = pivot - cm.origin_ref[p]  # the parent at its design angle 0
    cm.origin_ref[b] = pivot
    cm.tree.cgl[b] = pad_centre - pivot
    i_pivot = cm.inertia[b] + cm.mass[b] * float((pad_centre - pivot) @ (pad_centre - pivot))
    om = 2.0 * np.pi * AHR_SERVO_HZ
    cm.jl[b, dyn.JL_K] = i_pivot * om * om
    cm.jl[b, dyn.JL_CA] = cm.jl[b, dyn.JL_CB] = cm.jl[b, dyn.JL_CC] = 2.0 * i_pivot * om
    cm.jl[b, dyn.JL_T1:dyn.JL_T4 + 1] = 0.0
    cm.seat["active_head_restraint"] = {
        "mode": ah.mode,
        "pivot_xz_mm": [float(pivot[0] * 1e3), float(-pivot[1] * 1e3)],
        "radius_mm": float(np.hypot(*r) * 1e3),
        "travel_forward_mm": float(ah.travel_forward * 1e3),
        "travel_up_mm": float(ah.travel_up * 1e3),
        "forward_tilt_deg": float(np.degrees(ah.forward_tilt)),
        "deployment_time_ms": float(ah.deployment_time * 1e3),
        "trigger_load_n": None if ah.trigger_load is None else float(ah.trigger_load),
        "trigger_time_set_ms": None if ah.trigger_time is None else float(ah.trigger_time * 1e3),
    }


def _active_preloads(cm: CoreModel, b: int) -> None:
    """(Part of :func:`place_head_restraint`.) With the active head restraint's body in place:
    the seat hinges' preloads again (the pad's weight now acts at its centre, not at the
    placeholder), the servo's preload (it holds the pad at its design angle at rest), and the
    trigger checked against the static load on the seat back (a reactive unit must not fire at
    rest); the memory starts untriggered."""
    assert cm.mem0 is not None
    for i in range(cm.nocc, cm.parent.size):
        if cm.joints.code[i] in (JOINT_RECLINER, JOINT_RECLINER_CURVE, JOINT_AHR):
            cm.jl[i, dyn.JL_QREF] = 0.0
    mem = _copy_mem(cm.mem0)
    w = generalized_forces(cm, cm.q0, np.zeros(cm.ndof), mem=mem)
    for i in range(cm.nocc, cm.parent.size):
        load = w["Q"][i + 2]
        if cm.joints.code[i] == JOINT_RECLINER:
            cm.jl[i, dyn.JL_QREF] = -load / cm.jl[i, RL_K]
        elif cm.joints.code[i] == JOINT_RECLINER_CURVE:
            cm.jl[i, dyn.JL_QREF] = -_recliner_curve_preload(cm, i, load)
        elif cm.joints.code[i] == JOINT_AHR:
            cm.jl[i, dyn.JL_QREF] = -load / cm.jl[i, dyn.JL_K]
    cm.mem0.jm[b] = 0.0
    trig = int(cm.jl[b, AH_BODY])
    on_back = np.array([cm.contacts.pl_body[pl] == trig for pl in cm.contacts.plane], dtype=bool)
    static = float(np.sum(w["cn"][on_back]))
    cm.seat["active_head_restraint"]["static_back_load_n"] = static
    if static >= cm.jl[b, AH_LOAD]:
        ah = cm.env.head_restraint.active  # type: ignore[union-attr]
        assert ah is not None
        raise ModelDefinitionError(
            f"head_restraint.active.trigger_load: {ah.trigger_load:.4g} N, at most the occupant's static normal "
            f"force on the seat back at rest ({static:.4g} N); expected a trigger load above it (the "
            "restraint would fire before the impact)")


def _with_the_cushion(env: EnvironmentSpec, plane: Any) -> Any:
    """A face of role ``cushion_front`` (the front of the cushion the calves meet) is part of the
    cushion: at a cushion angle other than the one the seat file is set up at
    (``[seating].cushion_angle``) it turns with the cushion face, about that face's point, by the
    difference. Any other plane is returned as it is."""
    if plane.role != "cushion_front" or env.seating is None or env.seating.cushion_angle is None:
        return plane
    pan = next((p for p in env.planes if p.role == "seat_pan"), None)
    if pan is None:
        return plane
    d = (pan.normal_angle - 0.5 * np.pi) - env.seating.cushion_angle
    if d == 0.0:
        return plane
    c, s_ = np.cos(d), np.sin(d)
    rx, rh = plane.point[0] - pan.point[0], plane.point[1] - pan.point[1]
    point = (pan.point[0] + c * rx - s_ * rh, pan.point[1] + s_ * rx + c * rh)
    return replace(plane, point=point, normal_angle=plane.normal_angle + d)


def _copy_mem(m: dyn.Memory) -> dyn.Memory:
    return dyn.Memory(*(a.copy() for a in m))


def _seat_summary(cm: CoreModel) -> None:
    """seat.back_angle_deg (seat-back face from vertical, + reclined) and the H-point."""
    for i, pl in enumerate(cm.env.planes):
        if pl.role == "seat_back":
            cm.seat["back_angle_deg"] = float(np.degrees(pl.normal_angle))
            break
    hip = next((j for j in cm.model.joints if j.name == "hip"), None)  # H-point = hip joint centre
    if hip is not None:
        c = _world(cm, cm.q0, cm.body_names.index(hip.child), np.zeros(2))
        cm.seat["h_point_xz_mm"] = [float(c[0] * 1e3), float(-c[1] * 1e3)]


@dataclass
class RawResult:
    """Recorded samples of one run (internal axes, SI)."""

    cm: CoreModel
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    F: np.ndarray
    T: np.ndarray
    cn: np.ndarray
    cf: np.ndarray
    cx: np.ndarray
    a_sled: np.ndarray
    cv: np.ndarray | None = None  # [ns, npairs, 2] contact force on the occupant (world)
    #: the active head restraint's deployment (:func:`active_deployment`), None without one
    ahr: dict | None = None
    #: [ns, ngroups, 3] the muscle groups' flexor and extensor activations and net moment
    #: [N m] (CoreModel.muscle_names), None without muscles
    muscles: np.ndarray | None = None
    #: [ns, nsegments, 2] the belt segments' tension [N] and length [m] (CoreModel.belt_names),
    #: None without a belt
    belts: np.ndarray | None = None


INTEGRATOR_CODES = {"euler": 0, "rk4": 1}


def run(cm: CoreModel, *, duration: float | None = None, dt: float | None = None,
        output_interval: float | None = None, integrator: str | None = None,
        q0: np.ndarray | None = None, v0: np.ndarray | None = None,
        with_contact: bool = True) -> RawResult:
    """Integrate one case from its equilibrium (or the given state)."""
    env = cm.env
    duration = env.duration if duration is None else duration
    dt = env.dt if dt is None else dt
    output_interval = env.output_interval if output_interval is None else output_interval
    integrator = env.integrator if integrator is None else integrator
    from bmh.model.load import check_sim_settings

    check_sim_settings(duration, dt, output_interval, integrator)
    if env.head_restraint is not None and env.head_restraint.active is not None:
        dt_max = AHR_MAX_OMEGA_DT / (2.0 * np.pi * AHR_SERVO_HZ)
        if dt > dt_max * (1.0 + 1e-12):
            raise SimulationError(
                f"simulation.dt: {dt * 1e3:.4g} ms with an active head restraint, expected at most "
                f"{dt_max * 1e3:.3g} ms (its {AHR_SERVO_HZ:g} Hz servo needs omega dt <= {AHR_MAX_OMEGA_DT:g})")
    nsteps = int(round(duration / dt))
    out_every = int(round(output_interval / dt))
    nout = nsteps // out_every + 1
    n = cm.ndof
    nb = cm.parent.size
    npr = cm.pr_body.size
    q0 = cm.q0 if q0 is None else q0
    v0 = np.zeros(n) if v0 is None else v0
    out = dyn.make_output(nout, n, nb, npr)
    mem = _copy_mem(cm.mem0) if cm.mem0 is not None else fresh_memory(cm)
    system = cm.system(nout)
    code, step = dyn.simulate(
        np.asarray(q0, dtype=float), np.asarray(v0, dtype=float),
        dyn.Steps(0.0, float(dt), nsteps, out_every, INTEGRATOR_CODES[integrator], bool(with_contact)),
        dyn.Base(float(cm.tab_dt), cm.tab_a, float(cm.g)), system,
        mem, cm.workspace(), out,
    )
    if code != dyn.ERR_OK:
        what = "a non-finite state" if code == dyn.ERR_NONFINITE else "a runaway state"
        raise SimulationError(
            f"numerical failure: {what} at t = {step * dt * 1e3:.4g} ms (dt = {dt * 1e3:.4g} ms, "
            f"integrator {integrator}); try a smaller --dt or check the parameters"
        )
    a_sled = dyn.pulse_accel_many(out.t, cm.tab_dt, cm.tab_a)
    ahr = active_deployment(cm, out.t, out.q, mem.jm) if cm.env.head_restraint is not None and cm.env.head_restraint.active is not None else None
    return RawResult(cm, out.t, out.q, out.v, out.a, out.F, out.T, out.cn, out.cf, out.cx, a_sled, out.cv, ahr,
                     system.muscles.rec if cm.muscle_p.shape[0] else None,
                     system.belts.rec if cm.belt_p.shape[0] else None)


#: fraction of the stated travel at which the deployment counts as complete (summary
#: ``full_travel_time_ms``): the servo reaches the end of the smooth ramp within a fraction
#: of a per cent (its rate is 0 there)
AHR_FULL_FRACTION = 0.99


def active_deployment(cm: CoreModel, t: np.ndarray, q: np.ndarray, jm: np.ndarray) -> dict:
    """summary ``seat.active_head_restraint`` of a run: the trigger time (the law's memory at the
    end; null: never triggered), the first sample at which the pad's travel (the top of its
    front face relative to the seat back) reaches AHR_FULL_FRACTION of the stated travel, and
    the travel forward / up at the end and the largest [mm], measured from the recorded
    hinge angle about the placed pivot."""
    hr = cm.env.head_restraint
    assert hr is not None and hr.active is not None
    b = cm.body_names.index(hr.active.body)
    # the top of the pad's front face at t = 0 in the pad's frame (from the pivot)
    base = len(cm.plane_names) - len(HR_FACES)
    n = cm.contacts.pl_n[base]
    tt = np.array([-n[1], n[0]])
    r = cm.contacts.pl_pt[base] + cm.contacts.pl_ext[base, 1] * tt
    ang = q[:, b + 2] - cm.q0[b + 2]
    c, s_ = np.cos(ang), np.sin(ang)
    dx = (c - 1.0) * r[0] - s_ * r[1]
    dh = s_ * r[0] + (c - 1.0) * r[1]
    want = np.hypot(hr.active.travel_forward, hr.active.travel_up)
    done = np.flatnonzero(np.hypot(dx, dh) >= AHR_FULL_FRACTION * want)
    trig = float(jm[b]) if jm[b] > 0.0 else None
    return {
        "triggered": trig is not None,
        "trigger_time_ms": None if trig is None else trig * 1e3,
        "full_travel_time_ms": float(t[done[0]] * 1e3) if done.size else None,
        "deployment_duration_ms": float(t[done[0]] * 1e3 - trig * 1e3) if done.size and trig is not None else None,
        "travel_forward_end_mm": float(dx[-1] * 1e3),
        "travel_up_end_mm": float(dh[-1] * 1e3),
        "travel_max_mm": float(np.max(np.hypot(dx, dh)) * 1e3),
        "definition": "trigger: first accepted step at which the occupant's normal force on the seat back "
                      "reaches trigger_load (reactive) or trigger_time (pyrotechnic); travel: displacement of "
                      f"the top of the pad's front face relative to the seat back; full travel: first sample at "
                      f"{AHR_FULL_FRACTION:g} of the stated travel; the pad then stays locked",
    }
