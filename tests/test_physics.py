"""Physics invariants of the dynamics core: energy, convergence, equilibrium, loads."""

from __future__ import annotations

import numpy as np
import pytest

from bmh.core import assemble
from bmh.core import dynamics as dyn
from bmh.errors import SimulationError
from bmh.units import G0


def _conservative_case(jari_specs, *, gravity=G0):
    """JARI tree with tone, damping, contact and pulse off (springs and end stops on)."""
    model, env = jari_specs
    cm = assemble.build(model, env, pulse_scale=0.0)
    cm.g = gravity
    cm.jl[:, dyn.JL_TONE] = 0.0
    cm.jl[1:, dyn.JL_CA] = cm.jl[1:, dyn.JL_CB] = cm.jl[1:, dyn.JL_CC] = 0.0
    return cm


def _jm(cm):
    return np.zeros(cm.parent.size)


def _energy(cm, raw):
    ws = cm.workspace()
    return np.array([dyn.mechanical_energy(q, v, cm.g, cm.tree, cm.joints, ws, _jm(cm)) for q, v in zip(raw.q, raw.v)])


def _kinetic(cm, raw):
    ws = cm.workspace()
    return np.array([dyn.mechanical_energy(q, v, 0.0, cm.tree, cm.joints, ws, _jm(cm))
                     - dyn.mechanical_energy(q, 0 * v, 0.0, cm.tree, cm.joints, ws, _jm(cm)) for q, v in zip(raw.q, raw.v)])


@pytest.mark.parametrize("gravity", [G0, 0.0])
def test_energy_conserved_rk4(jari_specs, gravity):
    cm = _conservative_case(jari_specs, gravity=gravity)
    n = cm.ndof
    rng = np.random.default_rng(3)
    q0 = np.zeros(n)
    q0[3:] = cm.jl[1:, dyn.JL_QREF] + rng.uniform(-0.05, 0.05, n - 3)
    v0 = rng.uniform(-1.0, 1.0, n)
    # dt: RK4's energy error falls as dt^4; 5 us resolves the stiffest (neck) modes
    raw = assemble.run(cm, duration=0.3, dt=5e-6, output_interval=1e-3, integrator="rk4",
                       q0=q0, v0=v0, with_contact=False)
    e, ke = _energy(cm, raw), _kinetic(cm, raw)
    # the energy really moves between kinetic and potential forms (else the test is void;
    # without gravity only the joint springs store it: ~10 % of the kinetic energy swings)
    assert np.ptp(ke) > 0.05 * ke.max()
    rel = np.abs(e - e[0]).max() / ke.max()
    assert rel <= 1e-6, rel


def test_energy_conserved_through_end_stops(jari_specs):
    """Joints driven beyond their ROM: the end-stop laws are conservative too (their
    potential is in mechanical_energy). The torque slope jumps at the ROM limit, so RK4
    loses its order at each crossing: the test asks for a small error that shrinks with
    dt, not for 1e-6."""
    cm = _conservative_case(jari_specs, gravity=0.0)
    n = cm.ndof
    v0 = np.zeros(n)
    q0 = np.zeros(n)
    # start every joint 30 % beyond one of its ROM limits (alternating sides)
    over = np.where(np.arange(n - 3) % 2 == 0, 1.3 * cm.jl[1:, dyn.JL_HI], 1.3 * cm.jl[1:, dyn.JL_LO])
    q0[3:] = cm.jl[1:, dyn.JL_QREF] + over
    errs = []
    for dt in (1e-5, 5e-6):
        raw = assemble.run(cm, duration=0.1, dt=dt, output_interval=1e-4, integrator="rk4",
                           q0=q0, v0=v0, with_contact=False)
        defl = raw.q[:, 3:] - cm.jl[1:, dyn.JL_QREF]
        inside = (defl < cm.jl[1:, dyn.JL_HI]) & (defl > cm.jl[1:, dyn.JL_LO])
        assert inside.any(axis=0).sum() >= 3, "joints must cross their ROM limits"
        e, ke = _energy(cm, raw), _kinetic(cm, raw)
        errs.append(np.abs(e - e[0]).max() / ke.max())
    assert errs[1] <= 1e-3
    assert errs[1] < errs[0] / 1.8, errs


def test_euler_energy_error_is_first_order(jari_specs):
    cm = _conservative_case(jari_specs, gravity=0.0)
    n = cm.ndof
    rng = np.random.default_rng(5)
    q0 = np.zeros(n)
    q0[3:] = cm.jl[1:, dyn.JL_QREF] + rng.uniform(-0.05, 0.05, n - 3)
    v0 = rng.uniform(-1.0, 1.0, n)
    errs = []
    # the energy error of semi-implicit Euler oscillates: take its maximum over every step
    for dt in (2.5e-5, 1.25e-5):
        raw = assemble.run(cm, duration=0.05, dt=dt, output_interval=dt, integrator="euler",
                           q0=q0, v0=v0, with_contact=False)
        e = _energy(cm, raw)
        errs.append(np.abs(e - e[0]).max())
    ratio = errs[0] / errs[1]
    assert 1.7 < ratio < 2.3, ratio


def test_initial_state_is_static_equilibrium(jari_core):
    cm = jari_core
    w = assemble.generalized_forces(cm, cm.q0, np.zeros(cm.ndof), mem_p=cm.mem_p0.copy(),
                                   mem_d=cm.mem_d0.copy(), mem_u=cm.mem_u0.copy())
    # every generalised force (root and joints, tone included) balances
    weight = cm.mass.sum() * cm.g
    assert np.abs(w["Q"]).max() < 1e-6 * weight
    # the seat carries the whole weight: vertical contact forces sum to m g
    fz = 0.0
    for k, pl in enumerate(cm.pr_plane):
        # normal force along n, friction along t = (-n_h, n_x): vertical = N n_h + F n_x
        fz += w["cn"][k] * cm.pl_n[pl, 1] + w["cf"][k] * cm.pl_n[pl, 0]
    assert fz == pytest.approx(weight, rel=1e-6)
    # and the back and the pan both carry load
    names = [p for _, p in cm.pair_names]
    assert sum(w["cn"][k] for k, p in enumerate(names) if p == "seat_back") > 50.0
    assert sum(w["cn"][k] for k, p in enumerate(names) if p == "seat_pan") > 300.0


def _root_stiffness(cm) -> np.ndarray:
    """K = -dQ_root/dq_root at the start state (central differences; friction anchored
    where the start state left it)."""
    v = np.zeros(cm.ndof)

    def q_root(q):
        return assemble.generalized_forces(cm, q, v, mem_p=cm.mem_p0.copy(), mem_d=cm.mem_d0.copy(),
                                           mem_u=cm.mem_u0.copy())["Q"][:3]

    h = (1e-5, 1e-5, 1e-4)  # m, m, rad
    k = np.zeros((3, 3))
    for j in range(3):
        dq = np.zeros(cm.ndof)
        dq[j] = h[j]
        k[:, j] = -(q_root(cm.q0 + dq) - q_root(cm.q0 - dq)) / (2 * h[j])
    return k


def check_seated_rest_state(cm) -> None:
    # the solver accepts any balance within its settling limits (80 mm / 11.5 deg); checked
    # here, independently of it:
    # (1) the balance is restoring: every small displacement of the pelvis is pushed back
    #     (the root stiffness has eigenvalues with positive real part) -- a balance on a
    #     seat edge or a saddle point would not be;
    k = _root_stiffness(cm)
    assert np.all(np.linalg.eigvals(k).real > 0), np.linalg.eigvals(k)
    # (2) it is a seated settling: the occupant sinks into the seat (the root moves down,
    #     q[1] is "up") by a soft-tissue compression of a few mm to a few cm, barely moves
    #     fore-aft and hardly rotates (estimate: buttock tissue compresses ~1-3 cm under
    #     the body weight)
    x, up, rot = cm.q0[:3]
    assert -0.040 <= up <= -0.002, up
    assert abs(x) <= 0.010 and abs(np.degrees(rot)) <= 2.0, (x, np.degrees(rot))


def test_equilibrium_is_a_restoring_seated_rest_state(jari_core):
    check_seated_rest_state(jari_core)


def test_equilibrium_beyond_the_settling_limits_is_refused(jari_specs, monkeypatch):
    # a balance farther from the placement than a seated occupant settles (e.g. lying on
    # the seat back) is an error, not a start state; with 0.1 mm / 0.001 rad limits the
    # real equilibrium of the JARI case (mm and tenths of a degree away) is "too far"
    monkeypatch.setattr(assemble, "EQUILIBRIUM_MAX_SETTLE", (1e-4, 1e-4, 1e-3))
    model, env = jari_specs
    with pytest.raises(SimulationError, match=r"initial equilibrium on the seat not found.*"
                       r"only balance found is .* beyond"):
        assemble.equilibrate(assemble.build(model, env))


def test_zero_pulse_stays_put(jari_specs):
    model, env = jari_specs
    cm = assemble.equilibrate(assemble.build(model, env, pulse_scale=0.0))
    raw = assemble.run(cm)
    assert np.abs(raw.q - cm.q0).max() < 1e-9
    assert np.abs(raw.v).max() < 1e-7


def test_joint_loads_equal_joint_torques(jari_core):
    """The post-processing's hinge moment (Newton-Euler on the subtree) must equal the
    torque the joint law applied: two independent computations of the same number."""
    from bmh import responses as resp

    raw = assemble.run(jari_core, duration=0.15)
    ds = resp.compute_responses(raw)
    cm = jari_core
    j = cm.body_names.index("head")
    t = raw.t
    e = raw.q[:, j + 2] - cm.jl[j, dyn.JL_QREF]
    stat = np.array([dyn.joint_static_torque(x, *cm.jl[j, [dyn.JL_K, dyn.JL_LO, dyn.JL_HI, dyn.JL_KEND, dyn.JL_KHARD]]) for x in e])
    c = np.array([dyn.damping_coefficient(tt, *cm.jl[j, dyn.JL_CA:dyn.JL_T4 + 1]) for tt in t])
    dt = t[1] - t[0]
    v_next = raw.v[:, j + 2] + dt * raw.a[:, j + 2]  # implicit damping uses the new velocity
    tau = -stat + cm.jl[j, dyn.JL_TONE] - c * v_next
    assert np.abs(ds["upper_neck_my_nm"].values - tau).max() < 1e-6 * max(1.0, np.abs(tau).max())


def test_static_neck_loads_are_the_weights_above(jari_core):
    from bmh import responses as resp

    raw = assemble.run(jari_core, duration=0.01)
    ds = resp.compute_responses(raw)
    # at t = 0 (frames aligned with the sled), the neck carries the weight above it as
    # compression (-z): head 4.6 kg; head + neck 4.6 + 1.63 kg (Table 1)
    assert ds["upper_neck_fz_n"].values[0] == pytest.approx(-4.6 * G0, rel=1e-6)
    assert ds["lower_neck_fz_n"].values[0] == pytest.approx(-(4.6 + 1.63) * G0, rel=1e-6)
    assert abs(ds["upper_neck_fx_n"].values[0]) < 1e-6


KEY_PEAKS = ["t1_x_m", "t1_z_m", "t1_rot_deg", "head_rot_deg", "head_rel_t1_rot_deg",
             "oc_rel_t1_x_m", "ic_x_m", "ts1_rot_deg", "ts2_rot_deg", "ts3_rot_deg",
             "ts4_rot_deg", "ts5_rot_deg", "t1_accel_x_m_s2", "head_accel_x_m_s2",
             "upper_neck_fx_n", "upper_neck_my_nm", "seatback_force_n"]


def test_halving_dt_changes_peaks_less_than_1_percent(jari_core, peaks_converge_in_dt):
    peaks_converge_in_dt(jari_core, KEY_PEAKS)


def test_blow_up_is_an_error_not_nans(jari_core):
    with pytest.raises(SimulationError, match="numerical failure"):
        assemble.run(jari_core, dt=2e-3, output_interval=2e-3, integrator="rk4")


def test_relaxed_hip_carries_no_moment_at_rest(jari_specs):
    """The JARI environment relaxes the hips (meta.relaxed_joints): at rest the hip law and
    the tone cancel (no net joint moment -- the legs lie on the pan and the floor), and the
    balance is still a rest state (zero pulse: no drift). A held joint instead sits at its
    posture with the tone carrying the load."""
    model, env = jari_specs
    assert env.relaxed_joints == ("hip",)
    cm = assemble.equilibrate(assemble.build(model, env, pulse_scale=0.0))
    names = [j.name for j in model.joints]
    i = names.index("hip") + 1
    e = cm.q0[i + 2] - cm.jl[i, dyn.JL_QREF]
    law = dyn.joint_torque(cm.joints.code[i], e, cm.jl, i, cm.mem0.jm[i])
    assert abs(-law + cm.jl[i, dyn.JL_TONE]) < 1e-6
    assert abs(e) > 1e-6  # the legs settled: the hip turned from its posture angle
    k = names.index("knee") + 1  # held: at its posture, the tone holds the lower leg
    assert cm.q0[k + 2] == cm.jl[k, dyn.JL_QREF] and abs(cm.jl[k, dyn.JL_TONE]) > 0.1
    raw = assemble.run(cm, duration=0.1)
    assert np.abs(raw.q - cm.q0).max() < 1e-9


def test_relaxed_joints_are_checked_on_loading(tmp_path):
    import re
    from importlib import resources

    from bmh.errors import BmhError
    from bmh.model import load_case

    text = resources.files("bmh.data").joinpath("environments/jari_rigid_seat_first_estimate.toml").read_text()
    for bad, msg in (('["hpi"]', r"meta\.relaxed_joints: 'hpi', unknown joint, expected one of"),
                     ('"hip"', r"meta\.relaxed_joints: 'hip', expected a list of distinct joint names"),
                     ('["hip", "hip"]', r"expected a list of distinct joint names")):
        p = tmp_path / "env.toml"
        p.write_text(re.sub(r"relaxed_joints = .*", f"relaxed_joints = {bad}", text))
        with pytest.raises(BmhError, match=msg):
            load_case("bmh50m_first_estimate", p)
