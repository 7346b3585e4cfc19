"""Largest stable step of the explicit RK4 integrator for one case, from its joint damping.

Why the step is limited (issue 22, item 9): the joint damping enters the equations of
motion as ``M(q) qdd = Q - D(t) qd``. An explicit integrator sees the decay rates of that
term, the eigenvalues ``lambda`` of the generalised problem ``D x = lambda M x``; classical
RK4 is stable for a real negative rate only while ``dt lambda <= 2.785`` (the real-axis
end of its stability region). The neck's vertebrae have tiny inertias (~1.5e-4 kg m^2)
and the damping schedule (:func:`bmh.laws.damping_coefficient`) raises their damping after
t1 -- in the shipped bmh50m to 28.5 N m s/rad from t4 = 250 ms --, so lambda grows from
5.6e4 1/s at t = 0 to 6.6e5 1/s and RK4 runs away once ``dt lambda(t)`` crosses 2.785:
at 0.02 ms near 130 ms, at 0.01 ms near 220 ms, at 0.005 ms near 240 ms (measured). The
default Euler integrator treats the damping implicitly and has no such limit.

How the maximum is found: ``lambda_max = max_x (x' D x) / (x' M x)`` is a maximum of
functions linear in ``D``, so it is convex in ``D``; ``D(t)`` is piecewise linear in t
with breaks at the joints' t1..t4, so over a time interval ``lambda_max`` peaks at a break
or at an end of the interval. It is evaluated at the initial posture: along the JARI run
the mass matrix's change moves it by about 1 % (measured: 6.70e5 vs 6.61e5 1/s at 290 ms),
which :data:`bmh.run.RK4_MAX_DT_S` leaves a margin for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from bmh.core import dynamics as dyn

#: real-axis end of the stability region of classical RK4: |1 + z + z^2/2 + z^3/6 + z^4/24|
#: = 1 at z = -2.7853 (e.g. Hairer & Wanner, Solving ODEs II, Fig. IV.2.1)
RK4_REAL_AXIS_LIMIT = 2.785


@dataclass(frozen=True)
class Rk4Limit:
    """The largest stable RK4 step of a case and where it comes from."""

    dt_s: float  #: largest stable step [s]
    rate_1_s: float  #: the fastest damping rate lambda_max [1/s]
    t_s: float  #: time at which the damping is fastest [s]
    joint: str  #: the joint (or environment hinge) whose damper dominates that mode


def _damping_rate(cm, t: float) -> tuple[float, int]:
    """lambda_max of D(t) x = lambda M x at the initial posture and the hinge DOF that
    carries most of its mode (index into q)."""
    from bmh.core.assemble import generalized_forces

    g = generalized_forces(cm, cm.q0, np.zeros(cm.ndof), t, with_contact=False, mass_matrix=True)
    lam, vec = scipy.linalg.eigh(np.diag(g["D"]), g["M"])
    mode = vec[:, -1]
    # the hinge whose damper the mode loads most (share of x' D x)
    share = g["D"] * mode * mode
    return float(lam[-1]), int(np.argmax(share))


def rk4_step_limit(cm, duration_s: float) -> Rk4Limit:
    """Largest step [s] with which classical RK4 integrates the joint damping of the case
    ``cm`` (a built, equilibrated :class:`bmh.core.assemble.CoreModel`) stably over
    [0, duration_s] (see the module docstring). Other stiff laws (contacts, end stops) are
    not included: it is an upper bound on the usable step."""
    p = cm.joints.p
    breaks = p[1:, dyn.JL_T1:dyn.JL_T4 + 1].ravel()
    times = np.unique(np.concatenate([[0.0, duration_s], breaks[(breaks >= 0.0) & (breaks <= duration_s)]]))
    best_lam, best_t, best_dof = 0.0, 0.0, 3
    for t in times:
        lam, dof = _damping_rate(cm, float(t))
        if lam > best_lam:
            best_lam, best_t, best_dof = lam, float(t), dof
    if best_lam <= 0.0:
        return Rk4Limit(np.inf, 0.0, 0.0, "")
    body = cm.body_names[best_dof - 2 if best_dof >= 3 else 0]
    joint = next((j.name for j in cm.model.joints if j.child == body), body)
    return Rk4Limit(RK4_REAL_AXIS_LIMIT / best_lam, best_lam, best_t, joint)
