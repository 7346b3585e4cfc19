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
    their dispatchers (:func:`joint_torque`), the fast path of every shipped model. Contact
    laws have one built-in law; their plug-in form is not written yet.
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
N_JL = JL_X0 + N_JOINT_X

JOINT_BMH = 0  # code of the BMH joint law in the compiled core
JOINT_RECLINER = 1  # code of the recliner law
# recliner columns of a joint-law row (the damping columns JL_CA.. and JL_QREF are shared)
RL_K, RL_MY, RL_K2 = JL_K, JL_LO, JL_HI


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
def joint_torque(code, e, p, i, ep):
    """Static torque [N m] of the joint law ``code`` at deflection e [rad] with the
    parameter row p[i] (columns JL_* / RL_*) and the law's memory ep (unused by laws
    without memory): the dispatcher of the joint-law registry."""
    if code == JOINT_BMH:
        return joint_static_torque(e, p[i, JL_K], p[i, JL_LO], p[i, JL_HI], p[i, JL_KEND], p[i, JL_KHARD])
    if code == JOINT_RECLINER:
        return recliner_moment(e, ep, p[i, RL_K], p[i, RL_MY], p[i, RL_K2])
    return 0.0


@njit(cache=True)
def joint_memory(code, e, p, i, ep):
    """Memory of the joint law after an accepted step (see :func:`joint_torque`)."""
    if code == JOINT_RECLINER:
        return recliner_set(e, ep, p[i, RL_K], p[i, RL_MY], p[i, RL_K2])
    return ep


@njit(cache=True)
def joint_energy(code, e, p, i, ep):
    """Potential [J] of the joint law ``code`` (see :func:`joint_torque`)."""
    if code == JOINT_BMH:
        return joint_potential(e, p[i, JL_K], p[i, JL_LO], p[i, JL_HI], p[i, JL_KEND], p[i, JL_KHARD])
    if code == JOINT_RECLINER:
        return recliner_potential(e, ep, p[i, RL_K])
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
N_BUILTIN_JOINT = 2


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
DEFAULT_CONTACT_LAW = "bmh_hysteresis"
