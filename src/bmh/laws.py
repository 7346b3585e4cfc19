"""Force laws of the BMH model: pure, documented functions (compiled with Numba).

Units SI; angles in rad; signs per docs/conventions.md (joint deflection + = extension).
These are the laws the dynamics core evaluates inside its compiled loop; they are also
callable from Python (scalars) for plots, tests and reports.

- :func:`joint_static_torque` -- torso, neck and limb joints: linear inside the range of
  motion, end stop beyond it (seed paper §3.2-3.3, Table 3, Table 5, Fig. 9).
- :func:`damping_coefficient` -- time-varying joint damping c(t) with the parameters A, B,
  C, t1..t4 of the seed paper's Fig. 8. The figure is not available as numbers; the form
  chosen here is piecewise linear: A until t1, a linear ramp to B at t2, B until t3, a ramp
  to C at t4, C after. Why: three levels and four times are exactly what the named
  parameters describe, "linear damping adequate up to 100 ms" (§3.3) fixes the first
  plateau, and the shape follows the onset-plateau-decay pattern of the EMG responses the
  paper compares it with (refs [6, 31-33]).
- :func:`contact_pressure_static` -- penetration-pressure function with hysteresis of the
  back contact surfaces (§3.3, Fig. 7): loading curve, unloading curve, hysteresis slope.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def joint_static_torque(e, k, lo, hi, kend, khard):
    r"""Static resisting torque of a joint [N m].

    .. math::
        \tau(e) = k e \quad (lo \le e \le hi), \qquad
        \tau(e) = k\,hi + k_{end} x + k_{hard} x^2, \; x = e - hi \quad (e > hi)

    and symmetrically below ``lo`` (``x = e - lo < 0``, ``-k_hard x^2``). The torque acting
    on the child body is ``-tau``. Parameters: deflection e from the initial posture [rad],
    in-ROM stiffness k [N m/rad], ROM bounds lo < 0 < hi [rad], end-stop stiffness k_end
    [N m/rad] and hardening k_hard [N m/rad^2].
    """
    if e > hi:
        x = e - hi
        return k * hi + kend * x + khard * x * x
    if e < lo:
        x = e - lo
        return k * lo + kend * x - khard * x * x
    return k * e


@njit(cache=True)
def damping_coefficient(t, ca, cb, cc, t1, t2, t3, t4):
    """Time-varying damping coefficient c(t) [N m s/rad] (piecewise linear, see module doc).

    t [s]; levels ca, cb, cc [N m s/rad]; times t1 <= t2 <= t3 <= t4 [s]. The damping
    torque on the child is ``-c(t) * de/dt``.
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


@njit(cache=True)
def contact_pressure_static(d, p_prev, d_prev, kl, kq, ur, uo, kh):
    """Pressure [Pa] at penetration d [m] with hysteresis memory (p_prev, d_prev).

    Loading curve pL(d) = kl d + kq d^2, unloading curve pU(d) = ur pL(max(d - uo, 0)).
    From the remembered state the pressure moves along the hysteresis slope (at least the
    local slope of the loading curve) and is held between pU(d) and pL(d).
    """
    if d <= 0.0:
        return 0.0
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
    if p < pu:
        p = pu
    return p
