"""rk4 and the default integrator converge to the same answer as dt shrinks (issue 22, item 9).

The runaway of rk4 that issue 22 reported (at 0.02 ms 135 ms into the JARI run, at 0.01 ms
at 220 ms) is the explicit stability limit of RK4 on the joint damping, which the damping
schedule raises during the run (bmh.core.stability): these tests check that limit against
the runaway it predicts, that :data:`bmh.run.RK4_MAX_DT_S` is below it for every shipped
model, and that rk4 below it and Euler agree on the results a user reads.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from bmh.core import assemble
from bmh.core import dynamics as dyn
from bmh.core.stability import RK4_REAL_AXIS_LIMIT, _damping_rate, rk4_step_limit
from bmh.errors import SimulationError
from bmh.model import load_case
from bmh.run import RK4_MAX_DT_S, simulate


def test_rk4_real_axis_limit_is_where_its_amplification_reaches_one():
    # RK4 on y' = lambda y multiplies y by R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24, z = dt lambda
    def r(z):
        return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24

    assert abs(r(-RK4_REAL_AXIS_LIMIT)) < 1.0 < abs(r(-RK4_REAL_AXIS_LIMIT - 0.01))


@pytest.mark.parametrize("model", ["bmh50m", "bmh05f", "bmh50f", "bmh95m"])
def test_rk4_max_step_is_below_every_shipped_models_limit(model):
    """The refusal's step (a constant, checked before the case is built) must be stable for
    every shipped occupant: a recalibration that raises the neck damping fails here (the
    first estimate's limit, 0.02 ms, was the constant until the calibration made it wrong).
    20 % margin: the mass matrix changes with the posture during the run (~1 % measured)."""
    mspec, espec = load_case(model, "generic_seat")
    cm = assemble.equilibrate(assemble.build(mspec, espec))
    lim = rk4_step_limit(cm, espec.duration)
    assert RK4_MAX_DT_S <= 0.8 * lim.dt_s, (model, lim)


def test_damping_limit_predicts_the_rk4_runaway(jari_core):
    """rk4 at 1.2 times the computed limit runs away, and only after the time at which
    dt * lambda(t) first exceeds the real-axis limit; with the joint damping switched off
    the same model runs at 0.02 ms (the step issue 22 saw run away), so neither the contacts
    nor the friction nor the end stops were the cause."""
    cm = jari_core
    lim = rk4_step_limit(cm, 0.3)
    # bmh50m: the neck's damping C (28.5 N m s/rad on ~1.5e-4 kg m^2) from t4 = 250 ms
    assert lim.t_s == pytest.approx(0.25) and lim.joint.startswith("c")
    dt = 1.2 * lim.dt_s
    ts = np.arange(0.0, 0.3, 1e-3)
    crossed = ts[np.array([_damping_rate(cm, t)[0] * dt > RK4_REAL_AXIS_LIMIT for t in ts])]
    with pytest.raises(SimulationError, match=r"runaway|non-finite") as exc:
        assemble.run(cm, dt=dt, output_interval=dt * 100, integrator="rk4")
    t_fail = float(re.search(r"at t = ([0-9.]+) ms", str(exc.value)).group(1)) * 1e-3
    assert crossed.size and crossed[0] <= t_fail, (crossed[:1], t_fail)
    # no joint damping: the remaining laws are stable at 0.02 ms
    p = cm.joints.p.copy()
    try:
        cm.joints.p[1:, [dyn.JL_CA, dyn.JL_CB, dyn.JL_CC]] = 0.0
        raw = assemble.run(cm, dt=2e-5, output_interval=1e-3, integrator="rk4")
        assert np.isfinite(raw.q).all() and raw.t[-1] == pytest.approx(0.3)
    finally:
        cm.joints.p[:] = p


# ---------------------------------------------------------------- convergence
EULER_DTS = (1e-4, 5e-5)  # the default step and its half
RK4_DTS = (RK4_MAX_DT_S, 2e-6)  # both divide the 0.1 ms output interval: same sample grid
#: |euler - rk4| allowed on a peak angle [deg]: the measured first-order Euler error at
#: 0.1 ms is 0.0035 deg (TS1) and 0.017 deg (head-T1, JARI); 0.05 deg is 3 times the larger
#: and the threshold below which a change of the shipped results counts as round-off
ANGLE_TOL_DEG = 0.05
#: on an event time [s]: events are read on the 0.1 ms output grid, and Euler's error moves
#: them by a fraction of a sample (JARI retraction: 103.5 vs 103.6 ms): two samples
EVENT_TOL_S = 2e-4


def _read(res):
    s = res.summary
    return {"ts1_deg": s["peaks"]["ts1_rot_deg"]["max"],
            "head_t1_deg": s["peaks"]["head_rel_t1_rot_deg"]["max"],
            "retraction_s": s["events"]["max_head_retraction_s"],
            "pelvis_separation_s": s["events"]["pelvis_seatback_separation_s"]}


@pytest.fixture(scope="module", params=["jari", "generic_seat"])
def runs(request):
    env = request.param
    out = {("euler", dt): _read(simulate("bmh50m", env, dt_s=dt, criteria=False)) for dt in EULER_DTS}
    out.update({("rk4", dt): _read(simulate("bmh50m", env, dt_s=dt, integrator="rk4", criteria=False))
                for dt in RK4_DTS})
    return env, out


def test_rk4_converged_below_its_limit(runs):
    """RK4 is fourth order: at 2.5 and 2 us the peaks agree to far below Euler's error."""
    env, r = runs
    a, b = r[("rk4", RK4_DTS[0])], r[("rk4", RK4_DTS[1])]
    for k in ("ts1_deg", "head_t1_deg"):
        assert abs(a[k] - b[k]) < 1e-3, (env, k, a[k], b[k])
    for k in ("retraction_s", "pelvis_separation_s"):
        assert a[k] is not None and abs(a[k] - b[k]) < 1e-9, (env, k, a[k], b[k])


@pytest.mark.parametrize("dt", EULER_DTS)
def test_euler_agrees_with_rk4(runs, dt):
    env, r = runs
    e, ref = r[("euler", dt)], r[("rk4", RK4_DTS[1])]
    for k in ("ts1_deg", "head_t1_deg"):
        assert abs(e[k] - ref[k]) <= ANGLE_TOL_DEG, (env, dt, k, e[k], ref[k])
    for k in ("retraction_s", "pelvis_separation_s"):
        assert e[k] is not None and abs(e[k] - ref[k]) <= EVENT_TOL_S + 1e-9, (env, dt, k, e[k], ref[k])


def test_euler_error_is_first_order(runs):
    """Halving Euler's step halves its distance to the rk4 answer (ratio 2 for a first-order
    method; 1.5-2.7 allowed): the two integrators converge to the same answer, not merely
    lie close at the steps tried. Only where the Euler error (>= 1e-3 deg measured) is well
    above the rk4 answer's own uncertainty (< 1e-4 deg)."""
    env, r = runs
    ref = r[("rk4", RK4_DTS[1])]
    for k in ("ts1_deg", "head_t1_deg"):
        e1 = abs(r[("euler", EULER_DTS[0])][k] - ref[k])
        e2 = abs(r[("euler", EULER_DTS[1])][k] - ref[k])
        assert e1 > 1e-3, (env, k, e1)
        assert 1.5 <= e1 / e2 <= 2.7, (env, k, e1, e2)
