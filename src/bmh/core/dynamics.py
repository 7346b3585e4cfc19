"""Planar recursive multibody dynamics of a tree of hinges on a 3-DOF floating root.

Everything here is compiled with Numba and works on plain arrays built by
:mod:`bmh.core.assemble`, grouped in a few named bundles (Numba accepts NamedTuples of
arrays as arguments): :class:`Tree` (topology and inertia), :class:`Joints` (joint-law
codes and parameter rows), :class:`Contacts` (surface/plane pairs and their laws),
:class:`Memory` (contact hysteresis and friction anchors, committed once per accepted
step), :class:`Workspace` (scratch arrays) and :class:`Output` (recorded samples).
Coordinates are internal ``(x, h)`` = (forward, up), angles counter-clockwise in that
plane = positive SAE rotation about y (docs/conventions.md).

Generalised coordinates ``q = [x_root, h_root, theta_root, q_1 .. q_{nb-1}]``: the root
body's frame origin and angle, then one relative angle per hinge (child minus parent). Body
``b >= 1`` hangs on hinge ``b`` (DOF ``b + 2``) and has a larger index than its parent.
All body frames have angle 0 in the reference posture, so body-fixed coordinates are the
reference coordinates minus the body's origin (its parent hinge centre).

Equations of motion ``M(q) qdd = Q(q, qd, t)``:
- kinematics forward (:func:`kinematics`: positions, velocities, the velocity-product
  accelerations ``beta = -sum omega_k^2 d_k`` of each body origin and CG, and -- for the
  post-processing -- the full accelerations);
- external forces per body (field ``-m a_sled`` + gravity, contacts), joint torques
  (the force laws are in :mod:`bmh.laws`);
- one backward pass accumulating subtree force/moment (generalised forces) and the
  composite mass, first moment and second moment (mass matrix, CRBA form:
  ``M_jk = J_j + (P_j - m_j o_j).(o_j - o_k)`` for ``k`` an ancestor of ``j``);
- a dense Cholesky solve (n = 19: a hand-written loop avoids LAPACK call overhead).

Joint damping is returned separately as a diagonal ``D`` so that the integrator can treat
it implicitly (semi-implicit Euler with implicit damping: ``(M + dt D) a = Q - D v``).
Two step functions: :func:`euler_step` and :func:`rk4_step`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from bmh.laws import (
    AH_BODY,
    AH_LOAD,
    AH_PHI,
    AH_TDEP,
    AH_TFIRE,
    BP_ABODY,
    BP_AX,
    BP_BBODY,
    BP_BODY,
    BP_BODY2,
    BP_BX,
    BP_C,
    BP_K,
    BP_P2X,
    BP_PX,
    BP_RETRACT,
    BP_SLACK,
    BS_L,
    BS_LF,
    BS_T,
    CL_C,
    CL_DS,
    CL_KH,
    CL_KL,
    CL_KQ,
    CL_MU,
    CL_UO,
    CL_UR,
    CL_V0,
    JL_CA,
    JL_CB,
    JL_CC,
    JL_HI,
    JL_K,
    JL_KEND,
    JL_KHARD,
    JL_LO,
    JL_QREF,
    JL_T1,
    JL_T2,
    JL_T3,
    JL_T4,
    JL_TONE,
    JL_X0,
    JOINT_AHR,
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
    MS_AE,
    MS_AF,
    MS_CAE,
    MS_CAF,
    MS_CM,
    MS_T,
    MS_TH0,
    N_BP,
    N_BS,
    N_BUILTIN_JOINT,
    N_CL,
    N_JL,
    N_JOINT_X,
    N_MG,
    N_MS,
    ContactPlugins,
    JointPlugins,
    ahr_target,
    belt_free_length,
    belt_tension,
    contact_pressure_damped,
    contact_pressure_static,
    damping_coefficient,
    edge_pair_force,
    friction_anchor,
    friction_force,
    joint_energy,
    joint_memory,
    joint_static_torque,
    joint_torque,
    law_pressure_and_slope,
    muscle_activation,
    muscle_excitation,
    muscle_moment,
    plugin_call,
    series_pressure,
    series_pressure_general,
)

# Numba caches this module's compiled functions by this file's stamp only: the built-in joint
# laws' dispatch (bmh.laws.joint_torque, N_BUILTIN_JOINT) is compiled into them, so a change of
# the built-in joint laws must also change this file (the codes 0-4 since the progressive_limit
# law, code 4), or an old cache keeps the old dispatch.

__all__ = [
    "CL_C", "CL_DS", "CL_KH", "CL_KL", "CL_KQ", "CL_MU", "CL_UO", "CL_UR", "CL_V0",
    "JL_CA", "JL_CB", "JL_CC", "JL_HI", "JL_K", "JL_KEND", "JL_KHARD", "JL_LO", "JL_QREF",
    "JL_T1", "JL_T2", "JL_T3", "JL_T4", "JL_TONE", "NO_BELTS", "NO_MUSCLES", "N_BP", "N_CL", "N_JL", "N_MG",
    "Base", "Belts", "Contacts", "ContactsWithLaws", "Joints", "JointsWithPlugins", "Memory", "Muscles", "NoBelts", "NoMuscles", "Output",
    "Steps", "System", "Tree", "Workspace",
    "assemble", "damping_coefficient", "joint_static_torque", "kinematics", "make_belts", "make_muscles",
    "mechanical_energy", "postprocess", "pulse_accel", "pulse_accel_many", "simulate",
]

ERR_OK = 0
ERR_NONFINITE = 1
ERR_RUNAWAY = 2


class Tree(NamedTuple):
    """Topology and inertia of the forest: the occupant tree on its floating root (body 0)
    and environment bodies hinged to the sled (parent -1, hinge at jpos in the sled
    frame) or to another environment body. parent index, hinge position in the parent
    frame jpos [m], CG in the body frame cgl [m], mass [kg], inertia about the CG
    [kg m^2], root_of: 0 for occupant bodies, else the index of the body's environment
    root."""

    parent: np.ndarray
    jpos: np.ndarray
    cgl: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    root_of: np.ndarray
    #: 1: the root body is welded to the moving base (the sled): its 3 DOFs are locked
    #: (identity rows/columns in M, zero Q), so the base acceleration (the pulse, applied
    #: as the field -m a_sled) drives the rest of the tree through the root (fixed-root
    #: cases such as the Stemper 2004 head-neck on a prescribed T1)
    root_fixed: int = 0


class Joints(NamedTuple):
    """Joint laws: registry code per body (bmh.laws.JOINT_LAWS) and parameter rows
    p[nb, N_JL] (columns bmh.laws.JL_*; row 0, the root, is unused)."""

    code: np.ndarray
    p: np.ndarray


class JointsWithPlugins(NamedTuple):
    """:class:`Joints` of a case that uses registered (plug-in) laws, with their functions
    (``plug``: bmh.laws.joint_plugins)."""

    code: np.ndarray
    p: np.ndarray
    plug: JointPlugins


class Contacts(NamedTuple):
    """Contact pairs (occupant surface segment on a body vs. an environment plane) and the
    laws.

    body[k], a[k], b[k]: body and edge points A, B in the body frame [m]; w[k] breadth
    [m]; law[k]: row of ``claw`` (the occupant's law); plane[k]: the plane. A plane lies
    on pl_body (-1 = the sled) with point pl_pt [m] and unit normal pl_n in that body's
    frame; pl_ext = tangential extent [lo, hi] [m] from the point along t = n rotated
    +90 deg, where pl_bounded (else the plane is unbounded); pl_foam = row of ``claw`` of
    the plane's foam law, -1 for a rigid plane; pl_depth = the deepest penetration [m] at
    which a bounded face takes up a new contact (inf: no limit): a face of a solid part (the
    head restraint's front and rounded edges) bounds that part only, so a point first seen
    deeper behind it than the part is thick lies beyond the part -- e.g. a head above the
    pad, inside the band of a rounded edge's extent but 0.25 m behind it -- and is not in
    contact with that face; a contact already carrying pressure keeps it however deep.
    """

    body: np.ndarray
    a: np.ndarray
    b: np.ndarray
    w: np.ndarray
    law: np.ndarray
    plane: np.ndarray
    pl_pt: np.ndarray
    pl_n: np.ndarray
    claw: np.ndarray
    pl_body: np.ndarray
    pl_ext: np.ndarray
    pl_bounded: np.ndarray
    pl_foam: np.ndarray
    pl_depth: np.ndarray


class ContactsWithLaws(NamedTuple):
    """:class:`Contacts` of a case with a contact law other than the Fig. 7 law (a measured
    curve or a registered law): the same fields, plus per law row its registry code
    ``lcode`` (bmh.laws.CONTACT_LAWS), its own parameters ``lx`` [nlaw, N_CONTACT_X] (a
    registered law's, SI, schema order; the curve law's table offsets CV_*), the curve
    tables ``ltab`` (SI: deflections [m], then pressures [Pa]) and the plug-in functions
    ``plug`` (bmh.laws.contact_plugins). A case with the Fig. 7 law only is a plain
    :class:`Contacts` and compiles no law dispatch (see :func:`_law_pressure`)."""

    body: np.ndarray
    a: np.ndarray
    b: np.ndarray
    w: np.ndarray
    law: np.ndarray
    plane: np.ndarray
    pl_pt: np.ndarray
    pl_n: np.ndarray
    claw: np.ndarray
    pl_body: np.ndarray
    pl_ext: np.ndarray
    pl_bounded: np.ndarray
    pl_foam: np.ndarray
    pl_depth: np.ndarray
    lcode: np.ndarray
    lx: np.ndarray
    ltab: np.ndarray
    plug: ContactPlugins


class Memory(NamedTuple):
    """Law memory of the last accepted step. Contacts per pair: occupant-side pressure
    p[k, edge] [Pa] and deflection d[k, edge] [m], foam-side pf, df (unused for rigid
    planes), friction anchor u[k] [m] (NaN = take the current position); joints: jm[b]
    (the recliner's permanent set [rad])."""

    p: np.ndarray
    d: np.ndarray
    u: np.ndarray
    pf: np.ndarray
    df: np.ndarray
    jm: np.ndarray


class Workspace(NamedTuple):
    """Scratch arrays of one evaluation (see :func:`make_workspace`)."""

    o: np.ndarray
    th: np.ndarray
    cth: np.ndarray
    sth: np.ndarray
    om: np.ndarray
    vo: np.ndarray
    beta: np.ndarray
    c: np.ndarray
    vc: np.ndarray
    betac: np.ndarray
    al: np.ndarray
    ao: np.ndarray
    ac: np.ndarray
    F: np.ndarray
    T: np.ndarray
    fs: np.ndarray
    ms: np.ndarray
    cm: np.ndarray
    cp: np.ndarray
    ck: np.ndarray
    M: np.ndarray
    Q: np.ndarray
    D: np.ndarray
    acc: np.ndarray
    rhs: np.ndarray
    cn: np.ndarray
    cf: np.ndarray
    cx: np.ndarray
    cv: np.ndarray
    kq: np.ndarray
    kv: np.ndarray
    qs: np.ndarray
    vs: np.ndarray


class Output(NamedTuple):
    """Recorded samples: q, v, a [ns, n]; F [ns, nb, 2], T [ns, nb] (external force at
    the CG and moment); cn, cf [ns, npairs] (normal, friction force), cx [ns, npairs, 2]
    (application point), cv [ns, npairs, 2] (contact force on the occupant, world); t [ns]."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    F: np.ndarray
    T: np.ndarray
    cn: np.ndarray
    cf: np.ndarray
    cx: np.ndarray
    cv: np.ndarray
    t: np.ndarray


class Base(NamedTuple):
    """The moving base: the sled acceleration as a uniform table (``tab_a`` [m/s^2] every
    ``tab_dt`` [s] from t = 0, :func:`pulse_accel`) and gravity ``g`` [m/s^2]."""

    tab_dt: float
    tab_a: np.ndarray
    g: float


class Muscles(NamedTuple):
    """Active muscle groups (bmh.laws "active muscles"): parameter rows p[ng, N_MG] (columns
    bmh.laws.MG_*: upper and lower body, sensing reference (-1: space), onset time [s], maximal
    flexion and extension moments [N m], full-activation angle [rad], activation and
    deactivation time constants [s], maximal angular velocity [rad/s], eccentric factor,
    force-velocity curvature), the state st[ng, N_MS] of one run (columns MS_*; fresh for every
    run, :func:`make_muscles`) and the recorded samples rec[nrec, ng, 3] (flexor and extensor
    activation, net moment [N m]). A case without muscles has ng = 0 (:data:`NO_MUSCLES`)."""

    p: np.ndarray
    st: np.ndarray
    rec: np.ndarray


def make_muscles(p: np.ndarray, nrec: int) -> Muscles:
    """The muscle groups of rows ``p`` with a fresh state (no activation; the time and the
    initial angle are taken at the first accepted step) and room for nrec samples."""
    ng = p.shape[0]
    st = np.zeros((ng, N_MS))
    st[:, MS_T] = np.nan
    st[:, MS_TH0] = np.nan
    return Muscles(np.ascontiguousarray(p, dtype=float).reshape(ng, N_MG), st, np.zeros((nrec, ng, 3)))


class NoMuscles(NamedTuple):
    """The muscles of a case that has none (:data:`NO_MUSCLES`): the fields of :class:`Muscles`,
    empty. A type of its own, so that a case without muscles compiles no muscle code at all
    (see :func:`_muscles_into`)."""

    p: np.ndarray
    st: np.ndarray
    rec: np.ndarray


#: the muscles of a case that has none
NO_MUSCLES = NoMuscles(*make_muscles(np.zeros((0, N_MG)), 0))


class Belts(NamedTuple):
    """Seat-belt segments (bmh.laws "seat belt"): parameter rows p[ns, N_BP] (columns
    bmh.laws.BP_*: occupant body and its point in the body frame [m], anchor body (-1: the
    sled) and the anchor in its frame [m], stiffness [N/m], damping [N s/m], slack [m],
    retractor 0/1, the second anchor's body (-1 the sled, -2 none) and point, a second occupant
    point's body (-1 none) and point), the state st[ns, N_BS] of one run (columns BS_*; fresh for every run,
    :func:`make_belts`) and the recorded samples rec[nrec, ns, 2] (tension [N], length [m]).
    A case without a belt has none (:data:`NO_BELTS`)."""

    p: np.ndarray
    st: np.ndarray
    rec: np.ndarray


def make_belts(p: np.ndarray, nrec: int) -> Belts:
    """The belt segments of rows ``p`` with a fresh state (the free length is taken at the first
    accepted step: the initial length plus the slack) and room for nrec samples."""
    n = p.shape[0]
    st = np.zeros((n, N_BS))
    st[:, BS_LF] = np.nan
    return Belts(np.ascontiguousarray(p, dtype=float).reshape(n, N_BP), st, np.zeros((nrec, n, 2)))


class NoBelts(NamedTuple):
    """The belt of a case that has none (:data:`NO_BELTS`): the fields of :class:`Belts`, empty;
    a type of its own, so that an unbelted case compiles no belt code (see :func:`_belts_into`)."""

    p: np.ndarray
    st: np.ndarray
    rec: np.ndarray


#: the belt of a case that has none
NO_BELTS = NoBelts(*make_belts(np.zeros((0, N_BP)), 0))


class System(NamedTuple):
    """The compiled case: tree, joint laws, contact pairs and laws, muscle groups, belt."""

    tree: Tree
    joints: Joints | JointsWithPlugins
    contacts: Contacts | ContactsWithLaws
    muscles: Muscles | NoMuscles = NO_MUSCLES
    belts: Belts | NoBelts = NO_BELTS


class Steps(NamedTuple):
    """What to integrate: from t0 [s], nsteps steps of dt [s], a sample every out_every
    steps; integrator 0 = semi-implicit Euler, 1 = RK4; contacts on or off."""

    t0: float
    dt: float
    nsteps: int
    out_every: int
    integrator: int
    with_contact: bool


def make_workspace(nb: int, npairs: int) -> Workspace:
    """Fresh scratch arrays for nb bodies and npairs contact pairs."""
    n = nb + 2
    z2 = lambda: np.zeros((nb, 2))
    z1 = lambda: np.zeros(nb)
    return Workspace(
        o=z2(), th=z1(), cth=z1(), sth=z1(), om=z1(), vo=z2(), beta=z2(), c=z2(), vc=z2(), betac=z2(),
        al=z1(), ao=z2(), ac=z2(), F=z2(), T=z1(), fs=z2(), ms=z1(), cm=z1(), cp=z2(), ck=z1(),
        M=np.zeros((n, n)), Q=np.zeros(n), D=np.zeros(n), acc=np.zeros(n), rhs=np.zeros(n),
        cn=np.zeros(npairs), cf=np.zeros(npairs), cx=np.zeros((npairs, 2)), cv=np.zeros((npairs, 2)),
        kq=np.zeros((4, n)), kv=np.zeros((4, n)), qs=np.zeros(n), vs=np.zeros(n),
    )


def make_output(nout: int, n: int, nb: int, npairs: int) -> Output:
    return Output(q=np.zeros((nout, n)), v=np.zeros((nout, n)), a=np.zeros((nout, n)),
                  F=np.zeros((nout, nb, 2)), T=np.zeros((nout, nb)), cn=np.zeros((nout, npairs)),
                  cf=np.zeros((nout, npairs)), cx=np.zeros((nout, npairs, 2)),
                  cv=np.zeros((nout, npairs, 2)), t=np.zeros(nout))


@njit(cache=True)
def pulse_accel(t, tab_dt, tab_a):
    """Sled acceleration at t by linear interpolation of a uniform table (0 outside)."""
    if t <= 0.0:
        return tab_a[0] if t == 0.0 else 0.0
    x = t / tab_dt
    i = int(x)
    if i >= tab_a.size - 1:
        return 0.0
    f = x - i
    return tab_a[i] * (1.0 - f) + tab_a[i + 1] * f


@njit(cache=True)
def pulse_accel_many(ts, tab_dt, tab_a):
    """:func:`pulse_accel` at every time of ``ts`` (the recorded sled acceleration)."""
    out = np.empty(ts.size)
    for i in range(ts.size):
        out[i] = pulse_accel(ts[i], tab_dt, tab_a)
    return out


@njit(cache=True, inline="always")
def kinematics(q, v, a, tree, ws, with_acc):
    """The one tree pass: world positions ``ws.o`` / angles ``ws.th`` of the body frames,
    angular velocities ``ws.om``, origin velocities ``ws.vo``, velocity-product
    accelerations ``ws.beta`` (origins) / ``ws.betac`` (CGs), CG positions ``ws.c`` and
    velocities ``ws.vc``; with ``with_acc`` also the angular accelerations ``ws.al`` and
    the full accelerations of the origins ``ws.ao`` and CGs ``ws.ac`` from ``a`` (all
    relative to the sled frame)."""
    parent = tree.parent
    jpos = tree.jpos
    cgl = tree.cgl
    o = ws.o
    th = ws.th
    om = ws.om
    vo = ws.vo
    beta = ws.beta
    al = ws.al
    ao = ws.ao
    nb = parent.size
    o[0, 0] = q[0]
    o[0, 1] = q[1]
    th[0] = q[2]
    om[0] = v[2]
    vo[0, 0] = v[0]
    vo[0, 1] = v[1]
    beta[0, 0] = 0.0
    beta[0, 1] = 0.0
    if with_acc:
        al[0] = a[2]
        ao[0, 0] = a[0]
        ao[0, 1] = a[1]
    for b in range(nb):
        if b > 0 and parent[b] < 0:  # environment body on a hinge fixed to the sled
            o[b, 0] = jpos[b, 0]
            o[b, 1] = jpos[b, 1]
            th[b] = q[b + 2]
            om[b] = v[b + 2]
            vo[b, 0] = 0.0
            vo[b, 1] = 0.0
            beta[b, 0] = 0.0
            beta[b, 1] = 0.0
            if with_acc:
                al[b] = a[b + 2]
                ao[b, 0] = 0.0
                ao[b, 1] = 0.0
        elif b > 0:
            p = parent[b]
            cp = ws.cth[p]  # = cos(th[p]), parents come first
            sp = ws.sth[p]
            rx = cp * jpos[b, 0] - sp * jpos[b, 1]
            rh = sp * jpos[b, 0] + cp * jpos[b, 1]
            o[b, 0] = o[p, 0] + rx
            o[b, 1] = o[p, 1] + rh
            th[b] = th[p] + q[b + 2]
            om[b] = om[p] + v[b + 2]
            vo[b, 0] = vo[p, 0] - om[p] * rh
            vo[b, 1] = vo[p, 1] + om[p] * rx
            w2 = om[p] * om[p]
            beta[b, 0] = beta[p, 0] - w2 * rx
            beta[b, 1] = beta[p, 1] - w2 * rh
            if with_acc:
                al[b] = al[p] + a[b + 2]
                ao[b, 0] = ao[p, 0] - al[p] * rh - om[p] * om[p] * rx
                ao[b, 1] = ao[p, 1] + al[p] * rx - om[p] * om[p] * rh
        cb = np.cos(th[b])
        sb = np.sin(th[b])
        ws.cth[b] = cb
        ws.sth[b] = sb
        sx = cb * cgl[b, 0] - sb * cgl[b, 1]
        sh = sb * cgl[b, 0] + cb * cgl[b, 1]
        ws.c[b, 0] = o[b, 0] + sx
        ws.c[b, 1] = o[b, 1] + sh
        ws.vc[b, 0] = vo[b, 0] - om[b] * sh
        ws.vc[b, 1] = vo[b, 1] + om[b] * sx
        w2 = om[b] * om[b]
        ws.betac[b, 0] = beta[b, 0] - w2 * sx
        ws.betac[b, 1] = beta[b, 1] - w2 * sh
        if with_acc:
            ws.ac[b, 0] = ao[b, 0] - al[b] * sh - om[b] * om[b] * sx
            ws.ac[b, 1] = ao[b, 1] + al[b] * sx - om[b] * om[b] * sh


@njit(cache=True)
def contact_forces(contacts, mem, commit, ws):  # noqa: C901 - one compiled pass over the pairs: split into inlined helpers it ran 2x slower
    """Add the contact forces of all (surface, plane) pairs to ws.F (force) and ws.T
    (moment about the CG) -- on the occupant body and, with the opposite sign, on the
    plane's environment body -- and report the normal force ws.cn, friction force ws.cf,
    application point ws.cx and force vector on the occupant ws.cv.

    Geometry: the occupant segment A-B is clipped to the plane's extent (the part whose
    projection on the plane lies outside the extent carries no pressure); penetrations
    are measured to the plane, rates relative to the plane's material velocity.
    Pressure per edge: :func:`bmh.laws.contact_pressure_static` (rigid plane) or
    :func:`bmh.laws.series_pressure` (occupant tissue and seat foam in series), plus
    :func:`bmh.laws.contact_pressure_damped`; force over the segment:
    :func:`bmh.laws.edge_pair_force`; friction at the application point along the plane
    tangent: :func:`bmh.laws.friction_force` with the plane's (foam cover's) friction
    parameters when it has a foam law, else the occupant law's. On commit the memory
    takes this state; the friction anchor follows the surface while out of contact."""
    o = ws.o
    om = ws.om
    vo = ws.vo
    c = ws.c
    F = ws.F
    T = ws.T
    out_n = ws.cn
    out_f = ws.cf
    out_x = ws.cx
    out_v = ws.cv
    law = contacts.claw
    mem_p = mem.p
    mem_d = mem.d
    mem_u = mem.u
    npairs = contacts.body.size
    for k in range(npairs):
        b = contacts.body[k]
        pl = contacts.plane[k]
        li = contacts.law[k]
        pb = contacts.pl_body[pl]
        fi = contacts.pl_foam[pl]
        if pb >= 0:  # plane on an environment body: its world pose
            cq = ws.cth[pb]
            sq = ws.sth[pb]
            nx = cq * contacts.pl_n[pl, 0] - sq * contacts.pl_n[pl, 1]
            nh = sq * contacts.pl_n[pl, 0] + cq * contacts.pl_n[pl, 1]
            Px = o[pb, 0] + cq * contacts.pl_pt[pl, 0] - sq * contacts.pl_pt[pl, 1]
            Ph = o[pb, 1] + sq * contacts.pl_pt[pl, 0] + cq * contacts.pl_pt[pl, 1]
        else:
            nx = contacts.pl_n[pl, 0]
            nh = contacts.pl_n[pl, 1]
            Px = contacts.pl_pt[pl, 0]
            Ph = contacts.pl_pt[pl, 1]
        cb = ws.cth[b]
        sb = ws.sth[b]
        # edge positions (relative to the body origin, world axes)
        ax = cb * contacts.a[k, 0] - sb * contacts.a[k, 1]
        ah = sb * contacts.a[k, 0] + cb * contacts.a[k, 1]
        bx = cb * contacts.b[k, 0] - sb * contacts.b[k, 1]
        bh = sb * contacts.b[k, 0] + cb * contacts.b[k, 1]
        # no edge behind the plane: out of contact (the clipped segment cannot be either)
        dA0 = (Px - o[b, 0] - ax) * nx + (Ph - o[b, 1] - ah) * nh
        dB0 = (Px - o[b, 0] - bx) * nx + (Ph - o[b, 1] - bh) * nh
        if dA0 < 0.0 and dB0 < 0.0 and contacts.pl_bounded[pl]:
            # bounded faces (head restraint, seat faces): the shortest path out. A memory
            # of "no contact" (p = 0, d < 0) loads like a fresh contact; the friction anchor
            # is taken at the first touch (NaN), i.e. no tangential preload
            mem_p[k, 0] = 0.0 if commit else mem_p[k, 0]
            mem_p[k, 1] = 0.0 if commit else mem_p[k, 1]
            if commit:
                mem_d[k, 0] = dA0
                mem_d[k, 1] = dB0
                mem.pf[k, 0] = 0.0
                mem.pf[k, 1] = 0.0
                mem.df[k, 0] = 0.0
                mem.df[k, 1] = 0.0
                mem_u[k] = np.nan
            out_n[k] = 0.0
            out_f[k] = 0.0
            out_v[k, 0] = 0.0
            out_v[k, 1] = 0.0
            out_x[k, 0] = o[b, 0] + 0.5 * (ax + bx)
            out_x[k, 1] = o[b, 1] + 0.5 * (ah + bh)
            continue
        if dA0 > 0.0 or dB0 > 0.0:
            pass
        else:
            Ax = o[b, 0] + ax
            Ah = o[b, 1] + ah
            Bx = o[b, 0] + bx
            Bh = o[b, 1] + bh
            dA = (Px - Ax) * nx + (Ph - Ah) * nh
            dB = (Px - Bx) * nx + (Ph - Bh) * nh
            if dA <= 0.0 and dB <= 0.0:
                if commit:
                    mem_p[k, 0] = 0.0
                    mem_p[k, 1] = 0.0
                    mem_d[k, 0] = dA
                    mem_d[k, 1] = dB
                    if fi >= 0:
                        mem.pf[k, 0] = 0.0
                        mem.pf[k, 1] = 0.0
                        mem.df[k, 0] = 0.0
                        mem.df[k, 1] = 0.0
                out_n[k] = 0.0
                out_f[k] = 0.0
                out_v[k, 0] = 0.0
                out_v[k, 1] = 0.0
                out_x[k, 0] = 0.5 * (Ax + Bx)
                out_x[k, 1] = 0.5 * (Ah + Bh)
                if commit:
                    mem_u[k] = -(out_x[k, 0] - Px) * nh + (out_x[k, 1] - Ph) * nx
                continue
        outside = False
        if contacts.pl_bounded[pl]:
            lo = contacts.pl_ext[pl, 0]
            hi = contacts.pl_ext[pl, 1]
            sA = -(o[b, 0] + ax - Px) * nh + (o[b, 1] + ah - Ph) * nx
            sB = -(o[b, 0] + bx - Px) * nh + (o[b, 1] + bh - Ph) * nx
            if (sA < lo and sB < lo) or (sA > hi and sB > hi):
                outside = True
            else:
                a0x, a0h, b0x, b0h = ax, ah, bx, bh
                if sA < lo:
                    f = (lo - sA) / (sB - sA)
                    ax = a0x + f * (b0x - a0x)
                    ah = a0h + f * (b0h - a0h)
                elif sA > hi:
                    f = (hi - sA) / (sB - sA)
                    ax = a0x + f * (b0x - a0x)
                    ah = a0h + f * (b0h - a0h)
                if sB < lo:
                    f = (lo - sB) / (sA - sB)
                    bx = b0x + f * (a0x - b0x)
                    bh = b0h + f * (a0h - b0h)
                elif sB > hi:
                    f = (hi - sB) / (sA - sB)
                    bx = b0x + f * (a0x - b0x)
                    bh = b0h + f * (a0h - b0h)
        Ax = o[b, 0] + ax
        Ah = o[b, 1] + ah
        Bx = o[b, 0] + bx
        Bh = o[b, 1] + bh
        vAx = vo[b, 0] - om[b] * ah
        vAh = vo[b, 1] + om[b] * ax
        vBx = vo[b, 0] - om[b] * bh
        vBh = vo[b, 1] + om[b] * bx
        if pb >= 0:  # relative to the plane body's material velocity at the edges
            vAx -= vo[pb, 0] - om[pb] * (Ah - o[pb, 1])
            vAh -= vo[pb, 1] + om[pb] * (Ax - o[pb, 0])
            vBx -= vo[pb, 0] - om[pb] * (Bh - o[pb, 1])
            vBh -= vo[pb, 1] + om[pb] * (Bx - o[pb, 0])
        dA = (Px - Ax) * nx + (Ph - Ah) * nh
        dB = (Px - Bx) * nx + (Ph - Bh) * nh
        if (contacts.pl_bounded[pl] and (dA > contacts.pl_depth[pl] or dB > contacts.pl_depth[pl])
                and mem_p[k, 0] <= 0.0 and mem_p[k, 1] <= 0.0):
            # first seen beyond the solid part this face bounds: it came around an edge, it
            # is not in the part. (A contact already loaded that is pushed deeper keeps its
            # force: the pad bottoms out, it does not let the head through.)
            outside = True
        if outside:
            dA = -1.0
            dB = -1.0
        ddA = -(vAx * nx + vAh * nh)
        ddB = -(vBx * nx + vBh * nh)
        if fi < 0:
            cd = law[li, CL_C]
            pA = _law_pressure(contacts, li, dA, mem_p[k, 0], mem_d[k, 0])
            pB = _law_pressure(contacts, li, dB, mem_p[k, 1], mem_d[k, 1])
            if commit:
                mem_p[k, 0] = pA
                mem_p[k, 1] = pB
                mem_d[k, 0] = dA
                mem_d[k, 1] = dB
            lfr = li
        else:
            pA, xA = _series_law_pressure(contacts, dA, mem_p[k, 0], mem_d[k, 0], mem.pf[k, 0], mem.df[k, 0], li, fi)
            pB, xB = _series_law_pressure(contacts, dB, mem_p[k, 1], mem_d[k, 1], mem.pf[k, 1], mem.df[k, 1], li, fi)
            if commit:
                mem_p[k, 0] = pA
                mem_p[k, 1] = pB
                mem_d[k, 0] = xA
                mem_d[k, 1] = xB
                mem.pf[k, 0] = pA
                mem.pf[k, 1] = pB
                mem.df[k, 0] = dA - xA
                mem.df[k, 1] = dB - xB
            # pressure-rate terms in series (dashpots in series): c = ct cf / (ct + cf)
            ct = law[li, CL_C]
            cf = law[fi, CL_C]
            cd = 0.0
            if ct > 0.0 and cf > 0.0:
                cd = ct * cf / (ct + cf)
            lfr = fi
        out_n[k] = 0.0
        out_f[k] = 0.0
        out_v[k, 0] = 0.0
        out_v[k, 1] = 0.0
        if dA <= 0.0 and dB <= 0.0:
            out_x[k, 0] = 0.5 * (Ax + Bx)
            out_x[k, 1] = 0.5 * (Ah + Bh)
            if commit:
                mem_u[k] = -(out_x[k, 0] - Px) * nh + (out_x[k, 1] - Ph) * nx
            continue
        if dA > 0.0:
            pA = contact_pressure_damped(pA, cd, ddA)
        if dB > 0.0:
            pB = contact_pressure_damped(pB, cd, ddB)
        L = np.sqrt((Bx - Ax) ** 2 + (Bh - Ah) ** 2)
        N, s = edge_pair_force(dA, dB, pA, pB, L, contacts.w[k])
        Xx = Ax + s * (Bx - Ax)
        Xh = Ah + s * (Bh - Ah)
        out_x[k, 0] = Xx
        out_x[k, 1] = Xh
        if N <= 0.0:
            if commit:
                mem_u[k] = -(0.5 * (Ax + Bx) - Px) * nh + (0.5 * (Ah + Bh) - Ph) * nx
            continue
        # friction at the application point, along the plane tangent t = (-nh, nx)
        mx = 0.5 * (Ax + Bx)
        mh = 0.5 * (Ah + Bh)
        u = -(mx - Px) * nh + (mh - Ph) * nx
        vXx = vo[b, 0] - om[b] * (Xh - o[b, 1])
        vXh = vo[b, 1] + om[b] * (Xx - o[b, 0])
        if pb >= 0:
            vXx -= vo[pb, 0] - om[pb] * (Xh - o[pb, 1])
            vXh -= vo[pb, 1] + om[pb] * (Xx - o[pb, 0])
        vt = -vXx * nh + vXh * nx
        ua = mem_u[k]
        if np.isnan(ua):
            ua = u
        Ff = friction_force(u, ua, vt, law[lfr, CL_MU] * N, law[lfr, CL_DS], law[lfr, CL_V0])
        if commit:
            if np.isnan(mem_u[k]):
                mem_u[k] = u
            else:
                mem_u[k] = friction_anchor(u, ua, law[lfr, CL_DS])
        fx = N * nx - Ff * nh
        fh = N * nh + Ff * nx
        F[b, 0] += fx
        F[b, 1] += fh
        T[b] += (Xx - c[b, 0]) * fh - (Xh - c[b, 1]) * fx
        if pb >= 0:  # reaction on the environment body
            F[pb, 0] -= fx
            F[pb, 1] -= fh
            T[pb] -= (Xx - c[pb, 0]) * fh - (Xh - c[pb, 1]) * fx
        out_n[k] = N
        out_f[k] = Ff
        out_v[k, 0] = fx
        out_v[k, 1] = fh


# ----------------------------------------------------------------- contact-law dispatch
def _law_pressure(contacts, i, d, p_prev, d_prev):  # pragma: no cover - compiled by its overload
    """Static pressure [Pa] of contact-law row i on a rigid plane (see :func:`_law_pressure_impl`)."""
    raise NotImplementedError


@overload(_law_pressure, jit_options={"cache": True}, inline="always")
def _law_pressure_impl(contacts, i, d, p_prev, d_prev):
    """Compiled per contact-table type: a plain :class:`Contacts` (every law the Fig. 7 law,
    every shipped case) calls that law directly, exactly as before the registry; a
    :class:`ContactsWithLaws` goes through :func:`bmh.laws.law_pressure_and_slope`."""
    if "lcode" not in getattr(contacts, "fields", ()):
        def fig7(contacts, i, d, p_prev, d_prev):
            law = contacts.claw
            return contact_pressure_static(d, p_prev, d_prev, law[i, CL_KL], law[i, CL_KQ], law[i, CL_UR],
                                           law[i, CL_UO], law[i, CL_KH])
        return fig7

    def general(contacts, i, d, p_prev, d_prev):
        return law_pressure_and_slope(contacts, i, d, p_prev, d_prev)[0]
    return general


def _series_law_pressure(contacts, d, pt_prev, dt_prev, pf_prev, df_prev, it, jf):  # pragma: no cover
    """Tissue law row ``it`` on foam law row ``jf`` in series (see :func:`_law_pressure_impl`)."""
    raise NotImplementedError


@overload(_series_law_pressure, jit_options={"cache": True}, inline="always")
def _series_law_pressure_impl(contacts, d, pt_prev, dt_prev, pf_prev, df_prev, it, jf):
    if "lcode" not in getattr(contacts, "fields", ()):
        def fig7(contacts, d, pt_prev, dt_prev, pf_prev, df_prev, it, jf):
            return series_pressure(d, pt_prev, dt_prev, pf_prev, df_prev, contacts.claw, it, jf)
        return fig7

    def general(contacts, d, pt_prev, dt_prev, pf_prev, df_prev, it, jf):
        return series_pressure_general(d, pt_prev, dt_prev, pf_prev, df_prev, contacts, it, jf)
    return general


def _plugin_joint(joints, b, e, jm, commit):  # pragma: no cover - compiled by its overload
    """Torque [N m] of the registered joint law of body ``b`` at deflection e; commits its
    memory ``jm[b]`` (see :func:`_plugin_joint_impl`)."""
    raise NotImplementedError


@overload(_plugin_joint, jit_options={"cache": True})
def _plugin_joint_impl(joints, b, e, jm, commit):
    """Compiled per joint-table type: a case whose joints use registered laws carries their
    functions (:class:`JointsWithPlugins`) and calls them out of line; a case with built-in
    laws only (:class:`Joints`) compiles no call at all, so it does not pay for the function
    tuple (it cost the JARI run ~18 % when carried, ~8 % when only passed along)."""
    if "plug" not in getattr(joints, "fields", ()):
        def none(joints, b, e, jm, commit):
            return 0.0
        return none

    def call(joints, b, e, jm, commit):
        slot = joints.code[b] - N_BUILTIN_JOINT
        x = joints.p[b, JL_X0:JL_X0 + N_JOINT_X]
        tau = plugin_call(joints.plug.torque, slot, e, x, jm[b])
        if commit:
            jm[b] = plugin_call(joints.plug.memory, slot, e, x, jm[b])
        return tau
    return call


def _plugin_energy(joints, b, e, jm):  # pragma: no cover - compiled by its overload
    raise NotImplementedError


@overload(_plugin_energy, jit_options={"cache": True})
def _plugin_energy_impl(joints, b, e, jm):
    if "plug" not in getattr(joints, "fields", ()):
        def none(joints, b, e, jm):
            return 0.0
        return none

    def call(joints, b, e, jm):
        return plugin_call(joints.plug.energy, joints.code[b] - N_BUILTIN_JOINT, e,
                           joints.p[b, JL_X0:JL_X0 + N_JOINT_X], jm[b])
    return call


@njit(cache=True)
def _ahr_torque(t, e, w, jl, b, jm, commit, contacts, ws):
    """Hinge moment [N m] (on the child, + = extension, the sign of a joint law's torque) of an
    active head restraint (law code JOINT_AHR, columns bmh.laws.AH_*): a stiff critically damped
    servo that holds the prescribed angle :func:`bmh.laws.ahr_target` -- a kinematic
    prescription enforced by a stiff spring, so the reaction on the seat back is that of the
    moment that drives the linkage. Its memory ``jm[b]`` is the trigger time [s] (0: not yet
    triggered). Reactive (AH_TFIRE < 0): triggered at the first accepted step (commit) at
    which the occupant's normal force on the planes of body AH_BODY (the seat back), the sum of
    ``ws.cn`` of their pairs from this evaluation, reaches AH_LOAD; pyrotechnic: at AH_TFIRE.
    The spring part is in ``e`` (deflection from the preload reference), its damping part is
    the hinge's implicit damping (``D``); the prescribed rate enters here as c * rate."""
    if commit and jm[b] <= 0.0:
        if jl[b, AH_TFIRE] >= 0.0:
            if t >= jl[b, AH_TFIRE]:
                jm[b] = jl[b, AH_TFIRE] if jl[b, AH_TFIRE] > 0.0 else 1e-300
        else:
            body = int(jl[b, AH_BODY])
            load = 0.0
            for k in range(contacts.body.size):
                if contacts.pl_body[contacts.plane[k]] == body:
                    load += ws.cn[k]
            if load >= jl[b, AH_LOAD]:
                jm[b] = t if t > 0.0 else 1e-300
    target, rate = ahr_target(t, jm[b], jl[b, AH_PHI], jl[b, AH_TDEP])
    return jl[b, JL_K] * (e - target) - jl[b, JL_CA] * rate


@njit(cache=True)
def _muscle_torques(t, parent, muscles, commit, ws, Q):
    """Add the muscle groups' moments to the generalised forces Q (every hinge between a
    group's upper and lower body carries its net moment, bmh.laws "active muscles"); with
    ``commit`` the group's state takes this step (activations, time, the current values the
    recorder copies, the initial sensed angle at the first step). The sensed angle and rate come
    from the kinematics in ``ws`` (world angles th, rates om)."""
    p = muscles.p
    st = muscles.st
    for g in range(p.shape[0]):
        up = int(p[g, MG_UP])
        ref = int(p[g, MG_REF])
        th = ws.th[up]
        om = ws.om[up]
        if ref >= 0:
            th -= ws.th[ref]
            om -= ws.om[ref]
        th0 = st[g, MS_TH0]
        if np.isnan(th0):
            th0 = th
        dev = th - th0
        uf = 0.0
        ue = 0.0
        if t >= p[g, MG_TON]:
            uf = muscle_excitation(dev, p[g, MG_THSAT])
            ue = muscle_excitation(-dev, p[g, MG_THSAT])
        t_last = st[g, MS_T]
        dt = 0.0 if np.isnan(t_last) else t - t_last
        af = muscle_activation(st[g, MS_AF], uf, dt, p[g, MG_TACT], p[g, MG_TDEACT])
        ae = muscle_activation(st[g, MS_AE], ue, dt, p[g, MG_TACT], p[g, MG_TDEACT])
        m = muscle_moment(af, ae, om, p[g, MG_MF], p[g, MG_ME], p[g, MG_WMAX], p[g, MG_FECC], p[g, MG_KHILL])
        lo = int(p[g, MG_LO])
        b = up
        while b != lo:
            Q[b + 2] += m
            b = parent[b]
        if commit:
            st[g, MS_AF] = af
            st[g, MS_AE] = ae
            st[g, MS_T] = t
            st[g, MS_TH0] = th0
            st[g, MS_CAF] = af
            st[g, MS_CAE] = ae
            st[g, MS_CM] = m


@njit(cache=True, inline="always")
def _belt_anchor(p, k, col_body, col_x, ws):
    """World position and velocity of a belt anchor (columns col_body, col_x, col_x + 1 of row k)."""
    a = int(p[k, col_body])
    if a < 0:  # on the sled
        return p[k, col_x], p[k, col_x + 1], 0.0, 0.0
    ca, sa = np.cos(ws.th[a]), np.sin(ws.th[a])
    qx = ca * p[k, col_x] - sa * p[k, col_x + 1]
    qh = sa * p[k, col_x] + ca * p[k, col_x + 1]
    return ws.o[a, 0] + qx, ws.o[a, 1] + qh, ws.vo[a, 0] - ws.om[a] * qh, ws.vo[a, 1] + ws.om[a] * qx


@njit(cache=True, inline="always")
def _belt_pull(ax, ah, avx, avh, px, ph, pvx, pvh):
    """Length [m] of a straight part from the occupant's point P to an anchor, its rate [m/s] and
    the unit vector from P toward the anchor."""
    dx, dh = ax - px, ah - ph
    length = np.sqrt(dx * dx + dh * dh)
    ux, uh = dx / length, dh / length
    return length, (avx - pvx) * ux + (avh - pvh) * uh, ux, uh


@njit(cache=True, inline="always")
def _push(F, T, c, b, x, h, fx, fh):
    """Add force (fx, fh) applied at (x, h) to body b (force at its CG and moment about it)."""
    F[b, 0] += fx
    F[b, 1] += fh
    T[b] += (x - c[b, 0]) * fh - (h - c[b, 1]) * fx


@njit(cache=True, inline="always")
def _belt_point(p, k, col_body, col_x, ws):
    """World position and velocity of an occupant point of a belt segment (columns col_body,
    col_x, col_x + 1 of row k)."""
    b = int(p[k, col_body])
    cb, sb = np.cos(ws.th[b]), np.sin(ws.th[b])
    rx = cb * p[k, col_x] - sb * p[k, col_x + 1]
    rh = sb * p[k, col_x] + cb * p[k, col_x + 1]
    return ws.o[b, 0] + rx, ws.o[b, 1] + rh, ws.vo[b, 0] - ws.om[b] * rh, ws.vo[b, 1] + ws.om[b] * rx


@njit(cache=True)
def _belt_forces(belts, commit, ws):
    """Add the belt segments' forces to ws.F / ws.T: the same tension along each straight part
    (anchor -> first point [-> second point] [-> buckle]), on each occupant point the pulls of its
    two parts and, opposite, on the anchors' seat bodies (none on the sled); with ``commit`` the
    segment's state takes this step (free length -- the initial length plus the slack at the
    first step, then reeled in by a retractor --, tension, length)."""
    p = belts.p
    st = belts.st
    c = ws.c
    F = ws.F
    T = ws.T
    for k in range(p.shape[0]):
        b = int(p[k, BP_BODY])
        px, ph, pvx, pvh = _belt_point(p, k, BP_BODY, BP_PX, ws)
        ax, ah, avx, avh = _belt_anchor(p, k, BP_ABODY, BP_AX, ws)
        length, rate, ux, uh = _belt_pull(ax, ah, avx, avh, px, ph, pvx, pvh)
        # the part after the first point: to the second point, else to the buckle, else none
        b2 = int(p[k, BP_BODY2])
        wx = wh = 0.0
        qx = qh = qvx = qvh = zx = zh = 0.0
        if b2 >= 0:
            qx, qh, qvx, qvh = _belt_point(p, k, BP_BODY2, BP_P2X, ws)
            l2, r2, wx, wh = _belt_pull(qx, qh, qvx, qvh, px, ph, pvx, pvh)
            length += l2
            rate += r2
        bx = bh = 0.0
        two = p[k, BP_BBODY] > -1.5
        if two:
            bx, bh, bvx, bvh = _belt_anchor(p, k, BP_BBODY, BP_BX, ws)
            if b2 >= 0:  # buckle after the second point
                l3, r3, zx, zh = _belt_pull(bx, bh, bvx, bvh, qx, qh, qvx, qvh)
            else:
                l3, r3, wx, wh = _belt_pull(bx, bh, bvx, bvh, px, ph, pvx, pvh)
            length += l3
            rate += r3
        free = st[k, BS_LF]
        if np.isnan(free):
            free = length + p[k, BP_SLACK]
        tension = belt_tension(length, free, rate, p[k, BP_K], p[k, BP_C])
        if tension > 0.0:
            _push(F, T, c, b, px, ph, tension * (ux + wx), tension * (uh + wh))
            if b2 >= 0:  # the second point: pulled back toward the first and on toward the buckle
                _push(F, T, c, b2, qx, qh, tension * (zx - wx), tension * (zh - wh))
            a = int(p[k, BP_ABODY])
            if a >= 0:
                _push(F, T, c, a, ax, ah, -tension * ux, -tension * uh)
            a = int(p[k, BP_BBODY])
            if a >= 0:
                ex, eh = (zx, zh) if b2 >= 0 else (wx, wh)
                _push(F, T, c, a, bx, bh, -tension * ex, -tension * eh)
        if commit:
            st[k, BS_LF] = belt_free_length(length, free, p[k, BP_RETRACT] > 0.5, p[k, BP_SLACK])
            st[k, BS_T] = tension
            st[k, BS_L] = length


def _belts_into(belts, commit, ws):  # pragma: no cover - compiled by its overload
    """Add the belt's forces (:func:`_belt_forces`); nothing for a case without a belt."""
    raise NotImplementedError


@overload(_belts_into, jit_options={"cache": True})
def _belts_into_impl(belts, commit, ws):
    """Compiled per belt type: :class:`NoBelts` compiles no belt code (an unbelted case -- every
    shipped case but generic_seat_belted -- does not pay for it on a first run)."""
    if getattr(belts, "instance_class", None) is NoBelts:
        def none(belts, commit, ws):
            return None
        return none

    def call(belts, commit, ws):
        _belt_forces(belts, commit, ws)
    return call


def _muscles_into(t, parent, muscles, commit, ws, Q):  # pragma: no cover - compiled by its overload
    """Add the muscle moments (:func:`_muscle_torques`); nothing for a case without muscles."""
    raise NotImplementedError


@overload(_muscles_into, jit_options={"cache": True})
def _muscles_into_impl(t, parent, muscles, commit, ws, Q):
    """Compiled per muscle type: :class:`NoMuscles` compiles no muscle code."""
    if getattr(muscles, "instance_class", None) is NoMuscles:
        def none(t, parent, muscles, commit, ws, Q):
            return None
        return none

    def call(t, parent, muscles, commit, ws, Q):
        _muscle_torques(t, parent, muscles, commit, ws, Q)
    return call


@njit(cache=True, inline="always")
def assemble(t, q, v, a_sled, g, tree, joints, contacts, mem, commit, ws, with_contact, muscles, belts):
    """Fill ws.M, ws.Q (without joint damping) and ws.D (diagonal joint damping) at
    (t, q, v).

    ws.F, ws.T receive the external force at each CG and the external moment on each body
    (field, gravity, contacts) -- the post-processing uses them for joint loads.
    """
    parent = tree.parent
    mass = tree.mass
    inertia = tree.inertia
    jl = joints.p
    fs = ws.fs
    ms = ws.ms
    cm = ws.cm
    cp = ws.cp
    ck = ws.ck
    M = ws.M
    Q = ws.Q
    D = ws.D
    F = ws.F
    T = ws.T
    ws_c = ws.c
    ws_o = ws.o
    ws_betac = ws.betac
    nb = parent.size
    n = nb + 2
    kinematics(q, v, q, tree, ws, False)
    for b in range(nb):
        F[b, 0] = -mass[b] * a_sled
        F[b, 1] = -mass[b] * g
        T[b] = 0.0
    if with_contact:
        # bool(): one compiled contact_forces for every caller. A literal True/False reaching
        # it through this inlined function would compile it once per literal (Numba
        # specialises calls on literal arguments), 3 times in all for what is a runtime branch
        contact_forces(contacts, mem, bool(commit), ws)
    _belts_into(belts, bool(commit), ws)  # bool(): one compiled version (see above)
    # backward pass: subtree force (with inertial bias), moment about world origin,
    # composite mass, first moment, second moment
    for b in range(nb):
        fx = F[b, 0] - mass[b] * ws_betac[b, 0]
        fh = F[b, 1] - mass[b] * ws_betac[b, 1]
        fs[b, 0] = fx
        fs[b, 1] = fh
        ms[b] = ws_c[b, 0] * fh - ws_c[b, 1] * fx + T[b]
        cm[b] = mass[b]
        cp[b, 0] = mass[b] * ws_c[b, 0]
        cp[b, 1] = mass[b] * ws_c[b, 1]
        ck[b] = inertia[b] + mass[b] * (ws_c[b, 0] ** 2 + ws_c[b, 1] ** 2)
    for b in range(nb - 1, 0, -1):
        p = parent[b]
        if p < 0:
            continue
        fs[p, 0] += fs[b, 0]
        fs[p, 1] += fs[b, 1]
        ms[p] += ms[b]
        cm[p] += cm[b]
        cp[p, 0] += cp[b, 0]
        cp[p, 1] += cp[b, 1]
        ck[p] += ck[b]
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0
        D[i] = 0.0
    # root DOFs
    Q[0] = fs[0, 0]
    Q[1] = fs[0, 1]
    Q[2] = ms[0] - (ws_o[0, 0] * fs[0, 1] - ws_o[0, 1] * fs[0, 0])
    M[0, 0] = cm[0]
    M[1, 1] = cm[0]
    ox = ws_o[0, 0]
    oh = ws_o[0, 1]
    M[2, 2] = ck[0] - 2.0 * (ox * cp[0, 0] + oh * cp[0, 1]) + cm[0] * (ox * ox + oh * oh)
    M[2, 0] = -(cp[0, 1] - cm[0] * oh)
    M[2, 1] = cp[0, 0] - cm[0] * ox
    M[0, 2] = M[2, 0]
    M[1, 2] = M[2, 1]
    for b in range(1, nb):
        i = b + 2
        ox = ws_o[b, 0]
        oh = ws_o[b, 1]
        e = q[i] - jl[b, JL_QREF]
        code = joints.code[b]
        if code == JOINT_AHR:  # the active head restraint: its prescribed angle (see _ahr_torque)
            tau = -_ahr_torque(t, e, v[i], jl, b, mem.jm, commit, contacts, ws)
        elif code < N_BUILTIN_JOINT:
            tau = -joint_torque(code, e, jl, b, mem.jm[b])
            if commit:
                mem.jm[b] = joint_memory(code, e, jl, b, mem.jm[b])
        else:  # a registered law, through its function pointer (out of line: see _plugin_joint)
            tau = -_plugin_joint(joints, b, e, mem.jm, commit)
        tau += jl[b, JL_TONE]
        Q[i] = ms[b] - (ox * fs[b, 1] - oh * fs[b, 0]) + tau
        D[i] = damping_coefficient(t, jl[b, JL_CA], jl[b, JL_CB], jl[b, JL_CC], jl[b, JL_T1], jl[b, JL_T2], jl[b, JL_T3], jl[b, JL_T4])
        Jb = ck[b] - 2.0 * (ox * cp[b, 0] + oh * cp[b, 1]) + cm[b] * (ox * ox + oh * oh)
        M[i, i] = Jb
        px = cp[b, 0] - cm[b] * ox
        ph = cp[b, 1] - cm[b] * oh
        if tree.root_of[b] != 0:  # environment body: couples only to its own ancestors
            a = parent[b]
            while a >= 0:
                val = Jb + px * (ox - ws_o[a, 0]) + ph * (oh - ws_o[a, 1])
                M[i, a + 2] = val
                M[a + 2, i] = val
                a = parent[a]
            continue
        M[i, 0] = -ph
        M[i, 1] = px
        M[0, i] = -ph
        M[1, i] = px
        a = parent[b]
        while True:
            k = a + 2 if a > 0 else 2
            val = Jb + px * (ox - ws_o[a, 0]) + ph * (oh - ws_o[a, 1])
            M[i, k] = val
            M[k, i] = val
            if a == 0:
                break
            a = parent[a]
    _muscles_into(t, parent, muscles, bool(commit), ws, Q)  # bool(): one compiled version
    if tree.root_fixed:
        # fixed root: lock the 3 root DOFs (no coupling to the hinges, identity mass rows)
        for i in range(3):
            for j in range(n):
                M[i, j] = 0.0
                M[j, i] = 0.0
            M[i, i] = 1.0
            Q[i] = 0.0
            D[i] = 0.0


@njit(cache=True)
def cholesky_solve(A, b, x, n):
    """Solve A x = b for symmetric positive definite A (A is overwritten by its factor)."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if s <= 0.0:
            return False
        d = np.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * x[k]
        x[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= A[k, i] * x[k]
        x[i] = s / A[i, i]
    return True


@njit(cache=True, inline="always")
def accelerations(t, q, v, a_sled, g, tree, joints, contacts, mem, commit, ws, with_contact, implicit_dt,
                  muscles, belts):
    """Solve the accelerations at (t, q, v) into ws.acc; joint damping implicit over a step
    of implicit_dt when implicit_dt > 0 ((M + dt D) a = Q - D v), explicit otherwise.
    Returns False when the mass matrix is not positive definite."""
    assemble(t, q, v, a_sled, g, tree, joints, contacts, mem, commit, ws, with_contact, muscles, belts)
    n = q.size
    M = ws.M
    if implicit_dt > 0.0:
        for i in range(n):
            M[i, i] += implicit_dt * ws.D[i]
            ws.rhs[i] = ws.Q[i] - ws.D[i] * v[i]
    else:
        for i in range(n):
            ws.rhs[i] = ws.Q[i] - ws.D[i] * v[i]
    return cholesky_solve(M, ws.rhs, ws.acc, n)


@njit(cache=True, inline="always")
def euler_step(q, v, a, dt):
    """Semi-implicit (symplectic) Euler: v += dt a; q += dt v (a solved with the joint
    damping implicit, see :func:`accelerations`)."""
    for i in range(q.size):
        v[i] += dt * a[i]
        q[i] += dt * v[i]


@njit(cache=True)
def rk4_step(t, dt, q, v, base, system, mem, ws, with_contact):
    """Classical RK4 from (q, v) whose stage-1 acceleration is in ws.acc (joint damping
    explicit). The contact memory is not committed in the stages (it was at the step
    start). Returns False when a stage's mass matrix is not positive definite."""
    tree, joints, contacts = system.tree, system.joints, system.contacts
    n = q.size
    kq = ws.kq
    kv = ws.kv
    qs = ws.qs
    vs = ws.vs
    for i in range(n):
        kq[0, i] = v[i]
        kv[0, i] = ws.acc[i]
    for s in range(1, 4):
        h = 0.5 * dt if s < 3 else dt
        ts = t + h
        for i in range(n):
            qs[i] = q[i] + h * kq[s - 1, i]
            vs[i] = v[i] + h * kv[s - 1, i]
        if not accelerations(ts, qs, vs, pulse_accel(ts, base.tab_dt, base.tab_a), base.g, tree, joints, contacts,
                             mem, False, ws, with_contact, 0.0, system.muscles, system.belts):
            return False
        for i in range(n):
            kq[s, i] = vs[i]
            kv[s, i] = ws.acc[i]
    for i in range(n):
        q[i] += dt / 6.0 * (kq[0, i] + 2.0 * kq[1, i] + 2.0 * kq[2, i] + kq[3, i])
        v[i] += dt / 6.0 * (kv[0, i] + 2.0 * kv[1, i] + 2.0 * kv[2, i] + kv[3, i])
    return True


@njit(cache=True)
def simulate(q0, v0, steps, base, system, mem, ws, out):
    """Integrate from (q0, v0) as :class:`Steps` says, on the moving :class:`Base`, the
    :class:`System` with the law memory ``mem`` (committed once per accepted step, at its
    start), into the samples ``out``.

    Integrator 0: :func:`euler_step` (one force evaluation per step, joint damping
    implicit); integrator 1: :func:`rk4_step`.

    Returns (error code, step of the error). The recorded acceleration of a sample is the
    one the integrator used for the step starting there.
    """
    tree, joints, contacts, muscles, belts = system.tree, system.joints, system.contacts, system.muscles, system.belts
    t0, dt, nsteps, out_every = steps.t0, steps.dt, steps.nsteps, steps.out_every
    integrator, with_contact = steps.integrator, steps.with_contact
    tab_dt, tab_a, g = base.tab_dt, base.tab_a, base.g
    nb = tree.parent.size
    n = nb + 2
    npairs = contacts.body.size
    q = q0.copy()
    v = v0.copy()
    a = ws.acc
    rec = 0
    for step in range(nsteps + 1):
        t = t0 + step * dt
        a_sled = pulse_accel(t, tab_dt, tab_a)
        if not accelerations(t, q, v, a_sled, g, tree, joints, contacts, mem, True, ws, with_contact,
                             dt if integrator == 0 else 0.0, muscles, belts):
            return ERR_NONFINITE, step
        for i in range(n):
            if not np.isfinite(a[i]) or not np.isfinite(q[i]) or not np.isfinite(v[i]):
                return ERR_NONFINITE, step
        if np.abs(q[0]) > 10.0 or np.abs(q[1]) > 10.0 or np.abs(v[2]) > 1e3:
            return ERR_RUNAWAY, step
        if step % out_every == 0:
            out.t[rec] = t
            for i in range(n):
                out.q[rec, i] = q[i]
                out.v[rec, i] = v[i]
                out.a[rec, i] = a[i]
            for b in range(nb):
                out.F[rec, b, 0] = ws.F[b, 0]
                out.F[rec, b, 1] = ws.F[b, 1]
                out.T[rec, b] = ws.T[b]
            for k in range(npairs):
                out.cn[rec, k] = ws.cn[k]
                out.cf[rec, k] = ws.cf[k]
                out.cx[rec, k, 0] = ws.cx[k, 0]
                out.cx[rec, k, 1] = ws.cx[k, 1]
                out.cv[rec, k, 0] = ws.cv[k, 0]
                out.cv[rec, k, 1] = ws.cv[k, 1]
            if rec < muscles.rec.shape[0]:
                for gi in range(muscles.p.shape[0]):
                    muscles.rec[rec, gi, 0] = muscles.st[gi, MS_CAF]
                    muscles.rec[rec, gi, 1] = muscles.st[gi, MS_CAE]
                    muscles.rec[rec, gi, 2] = muscles.st[gi, MS_CM]
            if rec < belts.rec.shape[0]:
                for bi in range(belts.p.shape[0]):
                    belts.rec[rec, bi, 0] = belts.st[bi, BS_T]
                    belts.rec[rec, bi, 1] = belts.st[bi, BS_L]
            rec += 1
        if step == nsteps:
            break
        if integrator == 0:
            euler_step(q, v, a, dt)
        elif not rk4_step(t, dt, q, v, base, system, mem, ws, with_contact):
            return ERR_NONFINITE, step
    return ERR_OK, nsteps


@njit(cache=True)
def postprocess(out, tree, ws, pt_body, pt_local, react_body, pos, acc, ang, react):
    """For every recorded sample: point positions/accelerations (world, sled frame), body
    angles, and the joint loads (force of parent on child at the hinge, and moment about
    the hinge) at the hinges of the bodies in react_body."""
    parent = tree.parent
    mass = tree.mass
    inertia = tree.inertia
    ns = out.q.shape[0]
    nb = parent.size
    npt = pt_body.size
    nr = react_body.size
    o = ws.o
    th = ws.th
    om = ws.om
    al = ws.al
    ao = ws.ao
    ac = ws.ac
    cc = ws.c
    ins = np.zeros(nb, dtype=np.bool_)
    for s in range(ns):
        kinematics(out.q[s], out.v[s], out.a[s], tree, ws, True)
        for b in range(nb):
            ang[s, b] = th[b]
        for k in range(npt):
            b = pt_body[k]
            cb = np.cos(th[b])
            sb = np.sin(th[b])
            rx = cb * pt_local[k, 0] - sb * pt_local[k, 1]
            rh = sb * pt_local[k, 0] + cb * pt_local[k, 1]
            pos[s, k, 0] = o[b, 0] + rx
            pos[s, k, 1] = o[b, 1] + rh
            acc[s, k, 0] = ao[b, 0] - al[b] * rh - om[b] * om[b] * rx
            acc[s, k, 1] = ao[b, 1] + al[b] * rx - om[b] * om[b] * rh
        for r in range(nr):
            j = react_body[r]
            # subtree of j: bodies i >= j whose ancestor chain reaches j
            fx = 0.0
            fh = 0.0
            mm = 0.0
            for i in range(nb):
                ins[i] = False
            ins[j] = True
            for i in range(j + 1, nb):
                if parent[i] >= 0 and ins[parent[i]]:
                    ins[i] = True
            for i in range(j, nb):
                if not ins[i]:
                    continue
                gx = mass[i] * ac[i, 0] - out.F[s, i, 0]
                gh = mass[i] * ac[i, 1] - out.F[s, i, 1]
                fx += gx
                fh += gh
                mm += (cc[i, 0] - o[j, 0]) * gh - (cc[i, 1] - o[j, 1]) * gx + inertia[i] * al[i] - out.T[s, i]
            react[s, r, 0] = fx
            react[s, r, 1] = fh
            react[s, r, 2] = mm


@njit(cache=True)
def mechanical_energy(q, v, g, tree, joints, ws, jm):
    """Kinetic + gravitational + joint-spring (+ tone) energy [J] (for invariant tests);
    jm = joint-law memory (Memory.jm)."""
    kinematics(q, v, q, tree, ws, False)
    mass = tree.mass
    inertia = tree.inertia
    jl = joints.p
    nb = tree.parent.size
    vc = ws.vc
    om = ws.om
    c = ws.c
    e = 0.0
    for b in range(nb):
        e += 0.5 * mass[b] * (vc[b, 0] ** 2 + vc[b, 1] ** 2) + 0.5 * inertia[b] * om[b] ** 2
        e += mass[b] * g * c[b, 1]
        if b > 0:
            x = q[b + 2] - jl[b, JL_QREF]
            code = joints.code[b]
            if code < N_BUILTIN_JOINT:
                e += joint_energy(code, x, jl, b, jm[b])
            else:
                e += _plugin_energy(joints, b, x, jm)
            e -= jl[b, JL_TONE] * x
    return e
