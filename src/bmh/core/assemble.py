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

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from bmh.core import dynamics as dyn
from bmh.errors import SimulationError
from bmh.laws import JOINT_LAWS
from bmh.model.spec import EnvironmentSpec, ModelSpec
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


@dataclass
class CoreModel:
    """Arrays of one (occupant, environment) case, ready for the compiled core.

    The arrays travel to the core as the bundles ``tree``, ``joints`` and ``contacts``
    (NamedTuples of :mod:`bmh.core.dynamics`); the attributes ``parent``, ``jl``,
    ``pr_body``... are views of the same arrays (writing into them changes the case).
    """

    model: ModelSpec
    env: EnvironmentSpec
    body_names: list[str]
    tree: dyn.Tree
    joints: dyn.Joints
    contacts: dyn.Contacts
    origin_ref: np.ndarray  # reference-posture origin of each body frame (world)
    pair_names: list[tuple[str, str]]
    tab_dt: float
    tab_a: np.ndarray
    g: float = G0
    q0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mem_p0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mem_d0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mem_u0: np.ndarray = field(default_factory=lambda: np.zeros(0))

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

    def local(self, body: str, point_xh: tuple[float, float]) -> np.ndarray:
        b = self.body_names.index(body)
        return np.asarray(point_xh) - self.origin_ref[b]

    def workspace(self) -> dyn.Workspace:
        return dyn.make_workspace(self.tree.parent.size, self.contacts.body.size)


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


def build(model: ModelSpec, env: EnvironmentSpec, *, pulse_scale: float = 1.0) -> CoreModel:
    """Arrays for the core; the initial state is not solved yet (see :func:`equilibrate`)."""
    names = [b.name for b in model.bodies]
    nb = len(names)
    parent = np.full(nb, -1, dtype=np.int64)
    origin = np.zeros((nb, 2))
    jl = np.zeros((nb, dyn.N_JL))
    jcode = np.zeros(nb, dtype=np.int64)
    posture = dict(env.posture)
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
        jl[i, dyn.JL_T1:dyn.JL_T4 + 1] = j.damping_times
        jl[i, dyn.JL_QREF] = posture.get(j.name, 0.0)
    jpos = np.zeros((nb, 2))
    for i in range(1, nb):
        jpos[i] = origin[i] - origin[parent[i]]
    cgl = np.array([np.asarray(b.cg) - origin[i] for i, b in enumerate(model.bodies)])
    mass = np.array([b.mass for b in model.bodies])
    inertia = np.array([b.inertia for b in model.bodies])

    surf = {s.name: s for s in model.surfaces}
    law_names = [lw.name for lw in model.laws]
    plane_names = [p.name for p in env.planes]
    pr = env.pairs
    pr_body = np.array([names.index(surf[s].body) for s, _ in pr], dtype=np.int64)
    pr_a = np.array([np.asarray(surf[s].top) - origin[names.index(surf[s].body)] for s, _ in pr]).reshape(-1, 2)
    pr_b = np.array([np.asarray(surf[s].bottom) - origin[names.index(surf[s].body)] for s, _ in pr]).reshape(-1, 2)
    pr_w = np.array([surf[s].breadth for s, _ in pr], dtype=float)
    pr_law = np.array([law_names.index(surf[s].law) for s, _ in pr], dtype=np.int64)
    pr_plane = np.array([plane_names.index(p) for _, p in pr], dtype=np.int64)
    pl_pt = np.array([p.point for p in env.planes], dtype=float).reshape(-1, 2)
    pl_n = np.array([[np.cos(p.normal_angle), np.sin(p.normal_angle)] for p in env.planes]).reshape(-1, 2)
    law = np.array([[lw.loading_linear, lw.loading_quadratic, lw.unloading_ratio, lw.unloading_offset,
                     lw.hysteresis_slope, lw.damping, lw.friction, lw.friction_velocity,
                     lw.friction_stick_length] for lw in model.laws]).reshape(-1, dyn.N_CL)
    tab_a = pulse_table(env, pulse_scale)
    tree = dyn.Tree(parent, jpos, cgl, mass, inertia)
    joints = dyn.Joints(jcode, jl)
    contacts = dyn.Contacts(pr_body, pr_a, pr_b, pr_w, pr_law, pr_plane, pl_pt, pl_n, law)
    return CoreModel(model, env, names, tree, joints, contacts, origin, list(pr), PULSE_TABLE_DT, tab_a)


def fresh_memory(cm: CoreModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contact memory of a first touch: pressures on their loading curves, friction
    anchors taken at the current position (no tangential preload)."""
    npr = cm.pr_body.size
    return np.full((npr, 2), 1e300), np.zeros((npr, 2)), np.full(npr, np.nan)


def generalized_forces(cm: CoreModel, q: np.ndarray, v: np.ndarray, t: float = 0.0, *,
                       a_sled: float = 0.0, mem_p=None, mem_d=None, mem_u=None, commit=False,
                       with_contact=True) -> dict[str, np.ndarray]:
    """Evaluate M, Q, D and the contact and body forces at one state (Python access)."""
    ws = cm.workspace()
    fp, fd, fu = fresh_memory(cm)
    mem = dyn.Memory(fp if mem_p is None else mem_p, fd if mem_d is None else mem_d,
                     fu if mem_u is None else mem_u)
    dyn.assemble(t, np.asarray(q, dtype=float), np.asarray(v, dtype=float), a_sled, cm.g, cm.tree,
                 cm.joints, cm.contacts, mem, commit, ws, with_contact)
    return ws._asdict()


def equilibrate(cm: CoreModel, x0: np.ndarray | None = None) -> CoreModel:
    """Solve the initial static equilibrium and the joint tone; sets q0 and the memory.

    ``x0``: a root pose (x, h, theta) to try first (e.g. the solution of a nearby case).
    """
    n = cm.ndof
    q = np.zeros(n)
    for i in range(1, cm.parent.size):
        q[i + 2] = cm.jl[i, dyn.JL_QREF]
    cm.jl[:, dyn.JL_TONE] = 0.0
    v = np.zeros(n)
    mass = cm.mass.sum()
    scale = np.array([mass * cm.g, mass * cm.g, mass * cm.g * 0.3])
    # friction anchors at the placement pose (root at the reference position): settling
    # into equilibrium loads the friction "bristles" like sitting down does
    _, _, anchors = fresh_memory(cm)
    generalized_forces(cm, q, v, mem_u=anchors, commit=True)

    def residual(x):
        qq = q.copy()
        qq[:3] = x
        return generalized_forces(cm, qq, v, mem_u=anchors.copy())["Q"][:3] / scale

    # Powell's hybrid method from a few placements (the contact set changes with the pose,
    # so one start can stall at a kink); a least-squares solve as the last resort
    settle = np.array(EQUILIBRIUM_MAX_SETTLE)

    def solved(x, res):  # judged by the residual (hybr may say "not converged" at 1e-15)
        return np.max(np.abs(res)) <= 1e-9

    x = np.zeros(3)
    res = residual(x)
    why, far = "", None
    starts = EQUILIBRIUM_STARTS if x0 is None else (tuple(np.asarray(x0, dtype=float)), *EQUILIBRIUM_STARTS)
    for start in starts:
        sol = optimize.root(residual, np.array(start), method="hybr", options={"xtol": 1e-13})
        x, res = sol.x, residual(sol.x)
        why = " ".join(str(sol.message).split())
        if solved(x, res):
            if np.all(np.abs(x) <= settle):
                break
            far = x.copy()
    else:
        sol = optimize.least_squares(residual, np.zeros(3), bounds=(-settle, settle),
                                     xtol=1e-15, ftol=1e-15, gtol=1e-15)
        x, res = sol.x, residual(sol.x)
        why = " ".join(str(sol.message).split())
    if not solved(x, res):
        extra = ""
        if far is not None:
            extra = (f"; the only balance found is {far[0] * 1e3:.0f} mm / {far[1] * 1e3:.0f} mm / "
                     f"{np.degrees(far[2]):.0f} deg (x / up / rotation) away from the reference "
                     f"placement, beyond the {settle[0] * 1e3:.0f} mm / {np.degrees(settle[2]):.0f} deg "
                     "a seated occupant settles")
        raise SimulationError(
            "initial equilibrium on the seat not found "
            f"(residual {np.max(np.abs(res)):.3g} of body weight: {why}{extra}); "
            "check the seat planes and contact surfaces of the environment"
        )
    q[:3] = x
    mem_p, mem_d, _ = fresh_memory(cm)
    mem_u = anchors.copy()
    w = generalized_forces(cm, q, v, mem_p=mem_p, mem_d=mem_d, mem_u=mem_u, commit=True)
    if not np.any(w["cn"] > 0):
        raise SimulationError("initial equilibrium: the occupant touches no seat surface")
    # tone: joint torque that holds the posture (Q of the joints with no spring deflection)
    cm.jl[:, dyn.JL_TONE] = 0.0
    cm.jl[1:, dyn.JL_TONE] = -w["Q"][3:]
    cm.q0 = q
    cm.mem_p0 = mem_p
    cm.mem_d0 = mem_d
    cm.mem_u0 = mem_u
    return cm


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
    nsteps = int(round(duration / dt))
    out_every = int(round(output_interval / dt))
    nout = nsteps // out_every + 1
    n = cm.ndof
    nb = cm.parent.size
    npr = cm.pr_body.size
    q0 = cm.q0 if q0 is None else q0
    v0 = np.zeros(n) if v0 is None else v0
    out = dyn.make_output(nout, n, nb, npr)
    fp, fd, fu = fresh_memory(cm)
    mem = dyn.Memory(cm.mem_p0.copy() if cm.mem_p0.size else fp,
                     cm.mem_d0.copy() if cm.mem_d0.size else fd,
                     cm.mem_u0.copy() if cm.mem_u0.size else fu)
    code, step = dyn.simulate(
        np.asarray(q0, dtype=float), np.asarray(v0, dtype=float), 0.0, dt, nsteps, out_every,
        INTEGRATOR_CODES[integrator], cm.tab_dt, cm.tab_a, cm.g, cm.tree, cm.joints, cm.contacts,
        mem, cm.workspace(), with_contact, out,
    )
    if code != dyn.ERR_OK:
        what = "a non-finite state" if code == dyn.ERR_NONFINITE else "a runaway state"
        raise SimulationError(
            f"numerical failure: {what} at t = {step * dt * 1e3:.4g} ms (dt = {dt * 1e3:.4g} ms, "
            f"integrator {integrator}); try a smaller --dt or check the parameters"
        )
    a_sled = np.array([dyn.pulse_accel(t, cm.tab_dt, cm.tab_a) for t in out.t])
    return RawResult(cm, out.t, out.q, out.v, out.a, out.F, out.T, out.cn, out.cf, out.cx, a_sled)
