"""Force laws of the BMH model: pure, documented functions (compiled with Numba).

Units SI; angles in rad; signs per docs/conventions.md (joint deflection + = extension).
These are the laws the dynamics core evaluates inside its compiled loop; they are also
callable from Python (scalars) for plots, tests and reports. Each law is one pure
``@njit`` function of scalars; where the energy test needs it, its potential is next to it.

Joint laws
    :func:`joint_static_torque` (+ :func:`joint_potential`) -- torso, neck and limb joints:
    linear inside the range of motion, end stop beyond it (seed paper §3.2-3.3, Table 3,
    Table 5, Fig. 9). :func:`damping_coefficient` -- time-varying joint damping c(t) with
    the parameters A, B, C, t1..t4 of the seed paper's Fig. 8.
Contact laws
    :func:`contact_pressure_static` -- penetration-pressure function with hysteresis of the
    back contact surfaces (§3.3, Fig. 7); :func:`contact_pressure_damped` -- its pressure
    rate (damping) term; :func:`edge_pair_force` -- integration of the pressure over a
    (partially) penetrating surface segment; :func:`friction_force` and
    :func:`friction_anchor` -- the elastic-plastic Coulomb friction law.

Registry
    :data:`JOINT_LAWS` and :data:`CONTACT_LAWS` map the law name written in a TOML file
    (``law = "..."``; a default applies when it is absent) to a :class:`LawEntry`: its
    code in the compiled core, its function and the schema of its parameters (key ->
    (dimension, shape, check), see :mod:`bmh.model.load`). A joint law is added by
    :func:`register_joint_law` -- one function (torque; memory and energy optional) and
    its parameter schema, nothing else: the loader, the core assembly, the scaler and the
    case pipeline read the registry, and the core calls the law through a function pointer
    (:func:`plugin_call`) in a case that uses it. The built-in laws keep direct calls in
    their dispatchers (:func:`joint_torque`), the fast path of every shipped model. A contact
    (tissue or foam) law is added the same way by :func:`register_contact_law` (a pressure
    function of the deflection and the law's memory); the built-in contact laws are the
    Fig. 7 hysteresis law and ``measured_curve`` (a measured force-deflection curve pair,
    :func:`curve_pressure_and_slope`). A case whose contact laws are all the Fig. 7 law
    compiles the original dispatch with no law code at all (bmh.core.dynamics). Hinge laws
    (:data:`HINGE_LAWS`): ``recliner`` and ``recliner_curve`` (a measured moment-rotation
    curve, :func:`recliner_curve_moment`), and ``active_head_restraint`` (a prescribed angle,
    :func:`ahr_target`, made from ``[head_restraint.active]`` only).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types
from numba.core.errors import NumbaExperimentalFeatureWarning

# --------------------------------------------------------------------------- joints


@njit(cache=True)
def joint_static_torque(e, k, lo, hi, kend, khard):
    r"""Static resisting torque of a joint [N m].

    .. math::
        \tau(e) = k e \quad (lo \le e \le hi), \qquad
        \tau(e) = k\,hi + k_{end} x + k_{hard} x^2, \; x = e - hi \quad (e > hi)

    and symmetrically below ``lo`` (``x = e - lo < 0``, ``-k_hard x^2``). The torque acting
    on the child body is ``-tau``.

    Parameters
    ----------
    e : float
        Deflection from the initial posture [rad] (+ = child rearward / extension).
    k : float
        In-ROM stiffness [N m/rad].
    lo, hi : float
        ROM bounds, lo <= 0 <= hi [rad].
    kend : float
        End-stop stiffness [N m/rad].
    khard : float
        End-stop hardening [N m/rad^2].

    References
    ----------
    Himmetoglu et al. 2009, §3.2-3.3, Tables 3 and 5, Fig. 9.
    """
    if e > hi:
        x = e - hi
        return k * hi + kend * x + khard * x * x
    if e < lo:
        x = e - lo
        return k * lo + kend * x - khard * x * x
    return k * e


@njit(cache=True)
def joint_potential(e, k, lo, hi, kend, khard):
    """Potential energy [J] of :func:`joint_static_torque` at deflection e [rad]
    (the integral of the torque from 0; same parameters and units)."""
    if e > hi:
        y = e - hi
        return 0.5 * k * hi * hi + k * hi * y + 0.5 * kend * y * y + khard * y ** 3 / 3.0
    elif e < lo:
        y = e - lo
        return 0.5 * k * lo * lo + k * lo * y + 0.5 * kend * y * y - khard * y ** 3 / 3.0
    return 0.5 * k * e * e


@njit(cache=True)
def progressive_limit_torque(e, k, lo, hi, mlo, blo, mhi, bhi):
    r"""Static resisting torque [N m] of the progressive limb law: a linear mid-range term and
    two exponential limit terms of the Anderson & Pandy form (a double exponential; see
    References), shifted so that the torque is zero in the initial posture:

    .. math::
        \tau(e) = k e + M_{hi}\left(e^{B_{hi}(e - hi)} - e^{-B_{hi} hi}\right)
                 - M_{lo}\left(e^{B_{lo}(lo - e)} - e^{B_{lo} lo}\right)

    The upper term reaches its reference moment M_hi (plus the constant) at e = hi and grows
    by the factor e for every 1/B_hi rad beyond; the lower term likewise below lo. There is
    no wall: the stop stiffens smoothly (the stiffness k + M_hi B_hi e^{B_hi(e - hi)} ...),
    so a limb swinging into its limit is slowed over several degrees instead of a fraction
    of one. The torque acting on the child is ``-tau``; damping is the joint's c(t).

    Parameters
    ----------
    e : float
        Deflection from the initial posture [rad] (+ = child rearward, SAE).
    k : float
        Mid-range stiffness [N m/rad].
    lo, hi : float
        Deflections where the lower / upper limit term equals its reference moment [rad]
        (lo < 0 < hi): the joint's range of motion.
    mlo, mhi : float
        Reference moments of the lower / upper limit term [N m] (>= 0).
    blo, bhi : float
        Rates of the lower / upper limit term [1/rad] (> 0).

    References
    ----------
    Anderson F.C., Pandy M.G. (1999), Comput. Methods Biomech. Biomed. Eng. 2(3):201-231
    (passive limit moments tau = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)));
    docs/references.md.
    """
    t = k * e
    if mhi > 0.0:
        t += mhi * (np.exp(bhi * (e - hi)) - np.exp(-bhi * hi))
    if mlo > 0.0:
        t -= mlo * (np.exp(blo * (lo - e)) - np.exp(blo * lo))
    return t


@njit(cache=True)
def progressive_limit_potential(e, k, lo, hi, mlo, blo, mhi, bhi):
    """Potential energy [J] of :func:`progressive_limit_torque` at deflection e [rad] (its
    integral from 0; same parameters and units)."""
    u = 0.5 * k * e * e
    if mhi > 0.0:
        c = np.exp(-bhi * hi)
        u += mhi * ((np.exp(bhi * (e - hi)) - c) / bhi - c * e)
    if mlo > 0.0:
        c = np.exp(blo * lo)
        u += mlo * ((np.exp(blo * (lo - e)) - c) / blo + c * e)
    return u


@njit(cache=True)
def damping_coefficient(t, ca, cb, cc, t1, t2, t3, t4):
    """Time-varying damping coefficient c(t) [N m s/rad] of a joint.

    The seed paper's Fig. 8 is not available as numbers; the form chosen is piecewise
    linear: A until t1, a linear ramp to B at t2, B until t3, a ramp to C at t4, C after.
    Why: three levels and four times are exactly what the named parameters describe,
    "linear damping adequate up to 100 ms" (§3.3) fixes the first plateau, and the shape
    follows the onset-plateau-decay pattern of the EMG responses the paper compares it
    with (refs [6, 31-33]). The damping torque on the child is ``-c(t) * de/dt``.

    Parameters
    ----------
    t : float
        Time [s].
    ca, cb, cc : float
        Damping levels A, B, C [N m s/rad].
    t1, t2, t3, t4 : float
        Times t1 <= t2 <= t3 <= t4 [s].

    References
    ----------
    Himmetoglu et al. 2009, §3.3, Fig. 8.
    """
    if t <= t1:
        return ca
    if t < t2:
        return ca + (cb - ca) * (t - t1) / (t2 - t1)
    if t <= t3:
        return cb
    if t < t4:
        return cb + (cc - cb) * (t - t3) / (t4 - t3)
    return cc


# column layout of a joint-law row (bmh.core.dynamics.Joints.p)
JL_K, JL_LO, JL_HI, JL_KEND, JL_KHARD, JL_CA, JL_CB, JL_CC, JL_T1, JL_T2, JL_T3, JL_T4, JL_QREF, JL_TONE = range(14)
#: a registered (plug-in) joint law's own parameters: columns JL_X0 .. JL_X0 + N_JOINT_X - 1,
#: in the order of its schema (:func:`register_joint_law`)
JL_X0 = 14
N_JOINT_X = 8
#: a measured recliner curve (the ``recliner_curve`` hinge law): its loading and unloading
#: tables in columns JL_TAB0 .. of the row -- loading rotations, loading moments,
#: unloading rotations, unloading moments, N_RECLINER_PTS columns each (the numbers of
#: points in the columns RC_NL, RC_NU)
JL_TAB0 = JL_X0 + N_JOINT_X
N_RECLINER_PTS = 12
N_JL = JL_TAB0 + 4 * N_RECLINER_PTS

JOINT_BMH = 0  # code of the BMH joint law in the compiled core
JOINT_RECLINER = 1  # code of the recliner law
JOINT_RECLINER_CURVE = 2  # code of the measured moment-rotation recliner law
JOINT_AHR = 3  # code of the active head restraint's hinge (prescribed deployment, bmh.core.dynamics)
JOINT_PROGRESSIVE = 4  # code of the progressive (double-exponential) limb law
#: progressive limb law (code JOINT_PROGRESSIVE): linear stiffness in JL_K, the angles where the
#: limit terms reach their reference moments in JL_LO / JL_HI (its ``rom``), and its own columns:
#: the reference moment [N m] and the rate [1/rad] of the lower and of the upper limit term
PL_MLO, PL_BLO, PL_MHI, PL_BHI = JL_X0, JL_X0 + 1, JL_X0 + 2, JL_X0 + 3
# recliner columns of a joint-law row (the damping columns JL_CA.. and JL_QREF are shared)
RL_K, RL_MY, RL_K2 = JL_K, JL_LO, JL_HI
# measured-curve recliner: numbers of points of its loading and unloading tables
RC_NL, RC_NU = JL_KEND, JL_KHARD
#: active head restraint (hinge law JOINT_AHR, on the seat back): the servo that enforces the
#: prescribed angle has its stiffness in JL_K [N m/rad] and its damping in JL_CA..JL_CC; its
#: own columns: the angle at full travel AH_PHI [rad], the deployment time AH_TDEP [s], the
#: trigger load AH_LOAD [N] (the occupant's normal force on the planes of the body AH_BODY),
#: the trigger time AH_TFIRE [s] of a pyrotechnic unit (< 0: the reactive trigger)
AH_PHI, AH_TDEP, AH_LOAD, AH_TFIRE, AH_BODY = JL_X0, JL_X0 + 1, JL_X0 + 2, JL_X0 + 3, JL_X0 + 4


@njit(cache=True)
def ahr_target(t, t_trig, phi, tdep):
    """Prescribed hinge angle [rad] and its rate [rad/s] of an active head restraint at t [s]
    triggered at ``t_trig`` (<= 0: not triggered): 0 before the trigger, then the smooth
    step phi (3 u^2 - 2 u^3), u = (t - t_trig) / tdep, reaching phi at t_trig + tdep with zero
    rate at both ends, then held at phi (the lock: no return once deployed)."""
    if t_trig <= 0.0 or t <= t_trig:
        return 0.0, 0.0
    u = (t - t_trig) / tdep
    if u >= 1.0:
        return phi, 0.0
    return phi * u * u * (3.0 - 2.0 * u), phi * 6.0 * u * (1.0 - u) / tdep


@njit(cache=True)
def recliner_moment(e, ep, k, my, k2):
    r"""Resisting moment [N m] of a seat-back recliner: elastic-plastic with linear
    hardening and permanent set.

    The elastic line through the plastic set ep, ``M = k (e - ep)``, is held between the
    two bounding lines of slope k2 through the yield points (+-my/k, +-my):

    .. math::
        M_{hi}(e) = m_y + k_2 (e - m_y/k), \qquad M_{lo}(e) = -m_y + k_2 (e + m_y/k).

    Loading beyond the yield moment follows the post-yield slope k2; unloading is elastic
    (slope k) from wherever the back got to, so a back that yielded comes to rest rotated
    by ep (:func:`recliner_set` gives ep after an accepted step). The moment acting on the
    seat back is ``-M``.

    Parameters
    ----------
    e : float
        Rotation from the unloaded back position [rad] (+ = rearward, SAE).
    ep : float
        Permanent set (plastic rotation) of the last accepted step [rad].
    k : float
        Elastic rotational stiffness [N m/rad].
    my : float
        Yield moment [N m].
    k2 : float
        Post-yield stiffness [N m/rad] (0 <= k2 < k).

    References
    ----------
    Bilinear kinematic-hardening model (e.g. Simo & Hughes, Computational Inelasticity,
    1998, §1.3); the parameter set follows what seat-strength tests report (a rotational
    stiffness, a yield moment and a post-yield slope: Viano 2003, Traffic Inj. Prev.).
    """
    m = k * (e - ep)
    hi = my + k2 * (e - my / k)
    lo = -my + k2 * (e + my / k)
    if m > hi:
        m = hi
    elif m < lo:
        m = lo
    return m


@njit(cache=True)
def recliner_set(e, ep, k, my, k2):
    """Permanent set [rad] after an accepted step of :func:`recliner_moment` (the elastic
    line through the current moment: ep' = e - M/k)."""
    return e - recliner_moment(e, ep, k, my, k2) / k


@njit(cache=True)
def recliner_potential(e, ep, k):
    """Elastic energy [J] of the recliner, 0.5 k (e - ep)^2 (exact while it does not yield)."""
    return 0.5 * k * (e - ep) * (e - ep)


@njit(cache=True)
def recliner_curve_moment(e, em, row):
    """Resisting moment [N m] of a recliner given by a measured moment-rotation curve
    (the ``recliner_curve`` law) at rotation e [rad] (+ = rearward) from the unloaded back,
    with em the largest rotation reached so far (the law's memory, >= 0); ``row`` the
    joint-law row holding the tables (columns JL_TAB0.., counts RC_NL, RC_NU).

    Rule (docs/model.md, "Measured curves"): beyond the largest rotation reached the back
    follows the loading branch L; below it, the measured unloading branch moved along the
    rotation axis to pass through (em, L(em)) -- so the permanent set after a test to a
    smaller maximum is the measured set moved by the same shift -- and never above L;
    forward of the current zero-moment rotation (the set) the loading branch mirrored (a
    back pushed forward resists as it does rearward, as the elastic-plastic recliner law).
    """
    nl = int(row[RC_NL])
    nu = int(row[RC_NU])
    ol = JL_TAB0
    ou = JL_TAB0 + 2 * N_RECLINER_PTS
    # the tables are laid out as x[0..N-1], y[0..N-1]: table_value_and_slope reads
    # (x at o, y at o + n) with n the column count, so the padded layout uses n = N
    if e >= em:
        return _rc_table(row, ol, nl, e)
    ml = _rc_table(row, ol, nl, em)
    shift = em - _rc_inverse(row, ou, nu, ml)
    eset = shift + row[ou]
    if e >= eset:
        mu = _rc_table(row, ou, nu, e - shift)
        lv = _rc_table(row, ol, nl, e) if e >= 0.0 else -_rc_table(row, ol, nl, -e)
        return mu if mu < lv else lv
    return -_rc_table(row, ol, nl, eset - e)


@njit(cache=True)
def _rc_table(row, o, n, x):
    """y(x) of a padded recliner table (x at o.., y at o + N_RECLINER_PTS..), the last
    segment extended beyond its end, 0 below a first point at zero moment."""
    if x <= row[o]:
        return 0.0 if row[o + N_RECLINER_PTS] == 0.0 else row[o + N_RECLINER_PTS]
    j = n - 2
    for m in range(1, n):
        if x < row[o + m]:
            j = m - 1
            break
    x0 = row[o + j]
    y0 = row[o + N_RECLINER_PTS + j]
    return y0 + (row[o + N_RECLINER_PTS + j + 1] - y0) * (x - x0) / (row[o + j + 1] - x0)


@njit(cache=True)
def _rc_inverse(row, o, n, y):
    """x with y(x) = y of a strictly increasing padded recliner table (see :func:`_rc_table`)."""
    if y <= row[o + N_RECLINER_PTS]:
        return row[o]
    j = n - 2
    for m in range(1, n):
        if y < row[o + N_RECLINER_PTS + m]:
            j = m - 1
            break
    x0 = row[o + j]
    y0 = row[o + N_RECLINER_PTS + j]
    return x0 + (y - y0) * (row[o + j + 1] - x0) / (row[o + N_RECLINER_PTS + j + 1] - y0)


@njit(cache=True)
def joint_torque(code, e, p, i, ep):
    """Static torque [N m] of the joint law ``code`` at deflection e [rad] with the
    parameter row p[i] (columns JL_* / RL_*) and the law's memory ep (unused by laws
    without memory): the dispatcher of the joint-law registry."""
    if code == JOINT_BMH:
        return joint_static_torque(e, p[i, JL_K], p[i, JL_LO], p[i, JL_HI], p[i, JL_KEND], p[i, JL_KHARD])
    if code == JOINT_RECLINER:
        return recliner_moment(e, ep, p[i, RL_K], p[i, RL_MY], p[i, RL_K2])
    if code == JOINT_RECLINER_CURVE:
        return recliner_curve_moment(e, ep, p[i])
    if code == JOINT_PROGRESSIVE:
        return progressive_limit_torque(e, p[i, JL_K], p[i, JL_LO], p[i, JL_HI], p[i, PL_MLO], p[i, PL_BLO],
                                        p[i, PL_MHI], p[i, PL_BHI])
    return 0.0


@njit(cache=True)
def joint_memory(code, e, p, i, ep):
    """Memory of the joint law after an accepted step (see :func:`joint_torque`)."""
    if code == JOINT_RECLINER:
        return recliner_set(e, ep, p[i, RL_K], p[i, RL_MY], p[i, RL_K2])
    if code == JOINT_RECLINER_CURVE:
        return e if e > ep else ep  # the largest rotation reached
    return ep


@njit(cache=True)
def joint_energy(code, e, p, i, ep):
    """Potential [J] of the joint law ``code`` (see :func:`joint_torque`)."""
    if code == JOINT_BMH:
        return joint_potential(e, p[i, JL_K], p[i, JL_LO], p[i, JL_HI], p[i, JL_KEND], p[i, JL_KHARD])
    if code == JOINT_RECLINER:
        return recliner_potential(e, ep, p[i, RL_K])
    if code == JOINT_PROGRESSIVE:
        return progressive_limit_potential(e, p[i, JL_K], p[i, JL_LO], p[i, JL_HI], p[i, PL_MLO], p[i, PL_BLO],
                                           p[i, PL_MHI], p[i, PL_BHI])
    return 0.0


# --------------------------------------------------------------------------- contacts
# column layout of a contact-law row (bmh.core.dynamics.Contacts.claw)
CL_KL, CL_KQ, CL_UR, CL_UO, CL_KH, CL_C, CL_MU, CL_V0, CL_DS = range(9)
N_CL = 9



@njit(cache=True)
def contact_pressure_and_slope(d, p_prev, d_prev, kl, kq, ur, uo, kh):
    """Rate-independent contact pressure [Pa] with hysteresis memory (Fig. 7 form), and
    its slope dp/dd [Pa/m] at d (the slope of the branch the pressure is on).

    Loading curve pL(d) = kl d + kq d^2, unloading curve pU(d) = ur pL(max(d - uo, 0)).
    From the remembered state the pressure moves along the hysteresis slope (at least the
    local slope of the loading curve) and is held between pU(d) and pL(d).

    Parameters
    ----------
    d : float
        Penetration [m] (> 0 in contact).
    p_prev, d_prev : float
        Pressure [Pa] and penetration [m] of the last accepted step (1e300, 0 for a fresh
        contact: the pressure starts on the loading curve).
    kl : float
        Linear loading coefficient [Pa/m].
    kq : float
        Quadratic loading coefficient [Pa/m^2].
    ur : float
        Unloading ratio (0 < ur <= 1) [1]: the unloading curve lies under the loading curve.
    uo : float
        Unloading offset (residual penetration at zero pressure) [m].
    kh : float
        Hysteresis slope [Pa/m].

    Returns
    -------
    (p, dp/dd) : pressure [Pa] and slope [Pa/m] (kl for d <= 0).

    References
    ----------
    Himmetoglu et al. 2009, §3.3, Fig. 7.
    """
    if d <= 0.0:
        return 0.0, kl
    pl = kl * d + kq * d * d
    du = d - uo
    pu = 0.0
    if du > 0.0:
        pu = ur * (kl * du + kq * du * du)
    slope = kl + 2.0 * kq * d
    if kh > slope:
        slope = kh
    dp = d_prev
    if dp < 0.0:
        dp = 0.0
    p = p_prev + slope * (d - dp)
    if p > pl:
        p = pl
        slope = kl + 2.0 * kq * d
    if p < pu:
        p = pu
        slope = ur * (kl + 2.0 * kq * du)
    return p, slope


@njit(cache=True)
def contact_pressure_static(d, p_prev, d_prev, kl, kq, ur, uo, kh):
    """Pressure [Pa] of :func:`contact_pressure_and_slope` (same parameters and units)."""
    return contact_pressure_and_slope(d, p_prev, d_prev, kl, kq, ur, uo, kh)[0]


@njit(cache=True)
def series_pressure(d, pt_prev, dt_prev, pf_prev, df_prev, law, it, jf):
    """Two compliant layers in series -- the occupant's soft tissue and the seat's foam --
    pressed together by a total penetration d [m] of their undeformed surfaces.

    Combination rule: the same pressure acts on both layers and their deflections add,
    ``p = P_t(x) = P_f(d - x)`` with x the tissue deflection. Each layer keeps its own
    hysteresis memory. Because both laws are non-decreasing in their deflection,
    ``g(x) = P_t(x) - P_f(d - x)`` is non-decreasing on [0, d] with g(0) <= 0 <= g(d): the
    root is bracketed. It is found by Newton's method on g (slopes from
    :func:`contact_pressure_and_slope`) kept inside the bracket (bisection when a Newton
    step leaves it), started from the previous step's split of the deflection; the laws
    are piecewise quadratic, so no closed form covers the hysteresis branches. It stops
    when the two pressures agree to 1e-7 of their sum (2-3 iterations in practice).

    Parameters
    ----------
    d : float
        Total penetration [m].
    pt_prev, dt_prev : float
        Tissue memory: pressure [Pa] and deflection [m] of the last accepted step.
    pf_prev, df_prev : float
        Foam memory, the same.
    law : ndarray
        Law table (columns CL_*, SI); it, jf: rows of the tissue and of the foam law.

    Returns
    -------
    (p, x) : common pressure [Pa] and tissue deflection [m] (foam deflection d - x).
    """
    if d <= 0.0:
        return 0.0, d
    # start: previous split, else the split of the initial slopes (kt x = kf (d - x))
    if dt_prev > 0.0 and df_prev > 0.0:
        x = d * dt_prev / (dt_prev + df_prev)
    else:
        x = d * law[jf, CL_KL] / (law[it, CL_KL] + law[jf, CL_KL])
    lo = 0.0
    hi = d
    p = 0.0
    for _ in range(60):
        pt, st = contact_pressure_and_slope(x, pt_prev, dt_prev, law[it, CL_KL], law[it, CL_KQ], law[it, CL_UR],
                                            law[it, CL_UO], law[it, CL_KH])
        pf, sf = contact_pressure_and_slope(d - x, pf_prev, df_prev, law[jf, CL_KL], law[jf, CL_KQ], law[jf, CL_UR],
                                            law[jf, CL_UO], law[jf, CL_KH])
        g = pt - pf
        p = 0.5 * (pt + pf)
        if np.abs(g) <= 1e-7 * (pt + pf) + 1e-12:  # 1e-7 of the pressure: ~2-3 iterations
            break
        if g < 0.0:
            lo = x
        else:
            hi = x
        xn = x - g / (st + sf)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if np.abs(xn - x) < 1e-15:
            x = xn
            break
        x = xn
    return p, x


@njit(cache=True)
def contact_pressure_damped(p, c, d_rate):
    """Static pressure p [Pa] plus the pressure-rate (damping) term c * d_rate, never
    pulling (>= 0). c [Pa s/m], d_rate = penetration rate [m/s]."""
    p += c * d_rate
    if p < 0.0:
        p = 0.0
    return p


@njit(cache=True)
def edge_pair_force(dA, dB, pA, pB, L, w):
    """Normal force [N] and its point (fraction s from edge A) of a surface segment with
    a linear pressure distribution between its edges.

    Parameters
    ----------
    dA, dB : float
        Penetrations of edges A and B [m] (at least one > 0).
    pA, pB : float
        Pressures at the edges [Pa] (0 where the edge does not penetrate).
    L : float
        Segment length [m].
    w : float
        Breadth (out of plane) [m].

    Returns
    -------
    (N, s) : normal force [N] and the application point as a fraction of A->B [1].
    Where only one edge penetrates, the pressure acts on the penetrating fraction
    f = dA / (dA - dB) of the segment (triangle of pressure); the point is the centroid.
    """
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
    return N, s


@njit(cache=True)
def friction_force(u, ua, vt, fmax, ds, v0):
    """Elastic-plastic ("bristle") Coulomb friction force [N] along the tangent.

    The tangential position u of the surface along the plane is tied to an anchor ua by a
    spring that reaches the Coulomb limit fmax = mu N at a deflection ds, plus a viscous
    term fmax v_t / v0; the total is limited to fmax. This gives static friction at rest
    (the occupant can sit on a flat pan), unlike a purely velocity-regularised law.

    Parameters
    ----------
    u, ua : float
        Tangential position of the surface and of its anchor [m].
    vt : float
        Tangential velocity at the contact point [m/s].
    fmax : float
        Coulomb limit mu * N [N].
    ds : float
        Stick length [m].
    v0 : float
        Velocity scale of the viscous part [m/s].
    """
    Ff = -fmax * ((u - ua) / ds + vt / v0)
    if Ff > fmax:
        Ff = fmax
    elif Ff < -fmax:
        Ff = -fmax
    return Ff


@njit(cache=True)
def friction_anchor(u, ua, ds):
    """Anchor [m] after an accepted step of :func:`friction_force`: dragged along when the
    deflection u - ua exceeds the stick length ds (sliding), else kept (sticking)."""
    if u - ua > ds:
        return u - ds
    if u - ua < -ds:
        return u + ds
    return ua



CONTACT_HYSTERESIS = 0  # code of the Fig. 7 pressure law in the compiled core
CONTACT_CURVE = 1  # code of the measured-curve (piecewise-linear table) pressure law
#: codes below this are the built-in contact laws; a registered law has N_BUILTIN_CONTACT + slot
N_BUILTIN_CONTACT = 2
#: columns of a contact law's own parameters (bmh.core.dynamics.ContactsWithLaws.lx): a
#: registered law's in the order of its schema; the curve law's table offsets (CV_*)
N_CONTACT_X = 8
#: the curve law's columns of lx: offset and number of points of its loading and unloading
#: tables in ContactsWithLaws.ltab (deflections first, then pressures)
CV_OL, CV_NL, CV_OU, CV_NU, CV_SR = range(5)  # CV_SR: the unloading branch's steepest slope [Pa/m]


# --------------------------------------------------------------------------- measured curves
@njit(cache=True)
def table_value_and_slope(tab, o, n, x):
    """Piecewise-linear table y(x) and its slope: abscissae ``tab[o:o+n]`` (strictly
    increasing), ordinates ``tab[o+n:o+2n]``. Below the first point: 0 when the first
    ordinate is 0 (an unloading branch below its residual deflection), else the first
    segment extended; beyond the last point: the last segment extended (a stated rule:
    the measurement does not say what happens beyond its range)."""
    xs0 = tab[o]
    if x <= xs0:
        if tab[o + n] == 0.0:
            return 0.0, 0.0
        s = (tab[o + n + 1] - tab[o + n]) / (tab[o + 1] - tab[o])
        return tab[o + n] + s * (x - xs0), s
    lo = 0
    hi = n - 1
    if x >= tab[o + hi]:
        lo = hi - 1
    else:
        while hi - lo > 1:  # bisection: tab[o+lo] <= x < tab[o+hi]
            mid = (lo + hi) // 2
            if tab[o + mid] <= x:
                lo = mid
            else:
                hi = mid
        hi = lo + 1
    x0 = tab[o + lo]
    y0 = tab[o + n + lo]
    s = (tab[o + n + lo + 1] - y0) / (tab[o + lo + 1] - x0)
    return y0 + s * (x - x0), s


@njit(cache=True)
def curve_pressure_and_slope(d, p_prev, d_prev, tab, x):
    """Pressure [Pa] and slope [Pa/m] of a measured loading/unloading curve pair (the
    ``measured_curve`` law) at deflection d [m], with the memory of the last accepted step
    (pressure p_prev [Pa], deflection d_prev [m]; p_prev >= 1e299: a fresh contact).

    ``x`` (columns CV_*): the loading branch L(d) (table ``tab`` at ``x[CV_OL]``,
    ``x[CV_NL]`` points) and the unloading branch U(d) (at ``x[CV_OU]``, ``x[CV_NU]``
    points, from its residual deflection at zero pressure up to the maximum of the
    measurement); ``sr = x[CV_SR]`` the steepest slope of U [Pa/m]. Rule (the Fig. 7
    law's, with the measured branches as its bounds; docs/model.md, "Measured curves"):

    * on the loading branch and moving deeper: p = L(d);
    * otherwise the pressure moves from the last state along the slope sr and is held
      between U(d) and L(d): unloading from a maximum drops along the unloading branch's
      steepest slope until it meets the measured unloading branch, then follows it down to
      its residual deflection; reloading climbs along sr until it meets L. From the test's
      own maximum this is the measured unloading branch itself (no part of it is steeper
      than sr).

    The result is continuous and non-decreasing in d for a given memory (the series
    solver :func:`series_pressure_general` needs both).
    """
    ol = int(x[CV_OL])
    nl = int(x[CV_NL])
    sr = x[CV_SR]
    if d <= 0.0:
        return 0.0, (tab[ol + nl + 1] - tab[ol + nl]) / (tab[ol + 1] - tab[ol])
    pl, sl = table_value_and_slope(tab, ol, nl, d)
    dp = d_prev
    if dp < 0.0:
        dp = 0.0
    if d >= dp:
        if p_prev >= 1e299:
            return pl, sl
        plp = table_value_and_slope(tab, ol, nl, dp)[0]
        if p_prev >= plp * (1.0 - 1e-9):  # on the loading branch, going deeper
            return pl, sl
    p = p_prev + sr * (d - dp)
    if p >= pl:
        return pl, sl
    pu, su = table_value_and_slope(tab, int(x[CV_OU]), int(x[CV_NU]), d)
    if p <= pu:
        return pu, su
    return p, sr


@njit(cache=True)
def series_pressure_general(d, pt_prev, dt_prev, pf_prev, df_prev, c, it, jf):
    """:func:`series_pressure` for any contact laws of the table ``c``
    (bmh.core.dynamics.ContactsWithLaws; :func:`law_pressure_and_slope` per row): the same
    combination rule and root finding (Newton kept inside the bracket [0, d])."""
    if d <= 0.0:
        return 0.0, d
    if dt_prev > 0.0 and df_prev > 0.0:
        x = d * dt_prev / (dt_prev + df_prev)
    else:  # split of the loading slopes at a fresh contact
        st = law_pressure_and_slope(c, it, 0.5 * d, 1e300, 0.0)[1]
        sf = law_pressure_and_slope(c, jf, 0.5 * d, 1e300, 0.0)[1]
        x = 0.5 * d
        if st + sf > 0.0:
            x = d * sf / (st + sf)
    lo = 0.0
    hi = d
    p = 0.0
    for _ in range(60):
        pt, st = law_pressure_and_slope(c, it, x, pt_prev, dt_prev)
        pf, sf = law_pressure_and_slope(c, jf, d - x, pf_prev, df_prev)
        g = pt - pf
        p = 0.5 * (pt + pf)
        if np.abs(g) <= 1e-7 * (pt + pf) + 1e-12:
            break
        if g < 0.0:
            lo = x
        else:
            hi = x
        xn = x - g / (st + sf) if st + sf > 0.0 else 0.5 * (lo + hi)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if np.abs(xn - x) < 1e-15:
            x = xn
            break
        x = xn
    return p, x


# --------------------------------------------------------------------------- plug-in joint laws
# A joint law registered at run time (register_joint_law) is called by the compiled core
# through a function pointer: numba's first-class functions. That feature is marked
# experimental by numba (it warns on every compile); bmh uses only its stable core -- a
# tuple of functions of one explicit signature, indexed by the law's slot -- so the warning
# is silenced for that one message.
warnings.filterwarnings("ignore", message="First-class function type feature is experimental",
                        category=NumbaExperimentalFeatureWarning)

#: signature of a plug-in joint law's functions: (deflection e [rad], its parameter
#: columns x (SI, schema order), memory m) -> torque [N m] / new memory / energy [J]
JOINT_FN_SIG = types.float64(types.float64, types.float64[:], types.float64)
#: plug-in slots (a fixed number, so that registering a law recompiles nothing but the law)
N_JOINT_SLOTS = 8
#: codes below this are the built-in laws, dispatched without a function pointer
N_BUILTIN_JOINT = 5


@njit(JOINT_FN_SIG, cache=True)
def _no_torque(e, x, m):  # an empty slot (never called: no code maps to it)
    return 0.0


@njit(JOINT_FN_SIG, cache=True)
def _same_memory(e, x, m):
    return m


class JointPlugins(NamedTuple):
    """The plug-in joint laws' functions by slot (code - N_BUILTIN_JOINT)."""

    torque: tuple[Any, ...]
    memory: tuple[Any, ...]
    energy: tuple[Any, ...]


_PLUGIN_FNS: dict[str, list[Any]] = {"torque": [_no_torque] * N_JOINT_SLOTS,
                                     "memory": [_same_memory] * N_JOINT_SLOTS,
                                     "energy": [_no_torque] * N_JOINT_SLOTS}


def joint_plugins() -> JointPlugins:
    """The current plug-in slots (passed to the core with the joint table)."""
    return JointPlugins(tuple(_PLUGIN_FNS["torque"]), tuple(_PLUGIN_FNS["memory"]), tuple(_PLUGIN_FNS["energy"]))


@njit(cache=True)
def plugin_call(fns, slot, e, x, m):
    """``fns[slot](e, x, m)``: a plug-in joint law's function (not inlined, so that the
    built-in laws' path never touches the function tuple)."""
    return fns[slot](e, x, m)


@njit(cache=True)
def law_pressure_and_slope(contacts, i, d, p_prev, d_prev):
    """(pressure [Pa], slope [Pa/m]) of contact-law row i of a bmh.core.dynamics.ContactsWithLaws at
    deflection d [m] with the memory (p_prev, d_prev): the dispatcher of the contact-law
    registry (built-in codes directly, registered laws through their function pointers)."""
    code = contacts.lcode[i]
    law = contacts.claw
    if code == CONTACT_HYSTERESIS:
        return contact_pressure_and_slope(d, p_prev, d_prev, law[i, CL_KL], law[i, CL_KQ], law[i, CL_UR],
                                          law[i, CL_UO], law[i, CL_KH])
    x = contacts.lx[i, 0:N_CONTACT_X]
    if code == CONTACT_CURVE:
        return curve_pressure_and_slope(d, p_prev, d_prev, contacts.ltab, x)
    if d <= 0.0:
        return 0.0, contact_plugin_call(contacts.plug.slope, code - N_BUILTIN_CONTACT, 0.0, p_prev, d_prev, x)
    slot = code - N_BUILTIN_CONTACT
    return (contact_plugin_call(contacts.plug.pressure, slot, d, p_prev, d_prev, x),
            contact_plugin_call(contacts.plug.slope, slot, d, p_prev, d_prev, x))


# --------------------------------------------------------------------------- plug-in contact laws
#: signature of a plug-in contact law's functions: (deflection d [m], pressure p_prev [Pa]
#: and deflection d_prev [m] of the last accepted step, its parameter columns x (SI,
#: schema order)) -> pressure [Pa] / slope dp/dd [Pa/m]
CONTACT_FN_SIG = types.float64(types.float64, types.float64, types.float64, types.float64[:])
#: plug-in contact-law slots
N_CONTACT_SLOTS = 8


@njit(CONTACT_FN_SIG, cache=True)
def _no_pressure(d, p_prev, d_prev, x):  # an empty slot (never called: no code maps to it)
    return 0.0


class ContactPlugins(NamedTuple):
    """The plug-in contact laws' functions by slot (code - N_BUILTIN_CONTACT)."""

    pressure: tuple[Any, ...]
    slope: tuple[Any, ...]


_CONTACT_FNS: dict[str, list[Any]] = {"pressure": [_no_pressure] * N_CONTACT_SLOTS,
                                      "slope": [_no_pressure] * N_CONTACT_SLOTS}


def contact_plugins() -> ContactPlugins:
    """The current plug-in contact-law slots (passed to the core with the contact table)."""
    return ContactPlugins(tuple(_CONTACT_FNS["pressure"]), tuple(_CONTACT_FNS["slope"]))


@njit(cache=True)
def contact_plugin_call(fns, slot, d, p_prev, d_prev, x):
    """``fns[slot](d, p_prev, d_prev, x)``: a plug-in contact law's function."""
    return fns[slot](d, p_prev, d_prev, x)


def _numerical_slope(pressure: Any) -> Any:
    """The slope of a compiled pressure function by a forward difference (the series
    solver only needs it to converge faster: its bracket holds without it)."""
    def slope(d, p_prev, d_prev, x):
        h = 1e-9 + 1e-6 * abs(d)
        return (pressure(d + h, p_prev, d_prev, x) - pressure(d, p_prev, d_prev, x)) / h
    return njit(CONTACT_FN_SIG)(slope)


# --------------------------------------------------------------------------- registry
@dataclass(frozen=True)
class LawEntry:
    """One law of the registry: name in the TOML file, code in the core, function,
    potential (or None) and parameter schema (key -> (dimension, shape, check))."""

    name: str
    code: int
    function: Any
    potential: Any
    schema: dict[str, tuple[str, str, str]] = field(default_factory=dict)
    description: str = ""
    #: a built-in joint law's own parameters held in the columns JL_X0.. (in this order)
    columns: tuple[str, ...] = ()


JOINT_LAWS: dict[str, LawEntry] = {
    "bmh_joint": LawEntry(
        "bmh_joint", JOINT_BMH, joint_static_torque, joint_potential,
        {
            "stiffness": ("rot_stiffness", "scalar", ">0"),
            "rom": ("angle", "vec2", "range"),
            "end_stiffness": ("rot_stiffness", "scalar", ">0"),
            "end_hardening": ("rot_stiffness2", "scalar", ">=0"),
            "damping_a": ("rot_damping", "scalar", ">=0"),
            "damping_b": ("rot_damping", "scalar", ">=0"),
            "damping_c": ("rot_damping", "scalar", ">=0"),
            "damping_t1": ("time", "scalar", ">=0"),
            "damping_t2": ("time", "scalar", ">=0"),
            "damping_t3": ("time", "scalar", ">=0"),
            "damping_t4": ("time", "scalar", ">=0"),
        },
        "linear in the ROM, end stop beyond it; damping c(t) (seed paper §3.2-3.3)",
    ),
}
JOINT_LAWS["progressive_limit"] = LawEntry(
    "progressive_limit", JOINT_PROGRESSIVE, progressive_limit_torque, progressive_limit_potential,
    {
        "stiffness": ("rot_stiffness", "scalar", ">=0"),
        "rom": ("angle", "vec2", "range"),
        "limit_moment_lower": ("torque", "scalar", ">=0"),
        "limit_rate_lower": ("inv_angle", "scalar", ">0"),
        "limit_moment_upper": ("torque", "scalar", ">=0"),
        "limit_rate_upper": ("inv_angle", "scalar", ">0"),
        **{k: v for k, v in JOINT_LAWS["bmh_joint"].schema.items() if k.startswith("damping_")},
    },
    "progressive limb limits: linear mid-range, double-exponential limit moments of the Anderson & Pandy "
    "form (reference moment at each end of the rom, exponential rate beyond), no wall; damping c(t)",
    ("limit_moment_lower", "limit_rate_lower", "limit_moment_upper", "limit_rate_upper"),
)
DEFAULT_JOINT_LAW = "bmh_joint"
#: the joint-damping keys every joint law has (the paper's time-varying damping, columns JL_CA..)
JOINT_DAMPING_SCHEMA = {k: v for k, v in JOINT_LAWS[DEFAULT_JOINT_LAW].schema.items() if k.startswith("damping_")}


def register_joint_law(name: str, schema: dict[str, tuple[str, str, str]], torque: Any, *,
                       memory: Any = None, energy: Any = None, description: str = "") -> LawEntry:
    """Add a joint law to :data:`JOINT_LAWS`: a model file then writes ``law = "name"`` on a
    joint with the keys of ``schema`` (key -> (dimension, "scalar", check), as the built-in
    laws' schemas; at most :data:`N_JOINT_X`) plus the damping keys every joint has
    (:data:`JOINT_DAMPING_SCHEMA`).

    ``torque(e, x, m)``: the static resisting torque [N m] at deflection e [rad] from the
    initial posture, ``x`` the law's parameters (SI, in schema order), ``m`` its memory;
    ``memory(e, x, m)``: the memory after an accepted step (default: unchanged);
    ``energy(e, x, m)``: its potential [J] (default 0; the energy checks use it). Plain
    Python functions of floats and a 1-D array; they are compiled with
    :data:`JOINT_FN_SIG`. The law has no end stop of its own unless it declares a ``rom``
    key ("angle", "vec2", "range"): the responses read the range of motion from there.
    """
    if name in JOINT_LAWS or name in HINGE_LAWS:
        raise ValueError(f"joint law {name!r} is registered already")
    own = {k: v for k, v in schema.items() if k != "rom"}
    if set(own) & set(JOINT_DAMPING_SCHEMA):
        raise ValueError(f"joint law {name!r}: the damping keys {sorted(JOINT_DAMPING_SCHEMA)} belong to every "
                         "joint; leave them out of the law's schema")
    if len(own) > N_JOINT_X or any(v[1] != "scalar" for v in own.values()):
        raise ValueError(f"joint law {name!r}: at most {N_JOINT_X} scalar parameters (and an optional 'rom')")
    used = {e.code for e in JOINT_LAWS.values()} | {e.code for e in HINGE_LAWS.values()}
    slot = next((k for k in range(N_JOINT_SLOTS) if N_BUILTIN_JOINT + k not in used), None)
    if slot is None:
        raise ValueError(f"joint law {name!r}: all {N_JOINT_SLOTS} plug-in slots are taken")
    fns = {"torque": njit(JOINT_FN_SIG)(torque),
           "memory": njit(JOINT_FN_SIG)(memory) if memory is not None else _same_memory,
           "energy": njit(JOINT_FN_SIG)(energy) if energy is not None else _no_torque}
    for kind, fn in fns.items():
        _PLUGIN_FNS[kind][slot] = fn
    entry = LawEntry(name, N_BUILTIN_JOINT + slot, fns["torque"], fns["energy"],
                     {**dict(schema), **JOINT_DAMPING_SCHEMA}, description)
    JOINT_LAWS[name] = entry
    return entry


def unregister_joint_law(name: str) -> None:
    """Remove a law :func:`register_joint_law` added (its slot becomes free)."""
    entry = JOINT_LAWS.get(name)
    if entry is None or entry.code < N_BUILTIN_JOINT:
        raise ValueError(f"joint law {name!r}: not a registered plug-in law")
    slot = entry.code - N_BUILTIN_JOINT
    _PLUGIN_FNS["torque"][slot] = _PLUGIN_FNS["energy"][slot] = _no_torque
    _PLUGIN_FNS["memory"][slot] = _same_memory
    del JOINT_LAWS[name]


def law_columns(law: str) -> tuple[str, ...]:
    """The parameter keys a joint law keeps in the columns JL_X0.. of its row, in order: a
    plug-in law's own keys (:func:`plugin_columns`) or a built-in law's ``columns``."""
    return plugin_columns(law) or JOINT_LAWS[law].columns


def plugin_columns(law: str) -> tuple[str, ...]:
    """A plug-in joint law's own parameter keys, in the order of its columns JL_X0.. (empty for
    a built-in law)."""
    entry = JOINT_LAWS[law]
    if entry.code < N_BUILTIN_JOINT:
        return ()
    return tuple(k for k in entry.schema if k != "rom" and k not in JOINT_DAMPING_SCHEMA)

#: laws of environment hinges (seat-back recliner, head-restraint hinge)
HINGE_LAWS: dict[str, LawEntry] = {
    "recliner": LawEntry(
        "recliner", JOINT_RECLINER, recliner_moment, recliner_potential,
        {
            "stiffness": ("rot_stiffness", "scalar", ">0"),
            "yield_moment": ("torque", "scalar", ">0"),
            "post_yield_stiffness": ("rot_stiffness", "scalar", ">=0"),
            "damping": ("rot_damping", "scalar", ">=0"),
        },
        "elastic-plastic recliner with linear hardening and permanent set",
    ),
    "recliner_curve": LawEntry(
        "recliner_curve", JOINT_RECLINER_CURVE, recliner_curve_moment, None,
        {
            "curve": ("moment_rotation", "curve", "loading_unloading"),
            "damping": ("rot_damping", "scalar", ">=0"),
        },
        "a measured quasi-static moment-rotation curve of the seat back (loading and unloading branches, CSV)",
    ),
    # made only from [head_restraint.active] (bmh.model.environment_file), not written on a seat body
    "active_head_restraint": LawEntry(
        "active_head_restraint", JOINT_AHR, None, None, {},
        "the hinge of an active head restraint on the seat back: its angle is prescribed (a stiff "
        "servo tracks 0 until the trigger, then the deployment ramp, then holds the deployed angle)",
    ),
}

#: the keys every contact law has (pressure-rate damping and the cover's friction; the
#: columns CL_C, CL_MU, CL_V0, CL_DS of the law row)
CONTACT_COMMON_SCHEMA: dict[str, tuple[str, str, str]] = {
    "damping": ("pressure_damping", "scalar", ">=0"),
    "friction": ("1", "scalar", ">=0"),
    "friction_velocity": ("velocity", "scalar", ">0"),
    "friction_stick_length": ("length", "scalar", ">0"),
}

CONTACT_LAWS: dict[str, LawEntry] = {
    "bmh_hysteresis": LawEntry(
        "bmh_hysteresis", CONTACT_HYSTERESIS, contact_pressure_static, None,
        {
            "loading_linear": ("pressure_per_length", "scalar", ">0"),
            "loading_quadratic": ("pressure_per_length2", "scalar", ">=0"),
            "unloading_ratio": ("1", "scalar", "ratio"),
            "unloading_offset": ("length", "scalar", ">=0"),
            "hysteresis_slope": ("pressure_per_length", "scalar", ">0"),
            "damping": ("pressure_damping", "scalar", ">=0"),
            "friction": ("1", "scalar", ">=0"),
            "friction_velocity": ("velocity", "scalar", ">0"),
            "friction_stick_length": ("length", "scalar", ">0"),
        },
        "pressure-penetration with hysteresis (Fig. 7), pressure damping, elastic-plastic friction",
    ),
}
CONTACT_LAWS["measured_curve"] = LawEntry(
    "measured_curve", CONTACT_CURVE, curve_pressure_and_slope, None,
    {
        "curve": ("force_deflection", "curve", "loading_unloading"),
        "indenter_area": ("area", "scalar", ">0"),
        **CONTACT_COMMON_SCHEMA,
    },
    "a measured force-deflection curve (loading and unloading branches, CSV) of a foam block under an "
    "indenter of the stated area: pressure = force / indenter_area at deflection = penetration",
)
DEFAULT_CONTACT_LAW = "bmh_hysteresis"


def register_contact_law(name: str, schema: dict[str, tuple[str, str, str]], pressure: Any, *,
                         slope: Any = None, description: str = "") -> LawEntry:
    """Add a contact (tissue or foam) law to :data:`CONTACT_LAWS`: a model file's
    ``[contact_laws.NAME]`` or a seat file's ``[seat.foams.NAME]`` then writes ``law =
    "name"`` with the keys of ``schema`` (key -> (dimension, "scalar", check) as the
    built-in laws' schemas; at most :data:`N_CONTACT_X`) plus the keys every contact law
    has (:data:`CONTACT_COMMON_SCHEMA`: pressure damping and friction).

    ``pressure(d, p_prev, d_prev, x)``: the rate-independent pressure [Pa] at deflection d
    [m] (> 0 in contact) given the pressure and deflection of the last accepted step (the
    law's memory, as the built-in laws; p_prev >= 1e299 marks a fresh contact) and ``x``
    the law's parameters (SI, schema order). It must be non-decreasing in d (the series
    solver for tissue on foam relies on it). ``slope(d, p_prev, d_prev, x)``: dp/dd [Pa/m]
    (default: a forward difference of ``pressure``). Plain Python functions of floats and
    a 1-D array; they are compiled with :data:`CONTACT_FN_SIG`. A case whose laws are all
    built-in does not carry the plug-ins (bmh.core.dynamics.ContactsWithLaws).
    """
    if name in CONTACT_LAWS:
        raise ValueError(f"contact law {name!r} is registered already")
    own = dict(schema)
    if set(own) & set(CONTACT_COMMON_SCHEMA):
        raise ValueError(f"contact law {name!r}: the keys {sorted(CONTACT_COMMON_SCHEMA)} belong to every "
                         "contact law; leave them out of the law's schema")
    if len(own) > N_CONTACT_X or any(v[1] != "scalar" for v in own.values()):
        raise ValueError(f"contact law {name!r}: at most {N_CONTACT_X} scalar parameters")
    if not callable(pressure):
        raise ValueError(f"contact law {name!r}: pressure {pressure!r}, expected a function (d, p_prev, d_prev, x)")
    used = {e.code for e in CONTACT_LAWS.values()}
    slot = next((k for k in range(N_CONTACT_SLOTS) if N_BUILTIN_CONTACT + k not in used), None)
    if slot is None:
        raise ValueError(f"contact law {name!r}: all {N_CONTACT_SLOTS} plug-in slots are taken")
    pfn = njit(CONTACT_FN_SIG)(pressure)
    sfn = njit(CONTACT_FN_SIG)(slope) if slope is not None else _numerical_slope(pfn)
    _CONTACT_FNS["pressure"][slot] = pfn
    _CONTACT_FNS["slope"][slot] = sfn
    entry = LawEntry(name, N_BUILTIN_CONTACT + slot, pfn, None, {**own, **CONTACT_COMMON_SCHEMA}, description)
    CONTACT_LAWS[name] = entry
    return entry


def unregister_contact_law(name: str) -> None:
    """Remove a law :func:`register_contact_law` added (its slot becomes free)."""
    entry = CONTACT_LAWS.get(name)
    if entry is None or entry.code < N_BUILTIN_CONTACT:
        raise ValueError(f"contact law {name!r}: not a registered plug-in law")
    slot = entry.code - N_BUILTIN_CONTACT
    _CONTACT_FNS["pressure"][slot] = _CONTACT_FNS["slope"][slot] = _no_pressure
    del CONTACT_LAWS[name]


def contact_plugin_columns(law: str) -> tuple[str, ...]:
    """A registered contact law's own parameter keys, in the order of its columns of
    ContactsWithLaws.lx (empty for a built-in law)."""
    entry = CONTACT_LAWS[law]
    if entry.code < N_BUILTIN_CONTACT:
        return ()
    return tuple(k for k in entry.schema if k not in CONTACT_COMMON_SCHEMA)


# --------------------------------------------------------------------------- active muscles
# A muscle group (model file [muscles.<group>], bmh.core.dynamics.Muscles) is one pair of
# antagonists spanning a chain of joints from a lower body (T1 for the neck, the pelvis for the
# lumbar spine) to an upper body (the head, the thorax): its moment acts as a couple between the
# two bodies, so every joint between them carries the same muscle moment (the long-muscle
# idealisation of the moment distribution; docs/model.md "Active muscles"). The reflex
# controller: from the onset time (pulse onset + a delay sourced to the EMG onsets) the
# excitation of the group's flexors grows with the extension of the upper body from its angle
# at t = 0 (measured relative to the lower body, or in space), that of its extensors with the
# flexion, each reaching 1 at ``full_activation_angle``; the activation follows the excitation
# with first-order dynamics (one time constant rising, one falling); the moment of each side is
# activation x its maximum voluntary moment x a Hill-type force-velocity factor.

#: columns of a muscle group's parameter row (bmh.core.dynamics.Muscles.p)
(MG_UP, MG_LO, MG_REF, MG_TON, MG_MF, MG_ME, MG_THSAT, MG_TACT, MG_TDEACT, MG_WMAX, MG_FECC,
 MG_KHILL) = range(12)
N_MG = 12
#: columns of a muscle group's state row (Muscles.st): the activations of the flexors and the
#: extensors at the last accepted step, its time [s] (NaN before the first), the sensed angle
#: at the first accepted step [rad] (NaN before it), and the values of the last accepted step
#: (activations, moment [N m]) that the recorder copies
MS_AF, MS_AE, MS_T, MS_TH0, MS_CAF, MS_CAE, MS_CM = range(7)
N_MS = 7


@njit(cache=True)
def muscle_excitation(deviation, full_angle):
    """Excitation [0..1] of the side a deviation [rad] of the sensed angle stretches: 0 for a
    deviation <= 0, rising linearly to 1 at ``full_angle`` [rad] (proportional feedback,
    saturated at the maximal voluntary contraction)."""
    if deviation <= 0.0:
        return 0.0
    u = deviation / full_angle
    return u if u < 1.0 else 1.0


@njit(cache=True)
def muscle_activation(a_prev, u, dt, t_act, t_deact):
    """Activation after dt [s] from a_prev with the excitation u held: first-order dynamics
    da/dt = (u - a) / tau, tau = t_act when u > a_prev (activating), t_deact otherwise; the
    exact solution a = u + (a_prev - u) exp(-dt / tau) (unconditionally stable)."""
    if dt <= 0.0:
        return a_prev
    tau = t_act if u > a_prev else t_deact
    return u + (a_prev - u) * np.exp(-dt / tau)


@njit(cache=True)
def muscle_velocity_factor(s, f_ecc, k):
    """Hill-type force-velocity factor at the normalised lengthening rate s (the side's
    lengthening angular velocity / its maximum shortening angular velocity): shortening
    (s < 0) the hyperbola (1 + s) / (1 - s / k) (0 at s = -1; curvature k, slope 1 + 1/k at
    0); lengthening (s >= 0) rising from 1 toward the eccentric plateau f_ecc with the same
    slope at 0 (continuous value and slope): f_ecc - (f_ecc - 1) exp(-s (1 + 1/k) / (f_ecc - 1))."""
    if s <= -1.0:
        return 0.0
    if s < 0.0:
        return (1.0 + s) / (1.0 - s / k)
    if f_ecc <= 1.0:
        return 1.0
    return f_ecc - (f_ecc - 1.0) * np.exp(-s * (1.0 + 1.0 / k) / (f_ecc - 1.0))


@njit(cache=True)
def muscle_moment(a_flex, a_ext, omega, m_flex, m_ext, w_max, f_ecc, k):
    """Net moment [N m] of a group on its upper body relative to its lower one (+ = extension,
    the SAE sign): the extensors' a_ext m_ext fv(-omega / w_max) minus the flexors'
    a_flex m_flex fv(omega / w_max), omega [rad/s] the rate of the sensed angle (+ = extending,
    which lengthens the flexors)."""
    return (a_ext * m_ext * muscle_velocity_factor(-omega / w_max, f_ecc, k)
            - a_flex * m_flex * muscle_velocity_factor(omega / w_max, f_ecc, k))


#: the muscle laws a model file's [muscles.<group>] tables name (``law = "..."``); each group
#: table also has ``upper``, ``lower`` (body names) and ``sense``
MUSCLE_LAWS: dict[str, LawEntry] = {
    "reflex_feedback": LawEntry(
        "reflex_feedback", 0, muscle_moment, None,
        {
            "onset_delay": ("time", "scalar", ">=0"),
            "max_flexion_moment": ("torque", "scalar", ">=0"),
            "max_extension_moment": ("torque", "scalar", ">=0"),
            "full_activation_angle": ("angle", "scalar", ">0"),
            "activation_time": ("time", "scalar", ">0"),
            "deactivation_time": ("time", "scalar", ">0"),
            "max_angular_velocity": ("angular_velocity", "scalar", ">0"),
            "eccentric_factor": ("1", "scalar", ">0"),
            "force_velocity_curvature": ("1", "scalar", ">0"),
        },
        "reflex (onset delay after the pulse onset), proportional feedback on the sensed angle saturated "
        "at the maximal voluntary moment, first-order activation, Hill force-velocity factor",
    ),
}
DEFAULT_MUSCLE_LAW = "reflex_feedback"
#: how a group senses its angle: the upper body relative to the lower one (muscle length,
#: cervico-collic type) or in space (the sled frame: vestibulo-collic type)
MUSCLE_SENSES = ("relative", "space")


# --------------------------------------------------------------------------- seat belt
# A belt segment ([belt.segments.<name>] of an environment file, bmh.core.dynamics.Belts) runs
# from an anchor (on the sled or a seat body) to a landmark of the occupant (its ``belt_lap`` /
# ``belt_shoulder`` point), over a second landmark when it has one (``belt_chest``) and on to a
# second anchor (the diagonal: D-ring -> clavicle -> lower chest -> buckle): the webbing slides
# freely over the landmarks, so every part carries the same tension and the segment's length is
# the sum of the parts. Tension only: webbing stiffness k =
# strands x EA / webbing length [N/m] on the elongation beyond the free length, plus a damping
# term while taut.
# The free length starts as the initial length plus the slack; a segment with a retractor
# reels in webbing as it shortens (the retractor's spring keeps the webbing snug) and, locked
# for the whole event (emergency-locking retractor), pays out no more than its slack beyond the
# shortest length (the spool's give when it locks).

#: columns of a belt segment's parameter row (bmh.core.dynamics.Belts.p)
#: (the second anchor BP_BBODY..: body -1 the sled, -2 none; a second occupant point BP_BODY2..
#: between the first and the second anchor: body -1 none)
(BP_BODY, BP_PX, BP_PH, BP_ABODY, BP_AX, BP_AH, BP_K, BP_C, BP_SLACK, BP_RETRACT, BP_BBODY, BP_BX,
 BP_BH, BP_BODY2, BP_P2X, BP_P2H) = range(16)
N_BP = 16
#: columns of a belt segment's state row (Belts.st): free length [m] (NaN before the first
#: accepted step), tension [N] and length [m] of the last accepted step
BS_LF, BS_T, BS_L = range(3)
N_BS = 3


@njit(cache=True)
def belt_tension(length, free_length, rate, k, c):
    """Tension [N] of a belt segment of ``length`` [m] lengthening at ``rate`` [m/s]: zero while
    slack (length <= free_length), else k (length - free_length) + c rate, never negative
    (webbing pushes nothing)."""
    if length <= free_length:
        return 0.0
    t = k * (length - free_length) + c * rate
    return t if t > 0.0 else 0.0


@njit(cache=True)
def belt_free_length(length, free_length, retractor, slack):
    """Free length [m] after an accepted step: a retractor reels in webbing as the segment
    shortens (the free length follows the shortest length so far plus the slack -- for a locked
    retractor the webbing its spool pays out before it holds, the film-spool effect), never pays
    out more; without one the free length is fixed."""
    if retractor and length + slack < free_length:
        return length + slack
    return free_length


@njit(cache=True)
def belt_potential(length, free_length, k):
    """Elastic energy [J] of a taut segment (for the energy checks; damping excluded)."""
    if length <= free_length:
        return 0.0
    return 0.5 * k * (length - free_length) ** 2
