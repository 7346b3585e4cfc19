"""Planar recursive multibody dynamics of a tree of hinges on a 3-DOF floating root.

Everything here is compiled with Numba and works on plain arrays built by
:mod:`bmh.core.assemble`. Coordinates are internal ``(x, h)`` = (forward, up), angles
counter-clockwise in that plane = positive SAE rotation about y (docs/conventions.md).

Generalised coordinates ``q = [x_root, h_root, theta_root, q_1 .. q_{nb-1}]``: the root
body's frame origin and angle, then one relative angle per hinge (child minus parent). Body
``b >= 1`` hangs on hinge ``b`` (DOF ``b + 2``) and has a larger index than its parent.
All body frames have angle 0 in the reference posture, so body-fixed coordinates are the
reference coordinates minus the body's origin (its parent hinge centre).

Equations of motion ``M(q) qdd = Q(q, qd, t)``:
- kinematics forward (positions, velocities, the velocity-product accelerations
  ``beta = -sum omega_k^2 d_k`` of each body origin and CG);
- external forces per body (field ``-m a_sled`` + gravity, contacts), joint torques;
- one backward pass accumulating subtree force/moment (generalised forces) and the
  composite mass, first moment and second moment (mass matrix, CRBA form:
  ``M_jk = J_j + (P_j - m_j o_j).(o_j - o_k)`` for ``k`` an ancestor of ``j``);
- a dense Cholesky solve (n = 19: a hand-written loop avoids LAPACK call overhead).

Joint damping is returned separately as a diagonal ``D`` so that the integrator can treat
it implicitly (semi-implicit Euler with implicit damping: ``(M + dt D) a = Q - D v``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bmh.laws import contact_pressure_static, damping_coefficient, joint_static_torque

# column layout of the joint-law table jl[nb, :]
JL_K, JL_LO, JL_HI, JL_KEND, JL_KHARD, JL_CA, JL_CB, JL_CC, JL_T1, JL_T2, JL_T3, JL_T4, JL_QREF, JL_TONE = range(14)
N_JL = 14
# column layout of the contact-law table law[nl, :]
CL_KL, CL_KQ, CL_UR, CL_UO, CL_KH, CL_C, CL_MU, CL_V0, CL_DS = range(9)
N_CL = 9

ERR_OK = 0
ERR_NONFINITE = 1
ERR_RUNAWAY = 2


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
def forward_kinematics(q, v, parent, jpos, cgl, o, th, om, vo, beta, c, vc, betac):
    """Positions, velocities and velocity-product accelerations of all bodies (world)."""
    nb = parent.size
    o[0, 0] = q[0]
    o[0, 1] = q[1]
    th[0] = q[2]
    om[0] = v[2]
    vo[0, 0] = v[0]
    vo[0, 1] = v[1]
    beta[0, 0] = 0.0
    beta[0, 1] = 0.0
    for b in range(nb):
        if b > 0:
            p = parent[b]
            cp = np.cos(th[p])
            sp = np.sin(th[p])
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
        cb = np.cos(th[b])
        sb = np.sin(th[b])
        sx = cb * cgl[b, 0] - sb * cgl[b, 1]
        sh = sb * cgl[b, 0] + cb * cgl[b, 1]
        c[b, 0] = o[b, 0] + sx
        c[b, 1] = o[b, 1] + sh
        vc[b, 0] = vo[b, 0] - om[b] * sh
        vc[b, 1] = vo[b, 1] + om[b] * sx
        w2 = om[b] * om[b]
        betac[b, 0] = beta[b, 0] - w2 * sx
        betac[b, 1] = beta[b, 1] - w2 * sh


@njit(cache=True)
def contact_forces(
    q, v, o, th, om, vo, c, pr_body, pr_a, pr_b, pr_w, pr_law, pr_plane, pl_pt, pl_n, law,
    mem_p, mem_d, mem_u, commit, F, T, out_n, out_f, out_x
):
    """Add the contact forces of all (surface, plane) pairs to F (force) and T (moment
    about the CG) and report the normal force, friction force and application point.

    Friction is elastic-plastic (a "bristle"): the tangential position u of the surface's
    midpoint along the plane is tied to an anchor mem_u by a spring that reaches the
    Coulomb limit mu*N at a deflection of the stick length ds, plus a viscous term
    mu*N*v/v0; the total is limited to mu*N. On commit the anchor is dragged along when the
    deflection exceeds ds (sliding) and follows u while the pair is out of contact. This
    gives static friction at rest (the occupant can sit on a flat pan), unlike a purely
    velocity-regularised law."""
    npairs = pr_body.size
    for k in range(npairs):
        b = pr_body[k]
        pl = pr_plane[k]
        li = pr_law[k]
        nx = pl_n[pl, 0]
        nh = pl_n[pl, 1]
        cb = np.cos(th[b])
        sb = np.sin(th[b])
        # edge positions and velocities (world)
        ax = cb * pr_a[k, 0] - sb * pr_a[k, 1]
        ah = sb * pr_a[k, 0] + cb * pr_a[k, 1]
        bx = cb * pr_b[k, 0] - sb * pr_b[k, 1]
        bh = sb * pr_b[k, 0] + cb * pr_b[k, 1]
        Ax = o[b, 0] + ax
        Ah = o[b, 1] + ah
        Bx = o[b, 0] + bx
        Bh = o[b, 1] + bh
        vAx = vo[b, 0] - om[b] * ah
        vAh = vo[b, 1] + om[b] * ax
        vBx = vo[b, 0] - om[b] * bh
        vBh = vo[b, 1] + om[b] * bx
        dA = (pl_pt[pl, 0] - Ax) * nx + (pl_pt[pl, 1] - Ah) * nh
        dB = (pl_pt[pl, 0] - Bx) * nx + (pl_pt[pl, 1] - Bh) * nh
        ddA = -(vAx * nx + vAh * nh)
        ddB = -(vBx * nx + vBh * nh)
        kl = law[li, CL_KL]
        kq = law[li, CL_KQ]
        ur = law[li, CL_UR]
        uo = law[li, CL_UO]
        kh = law[li, CL_KH]
        cd = law[li, CL_C]
        pA = contact_pressure_static(dA, mem_p[k, 0], mem_d[k, 0], kl, kq, ur, uo, kh)
        pB = contact_pressure_static(dB, mem_p[k, 1], mem_d[k, 1], kl, kq, ur, uo, kh)
        if commit:
            mem_p[k, 0] = pA
            mem_p[k, 1] = pB
            mem_d[k, 0] = dA
            mem_d[k, 1] = dB
        out_n[k] = 0.0
        out_f[k] = 0.0
        if dA <= 0.0 and dB <= 0.0:
            out_x[k, 0] = 0.5 * (Ax + Bx)
            out_x[k, 1] = 0.5 * (Ah + Bh)
            if commit:
                mem_u[k] = -(out_x[k, 0] - pl_pt[pl, 0]) * nh + (out_x[k, 1] - pl_pt[pl, 1]) * nx
            continue
        if dA > 0.0:
            pA += cd * ddA
            if pA < 0.0:
                pA = 0.0
        if dB > 0.0:
            pB += cd * ddB
            if pB < 0.0:
                pB = 0.0
        L = np.sqrt((Bx - Ax) ** 2 + (Bh - Ah) ** 2)
        w = pr_w[k]
        if dA > 0.0 and dB > 0.0:
            N = w * L * 0.5 * (pA + pB)
            s = 0.5
            if pA + pB > 0.0:
                s = (pA + 2.0 * pB) / (3.0 * (pA + pB))
        elif dA > 0.0:
            f = dA / (dA - dB)
            N = w * f * L * 0.5 * pA
            s = f / 3.0
        else:
            f = dB / (dB - dA)
            N = w * f * L * 0.5 * pB
            s = 1.0 - f / 3.0
        Xx = Ax + s * (Bx - Ax)
        Xh = Ah + s * (Bh - Ah)
        out_x[k, 0] = Xx
        out_x[k, 1] = Xh
        if N <= 0.0:
            if commit:
                mem_u[k] = -(0.5 * (Ax + Bx) - pl_pt[pl, 0]) * nh + (0.5 * (Ah + Bh) - pl_pt[pl, 1]) * nx
            continue
        # friction at the application point, along the plane tangent t = (-nh, nx)
        mx = 0.5 * (Ax + Bx)
        mh = 0.5 * (Ah + Bh)
        u = -(mx - pl_pt[pl, 0]) * nh + (mh - pl_pt[pl, 1]) * nx
        vXx = vo[b, 0] - om[b] * (Xh - o[b, 1])
        vXh = vo[b, 1] + om[b] * (Xx - o[b, 0])
        vt = -vXx * nh + vXh * nx
        fmax = law[li, CL_MU] * N
        ua = mem_u[k]
        if np.isnan(ua):
            ua = u
        ds = law[li, CL_DS]
        Ff = -fmax * ((u - ua) / ds + vt / law[li, CL_V0])
        if Ff > fmax:
            Ff = fmax
        elif Ff < -fmax:
            Ff = -fmax
        if commit:
            if np.isnan(mem_u[k]):
                mem_u[k] = u
            elif u - ua > ds:
                mem_u[k] = u - ds
            elif u - ua < -ds:
                mem_u[k] = u + ds
        fx = N * nx - Ff * nh
        fh = N * nh + Ff * nx
        F[b, 0] += fx
        F[b, 1] += fh
        T[b] += (Xx - c[b, 0]) * fh - (Xh - c[b, 1]) * fx
        out_n[k] = N
        out_f[k] = Ff


@njit(cache=True)
def assemble(
    t, q, v, a_sled, g, parent, jpos, cgl, mass, inertia, jl,
    pr_body, pr_a, pr_b, pr_w, pr_law, pr_plane, pl_pt, pl_n, law, mem_p, mem_d, mem_u, commit,
    ws_o, ws_th, ws_om, ws_vo, ws_beta, ws_c, ws_vc, ws_betac, F, T, fs, ms, cm, cp, ck,
    M, Q, D, out_n, out_f, out_x, with_contact
):
    """Fill M, Q (without joint damping) and D (diagonal joint damping) at (t, q, v).

    F, T receive the external force at each CG and the external moment on each body
    (field, gravity, contacts) -- the post-processing uses them for joint loads.
    """
    nb = parent.size
    n = nb + 2
    forward_kinematics(q, v, parent, jpos, cgl, ws_o, ws_th, ws_om, ws_vo, ws_beta, ws_c, ws_vc, ws_betac)
    for b in range(nb):
        F[b, 0] = -mass[b] * a_sled
        F[b, 1] = -mass[b] * g
        T[b] = 0.0
    if with_contact:
        contact_forces(
            q, v, ws_o, ws_th, ws_om, ws_vo, ws_c, pr_body, pr_a, pr_b, pr_w, pr_law, pr_plane,
            pl_pt, pl_n, law, mem_p, mem_d, mem_u, commit, F, T, out_n, out_f, out_x,
        )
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
        tau = -joint_static_torque(e, jl[b, JL_K], jl[b, JL_LO], jl[b, JL_HI], jl[b, JL_KEND], jl[b, JL_KHARD])
        tau += jl[b, JL_TONE]
        Q[i] = ms[b] - (ox * fs[b, 1] - oh * fs[b, 0]) + tau
        D[i] = damping_coefficient(t, jl[b, JL_CA], jl[b, JL_CB], jl[b, JL_CC], jl[b, JL_T1], jl[b, JL_T2], jl[b, JL_T3], jl[b, JL_T4])
        Jb = ck[b] - 2.0 * (ox * cp[b, 0] + oh * cp[b, 1]) + cm[b] * (ox * ox + oh * oh)
        M[i, i] = Jb
        px = cp[b, 0] - cm[b] * ox
        ph = cp[b, 1] - cm[b] * oh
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


@njit(cache=True)
def simulate(
    q0, v0, t0, dt, nsteps, out_every, integrator, tab_dt, tab_a, g,
    parent, jpos, cgl, mass, inertia, jl,
    pr_body, pr_a, pr_b, pr_w, pr_law, pr_plane, pl_pt, pl_n, law, mem_p, mem_d, mem_u, with_contact,
    out_q, out_v, out_a, out_F, out_T, out_n, out_f, out_x, out_t
):
    """Integrate from (q0, v0) for nsteps steps of dt; record every out_every steps.

    integrator 0: semi-implicit Euler with implicit joint damping (one force evaluation
    per step): (M + dt D) a = Q - D v;  v += dt a;  q += dt v.
    integrator 1: classical RK4 with the joint damping explicit; the contact hysteresis
    memory is committed at each step start only (the other stages evaluate from it).

    Returns (error code, step of the error). The recorded acceleration of a sample is the
    one the integrator used for the step starting there.
    """
    nb = parent.size
    n = nb + 2
    npairs = pr_body.size
    q = q0.copy()
    v = v0.copy()
    ws_o = np.zeros((nb, 2))
    ws_th = np.zeros(nb)
    ws_om = np.zeros(nb)
    ws_vo = np.zeros((nb, 2))
    ws_beta = np.zeros((nb, 2))
    ws_c = np.zeros((nb, 2))
    ws_vc = np.zeros((nb, 2))
    ws_betac = np.zeros((nb, 2))
    F = np.zeros((nb, 2))
    T = np.zeros(nb)
    fs = np.zeros((nb, 2))
    ms = np.zeros(nb)
    cm = np.zeros(nb)
    cp = np.zeros((nb, 2))
    ck = np.zeros(nb)
    M = np.zeros((n, n))
    Q = np.zeros(n)
    D = np.zeros(n)
    a = np.zeros(n)
    rhs = np.zeros(n)
    cn = np.zeros(npairs)
    cf = np.zeros(npairs)
    cx = np.zeros((npairs, 2))
    # RK4 stage storage
    kq = np.zeros((4, n))
    kv = np.zeros((4, n))
    qs = np.zeros(n)
    vs = np.zeros(n)
    rec = 0
    for step in range(nsteps + 1):
        t = t0 + step * dt
        a_sled = pulse_accel(t, tab_dt, tab_a)
        assemble(t, q, v, a_sled, g, parent, jpos, cgl, mass, inertia, jl,
                 pr_body, pr_a, pr_b, pr_w, pr_law, pr_plane, pl_pt, pl_n, law, mem_p, mem_d, mem_u, True,
                 ws_o, ws_th, ws_om, ws_vo, ws_beta, ws_c, ws_vc, ws_betac, F, T, fs, ms, cm, cp, ck,
                 M, Q, D, cn, cf, cx, with_contact)
        if integrator == 0:
            for i in range(n):
                M[i, i] += dt * D[i]
                rhs[i] = Q[i] - D[i] * v[i]
        else:
            for i in range(n):
                rhs[i] = Q[i] - D[i] * v[i]
        if not cholesky_solve(M, rhs, a, n):
            return ERR_NONFINITE, step
        for i in range(n):
            if not np.isfinite(a[i]) or not np.isfinite(q[i]) or not np.isfinite(v[i]):
                return ERR_NONFINITE, step
        if np.abs(q[0]) > 10.0 or np.abs(q[1]) > 10.0 or np.abs(v[2]) > 1e3:
            return ERR_RUNAWAY, step
        if step % out_every == 0:
            out_t[rec] = t
            for i in range(n):
                out_q[rec, i] = q[i]
                out_v[rec, i] = v[i]
                out_a[rec, i] = a[i]
            for b in range(nb):
                out_F[rec, b, 0] = F[b, 0]
                out_F[rec, b, 1] = F[b, 1]
                out_T[rec, b] = T[b]
            for k in range(npairs):
                out_n[rec, k] = cn[k]
                out_f[rec, k] = cf[k]
                out_x[rec, k, 0] = cx[k, 0]
                out_x[rec, k, 1] = cx[k, 1]
            rec += 1
        if step == nsteps:
            break
        if integrator == 0:
            for i in range(n):
                v[i] += dt * a[i]
                q[i] += dt * v[i]
        else:
            for i in range(n):
                kq[0, i] = v[i]
                kv[0, i] = a[i]
            for s in range(1, 4):
                h = 0.5 * dt if s < 3 else dt
                ts = t + h
                for i in range(n):
                    qs[i] = q[i] + h * kq[s - 1, i]
                    vs[i] = v[i] + h * kv[s - 1, i]
                assemble(ts, qs, vs, pulse_accel(ts, tab_dt, tab_a), g, parent, jpos, cgl, mass, inertia, jl,
                         pr_body, pr_a, pr_b, pr_w, pr_law, pr_plane, pl_pt, pl_n, law, mem_p, mem_d, mem_u, False,
                         ws_o, ws_th, ws_om, ws_vo, ws_beta, ws_c, ws_vc, ws_betac, F, T, fs, ms, cm, cp, ck,
                         M, Q, D, cn, cf, cx, with_contact)
                for i in range(n):
                    rhs[i] = Q[i] - D[i] * vs[i]
                if not cholesky_solve(M, rhs, a, n):
                    return ERR_NONFINITE, step
                for i in range(n):
                    kq[s, i] = vs[i]
                    kv[s, i] = a[i]
            for i in range(n):
                q[i] += dt / 6.0 * (kq[0, i] + 2.0 * kq[1, i] + 2.0 * kq[2, i] + kq[3, i])
                v[i] += dt / 6.0 * (kv[0, i] + 2.0 * kv[1, i] + 2.0 * kv[2, i] + kv[3, i])
    return ERR_OK, nsteps


@njit(cache=True)
def body_accelerations(q, v, a, parent, jpos, cgl, o, th, om, al, ao):
    """Body origins o, angles th, angular velocities om and accelerations al, and origin
    accelerations ao (world, relative to the sled frame) for one state."""
    nb = parent.size
    o[0, 0] = q[0]
    o[0, 1] = q[1]
    th[0] = q[2]
    om[0] = v[2]
    al[0] = a[2]
    ao[0, 0] = a[0]
    ao[0, 1] = a[1]
    for b in range(1, nb):
        p = parent[b]
        cpp = np.cos(th[p])
        spp = np.sin(th[p])
        rx = cpp * jpos[b, 0] - spp * jpos[b, 1]
        rh = spp * jpos[b, 0] + cpp * jpos[b, 1]
        o[b, 0] = o[p, 0] + rx
        o[b, 1] = o[p, 1] + rh
        th[b] = th[p] + q[b + 2]
        om[b] = om[p] + v[b + 2]
        al[b] = al[p] + a[b + 2]
        ao[b, 0] = ao[p, 0] - al[p] * rh - om[p] * om[p] * rx
        ao[b, 1] = ao[p, 1] + al[p] * rx - om[p] * om[p] * rh


@njit(cache=True)
def postprocess(
    out_q, out_v, out_a, out_F, out_T, parent, jpos, cgl, mass, inertia,
    pt_body, pt_local, react_body, pos, acc, ang, react
):
    """For every recorded sample: point positions/accelerations (world, sled frame), body
    angles, and the joint loads (force of parent on child at the hinge, and moment about
    the hinge) at the hinges of the bodies in react_body."""
    ns = out_q.shape[0]
    nb = parent.size
    npt = pt_body.size
    nr = react_body.size
    o = np.zeros((nb, 2))
    th = np.zeros(nb)
    om = np.zeros(nb)
    al = np.zeros(nb)
    ao = np.zeros((nb, 2))
    ac = np.zeros((nb, 2))
    cc = np.zeros((nb, 2))
    ins = np.zeros(nb, dtype=np.bool_)
    for s in range(ns):
        body_accelerations(out_q[s], out_v[s], out_a[s], parent, jpos, cgl, o, th, om, al, ao)
        for b in range(nb):
            ang[s, b] = th[b]
            cb = np.cos(th[b])
            sb = np.sin(th[b])
            rx = cb * cgl[b, 0] - sb * cgl[b, 1]
            rh = sb * cgl[b, 0] + cb * cgl[b, 1]
            cc[b, 0] = o[b, 0] + rx
            cc[b, 1] = o[b, 1] + rh
            ac[b, 0] = ao[b, 0] - al[b] * rh - om[b] * om[b] * rx
            ac[b, 1] = ao[b, 1] + al[b] * rx - om[b] * om[b] * rh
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
                if ins[parent[i]]:
                    ins[i] = True
            for i in range(j, nb):
                if not ins[i]:
                    continue
                gx = mass[i] * ac[i, 0] - out_F[s, i, 0]
                gh = mass[i] * ac[i, 1] - out_F[s, i, 1]
                fx += gx
                fh += gh
                mm += (cc[i, 0] - o[j, 0]) * gh - (cc[i, 1] - o[j, 1]) * gx + inertia[i] * al[i] - out_T[s, i]
            react[s, r, 0] = fx
            react[s, r, 1] = fh
            react[s, r, 2] = mm


@njit(cache=True)
def mechanical_energy(q, v, g, parent, jpos, cgl, mass, inertia, jl):
    """Kinetic + gravitational + joint-spring (+ tone) energy [J] (for invariant tests)."""
    nb = parent.size
    o = np.zeros((nb, 2))
    th = np.zeros(nb)
    om = np.zeros(nb)
    vo = np.zeros((nb, 2))
    beta = np.zeros((nb, 2))
    c = np.zeros((nb, 2))
    vc = np.zeros((nb, 2))
    betac = np.zeros((nb, 2))
    forward_kinematics(q, v, parent, jpos, cgl, o, th, om, vo, beta, c, vc, betac)
    e = 0.0
    for b in range(nb):
        e += 0.5 * mass[b] * (vc[b, 0] ** 2 + vc[b, 1] ** 2) + 0.5 * inertia[b] * om[b] ** 2
        e += mass[b] * g * c[b, 1]
        if b > 0:
            x = q[b + 2] - jl[b, JL_QREF]
            k = jl[b, JL_K]
            lo = jl[b, JL_LO]
            hi = jl[b, JL_HI]
            if x > hi:
                y = x - hi
                e += 0.5 * k * hi * hi + k * hi * y + 0.5 * jl[b, JL_KEND] * y * y + jl[b, JL_KHARD] * y ** 3 / 3.0
            elif x < lo:
                y = x - lo
                e += 0.5 * k * lo * lo + k * lo * y + 0.5 * jl[b, JL_KEND] * y * y - jl[b, JL_KHARD] * y ** 3 / 3.0
            else:
                e += 0.5 * k * x * x
            e -= jl[b, JL_TONE] * x
    return e
