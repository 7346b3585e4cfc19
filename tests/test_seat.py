"""The generic production seat: environment bodies, recliner, foam, head restraint.

Physics by invariants (energy with the seat-back DOF, no drift at rest, convergence in dt,
a very stiff recliner = the rigid seat), behaviour a seat engineer expects on a 16 km/h
pulse, and bad seat files refused with one clear message before anything is written.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from bmh import responses as resp
from bmh.core import assemble
from bmh.core import dynamics as dyn
from bmh.errors import BmhError
from bmh.laws import RL_K, RL_MY
from bmh.model import load_case
from bmh.model.load import check_case, parse_environment, parse_model
from bmh.run import run_case, simulate
from bmh.units import G0

DATA = Path(__file__).parent / "data"
BAD_ENVS = sorted((DATA / "bad_envs").glob("*.toml"))


@pytest.fixture(scope="module")
def seat_specs():
    return load_case("bmh50m", "generic_seat")


@pytest.fixture(scope="module")
def seat_core(seat_specs):
    model, env = seat_specs
    return assemble.equilibrate(assemble.build(model, env))


@pytest.fixture(scope="module")
def backset_sweep():
    """The 16 km/h run at backsets 20, 60, 100 mm (summary and responses)."""
    out = {}
    for b in (20, 60, 100):
        r = simulate("bmh50m", "generic_seat", overrides={"head_restraint.backset": b})
        out[b] = r
    return out


def _raw_env():
    return tomllib.loads(resources.files("bmh.data").joinpath("environments/generic_seat.toml").read_text())


# --------------------------------------------------------------------------- physics
def test_energy_conserved_rk4_with_seat_back_dof(seat_specs):
    """Conservative case (tone, damping, contact, pulse off; the recliner elastic): the
    mechanical energy of the occupant tree + seat back is conserved by RK4."""
    model, env = seat_specs
    cm = assemble.build(model, env, pulse_scale=0.0)
    cm.jl[:, dyn.JL_TONE] = 0.0
    cm.jl[1:, dyn.JL_CA] = cm.jl[1:, dyn.JL_CB] = cm.jl[1:, dyn.JL_CC] = 0.0
    sb = cm.env_body("seat_back")
    assert sb is not None and sb == cm.parent.size - 1 and cm.ndof == cm.parent.size + 2
    cm.jl[sb, RL_MY] = 1e9  # elastic recliner: its potential is exact
    n = cm.ndof
    rng = np.random.default_rng(11)
    q0 = np.zeros(n)
    q0[3:] = cm.jl[1:, dyn.JL_QREF] + rng.uniform(-0.05, 0.05, n - 3)
    v0 = rng.uniform(-1.0, 1.0, n)
    raw = assemble.run(cm, duration=0.3, dt=5e-6, output_interval=1e-3, integrator="rk4",
                       q0=q0, v0=v0, with_contact=False)
    ws = cm.workspace()
    jm = np.zeros(cm.parent.size)
    e = np.array([dyn.mechanical_energy(q, v, cm.g, cm.tree, cm.joints, ws, jm) for q, v in zip(raw.q, raw.v)])
    ke = e - np.array([dyn.mechanical_energy(q, 0 * v, cm.g, cm.tree, cm.joints, ws, jm) for q, v in zip(raw.q, raw.v)])
    assert np.ptp(raw.q[:, sb + 2]) > 0.01, "the seat back must swing"
    assert np.ptp(ke) > 0.1 * ke.max()
    rel = np.abs(e - e[0]).max() / ke.max()
    assert rel <= 1e-6, rel


def test_recliner_law_yields_and_keeps_a_permanent_set():
    from bmh.laws import recliner_moment, recliner_set

    k, my, k2 = 5000.0, 800.0, 500.0
    # elastic below the yield moment
    assert recliner_moment(0.1, 0.0, k, my, k2) == pytest.approx(500.0)
    # beyond it: the post-yield line through the yield point
    e = 0.3
    assert recliner_moment(e, 0.0, k, my, k2) == pytest.approx(my + k2 * (e - my / k))
    ep = recliner_set(e, 0.0, k, my, k2)
    m = my + k2 * (e - my / k)
    assert ep == pytest.approx(e - m / k)  # unloading elastic from there
    assert recliner_moment(ep, ep, k, my, k2) == pytest.approx(0.0, abs=1e-9)  # rests rotated by ep
    assert ep > 0.1


def test_series_foam_same_pressure_deflections_add():
    from bmh.laws import contact_pressure_static, series_pressure

    law = np.array([[1.3e6, 7.5e6, 0.1, 0.005, 3e6, 0.0, 0.2, 0.05, 0.005],
                    [3.0e5, 1.0e7, 0.3, 0.003, 3e6, 3e3, 0.4, 0.05, 0.005]])
    for d in (0.001, 0.01, 0.04):
        p, x = series_pressure(d, 1e300, 0.0, 1e300, 0.0, law, 0, 1)
        pt = contact_pressure_static(x, 1e300, 0.0, *law[0, :5])
        pf = contact_pressure_static(d - x, 1e300, 0.0, *law[1, :5])
        assert 0.0 < x < d
        assert pt == pytest.approx(p, rel=1e-6) and pf == pytest.approx(p, rel=1e-6)  # solver tolerance 1e-7
        # in series the pressure is below that of either layer alone at the full penetration
        assert p < contact_pressure_static(d, 1e300, 0.0, *law[1, :5])


def test_zero_pulse_no_drift(seat_specs):
    model, env = seat_specs
    cm = assemble.equilibrate(assemble.build(model, env, pulse_scale=0.0))
    raw = assemble.run(cm)
    assert np.abs(raw.q - cm.q0).max() < 1e-8
    assert np.abs(raw.v).max() < 1e-6


PEAKS = ["t1_x_m", "t1_rot_deg", "head_rot_deg", "head_rel_t1_rot_deg", "oc_rel_t1_x_m",
         "upper_neck_fx_n", "upper_neck_my_nm", "seatback_force_n", "seatback_rot_deg",
         "head_restraint_force_n", "head_accel_x_m_s2"]


def test_halving_dt_changes_peaks_less_than_1_percent(seat_core, peaks_converge_in_dt):
    peaks_converge_in_dt(seat_core, PEAKS)


def test_very_stiff_recliner_is_the_rigid_seat():
    """The seat back on a very stiff, non-yielding recliner against the same faces fixed
    to the sled (no seat-back body): the rigid limit."""
    raw = _raw_env()
    stiff = {"seat.bodies.seat_back.stiffness": 1.745e5, "seat.bodies.seat_back.yield_moment": 1e8}
    r_stiff = simulate("bmh50m", "generic_seat", overrides=stiff)
    rigid = raw
    rigid["seat"].pop("bodies")
    rigid["seat"]["surfaces"]["seat_back_face"]["body"] = "sled"
    rigid["head_restraint"]["body"] = "sled"
    m, _ = load_case("bmh50m", "generic_seat")
    env = parse_environment(rigid, "rigid")
    check_case(m, env)
    cm = assemble.equilibrate(assemble.build(m, env))
    ds = resp.compute_responses(assemble.run(cm))
    ds_s = r_stiff.responses
    assert np.abs(ds_s["seatback_rot_deg"].values).max() < 0.05
    assert np.all(ds["seatback_rot_deg"].values == 0.0)
    for k in ["t1_x_m", "t1_rot_deg", "head_rot_deg", "seatback_force_n", "head_restraint_force_n",
              "upper_neck_fx_n", "upper_neck_my_nm"]:
        a, b = ds_s[k].values, ds[k].values
        assert abs(a.max() - b.max()) <= 0.02 * np.abs(b).max(), k
        assert abs(a.min() - b.min()) <= 0.02 * np.abs(b).max(), k


def test_seat_back_carries_the_contact_reaction(seat_core):
    """Action = reaction: at rest the recliner's preload balances the occupant's push on
    the back plus the back's own weight (moment about the hinge)."""
    cm = seat_core
    sb = cm.env_body("seat_back")
    w = assemble.generalized_forces(cm, cm.q0, np.zeros(cm.ndof), mem=assemble._copy_mem(cm.mem0))
    assert abs(w["Q"][sb + 2]) < 1e-6 * cm.mass.sum() * G0
    # the back is loaded rearward by the occupant: the preload deflection is rearward
    assert -cm.jl[sb, dyn.JL_QREF] * cm.jl[sb, RL_K] > 10.0


# --------------------------------------------------------------------------- placement
def test_realised_placement_is_reported(seat_core):
    seat = seat_core.seat
    assert seat["backset_mm"] == pytest.approx(50.0, abs=1e-6)
    assert seat["height_mm"] == pytest.approx(-40.0, abs=1e-6)
    assert seat["back_angle_deg"] == pytest.approx(25.0)
    # the head restraint's front face really is 50 mm behind the back of the head
    base = seat_core.plane_names.index("head_restraint.front")
    hinge = seat_core.tree.jpos[seat_core.env_body("seat_back")]
    face_x_at = seat_core.contacts.pl_pt[base] + hinge
    assert face_x_at[0] == pytest.approx(seat["head_back_xz_mm"][0] * 1e-3 - 0.050, abs=1e-9)


def test_backset_override_moves_the_head_restraint():
    r = simulate("bmh50m", "generic_seat", overrides={"head_restraint.backset": 20})
    assert r.summary["seat"]["backset_mm"] == pytest.approx(20.0, abs=1e-6)


# --------------------------------------------------------------------------- behaviour
def _extension(r):
    """Largest head extension relative to T1 [deg] up to the end of head-restraint contact
    (whole run without contact)."""
    ds = r.responses
    t = ds["time_s"].values
    end = r.summary["events"]["head_restraint_contact_end_s"]
    win = t <= (t[-1] if end is None else end)
    return float(ds["head_rel_t1_rot_deg"].values[win].max())


def test_larger_backset_later_contact_more_extension_and_nic(backset_sweep):
    thrc = [backset_sweep[b].summary["criteria"]["T_HRC"]["value"] for b in (20, 60, 100)]
    nic = [backset_sweep[b].summary["criteria"]["NIC"]["value"] for b in (20, 60, 100)]
    ext = [_extension(backset_sweep[b]) for b in (20, 60, 100)]
    assert all(x is not None for x in thrc)
    assert thrc[0] < thrc[1] < thrc[2], thrc
    assert nic[0] < nic[1] < nic[2], nic
    # a close head restraint may hold the head from extending at all relative to T1 (0 deg:
    # the start value); the far one lets it extend
    assert ext[0] <= ext[1] <= ext[2] and ext[2] > ext[0] + 1.0, ext
    # the events and the criterion agree
    for b in (20, 60, 100):
        s = backset_sweep[b].summary
        assert s["events"]["head_restraint_contact_start_s"] == s["criteria"]["T_HRC"]["value"]
        assert s["criteria"]["NIC"]["t_end_basis"] == "T-HRC(end)"


@pytest.mark.parametrize("overrides", [{"head_restraint.enabled": False}, {"head_restraint.backset": 400}])
def test_no_head_restraint_contact_when_removed_or_far(overrides):
    # 400 mm is beyond the plausible 350 mm of real seats: forced (recorded as a warning)
    r = simulate("bmh50m", "generic_seat", overrides=overrides, force=True)
    assert np.all(r.responses["head_restraint_force_n"].values == 0.0)
    assert r.summary["events"]["head_restraint_contact_start_s"] is None
    assert r.summary["criteria"]["T_HRC"]["value"] is None


def test_softer_recliner_rotates_more():
    rot = []
    for k in (200.0, 100.0, 50.0):
        r = simulate("bmh50m", "generic_seat", overrides={"seat.bodies.seat_back.stiffness": k})
        rot.append(r.summary["seat"]["seatback_rot_max_deg"])
    assert rot[0] < rot[1] < rot[2], rot


def test_channels_present_without_a_seat_back_or_head_restraint(jari_core):
    ds = resp.compute_responses(assemble.run(jari_core, duration=0.02))
    for k in ("seatback_rot_deg", "head_restraint_force_n", "head_restraint_fx_n", "head_restraint_fz_n"):
        assert np.all(ds[k].values == 0.0)
    assert list(resp.CHANNELS)[-4:] == ["seatback_rot_deg", "head_restraint_force_n",
                                        "head_restraint_fx_n", "head_restraint_fz_n"]


def test_seat_parts_for_drawing(seat_core):
    import json

    ds = resp.compute_responses(assemble.run(seat_core, duration=0.02))
    parts = json.loads(ds.attrs["seat_parts"])
    roles = {p["role"] for p in parts}
    assert {"seat_back", "seat_pan", "floor", "head_restraint"} <= roles
    for p in parts:
        assert p["frame"] in ("sled", "seat_back") and p["kind"] in ("line", "polygon")
        assert len(p["x_m"]) == len(p["z_m"]) >= 2
    hr = next(p for p in parts if p["role"] == "head_restraint")
    assert hr["frame"] == "seat_back"
    assert json.loads(ds.attrs["seat_back_pivot_m"]) == pytest.approx([-0.220, 0.060])


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("path", BAD_ENVS, ids=[p.stem for p in BAD_ENVS])
def test_bad_seat_file_is_one_clear_error_and_nothing_written(path, tmp_path):
    expect = path.read_text().splitlines()[0].removeprefix("# expect: ")
    out = tmp_path / "run"
    with pytest.raises(BmhError) as exc:
        run_case(out, "bmh50m", path, plots=False, animation=False)
    msg = str(exc.value)
    assert re.search(expect, msg), msg
    assert "\n" not in msg
    assert not out.exists()


def test_bad_seat_file_via_cli_is_one_line(tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "bmh.cli.main", "run", str(DATA / "bad_envs" / "negative_backset.toml"),
                        "--out", str(out)], capture_output=True, text=True, check=False,
                       env={**__import__("os").environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")})
    assert p.returncode != 0
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "backset" in lines[0], p.stderr
    assert not out.exists()


def test_landmark_role_typo_is_refused():
    raw = tomllib.loads(resources.files("bmh.data").joinpath("models/bmh50m.toml").read_text())
    raw["points"]["t1sp"]["role"] = "t_1"
    with pytest.raises(BmhError, match=r"points\.t1sp\.role: 't_1', expected one of the landmark roles"):
        parse_model(raw)


def _hr_on_its_own_hinge(stiffness_nm_deg):
    raw = _raw_env()
    src = "estimate: test case -- head restraint on posts with their own hinge and spring"
    raw["seat"]["bodies"]["hr_frame"] = {
        "role": "head_restraint", "parent": "seat_back", "law": "recliner",
        "hinge": {"value": [-429.0, -569.0], "unit": "mm", "source": src},
        "mass": {"value": 0.2, "unit": "kg", "source": src},
        "cg": {"value": [-330.0, -690.0], "unit": "mm", "source": src},
        "inertia": {"value": 0.002, "unit": "kg*m^2", "source": src},
        "stiffness": {"value": stiffness_nm_deg, "unit": "N*m/deg", "source": src},
        "yield_moment": {"value": 1e8, "unit": "N*m", "source": src},
        "post_yield_stiffness": {"value": 0.0, "unit": "N*m/deg", "source": src},
        "damping": {"value": 1.0, "unit": "N*m*s/rad", "source": src},
    }
    raw["head_restraint"]["body"] = "hr_frame"
    m, _ = load_case("bmh50m", "generic_seat")
    env = parse_environment(raw, "hr_hinge")
    check_case(m, env)
    cm = assemble.equilibrate(assemble.build(m, env))
    return cm, resp.compute_responses(assemble.run(cm))


def test_head_restraint_on_its_own_hinge():
    """A head restraint on its own hinge and spring on the seat back: a very stiff spring
    is the rigid head restraint; a soft one lets it rotate rearward under the head."""
    rigid = simulate("bmh50m", "generic_seat").responses
    cm, stiff = _hr_on_its_own_hinge(2e4)  # light (0.2 kg) and stiff: omega dt ~ 1.3 < 2
    assert cm.parent[-1] == cm.env_body("seat_back") and cm.ndof == cm.parent.size + 2
    assert cm.seat["backset_mm"] == pytest.approx(50.0, abs=1e-6)
    assert np.abs(np.degrees(assemble.run(cm).q[:, -1] - cm.q0[-1])).max() < 0.05
    # peaks within 3 % -- the head-restraint force within 5 %: its peak is an impact spike
    # and the hinged frame adds its 0.2 kg above the seat back (3.9 % with the shipped
    # occupant, 3.9 % also at dt / 2: not a step-size effect)
    for k, tol in (("head_restraint_force_n", 0.05), ("head_rot_deg", 0.03), ("seatback_rot_deg", 0.03),
                   ("upper_neck_my_nm", 0.03)):
        a, b = stiff[k].values, rigid[k].values
        assert abs(a.max() - b.max()) <= tol * np.abs(b).max(), k
    cm_soft, soft = _hr_on_its_own_hinge(5.0)
    raw_soft = assemble.run(cm_soft)
    assert np.degrees(raw_soft.q[:, -1] - raw_soft.q[0, -1]).max() > 2.0  # pushed rearward
    assert soft["head_restraint_force_n"].values.max() > 0.0


def test_nested_seat_bodies_match_mujoco():
    """Seat back on its recliner with the head restraint on its own hinge on the seat back
    (a chain of two seat bodies) against MuJoCo: gravity and the springs' linear parts."""
    mujoco = pytest.importorskip("mujoco", reason="needs mujoco (test extra)")
    from bmh.io.mjcf import to_mjcf

    cm, _ = _hr_on_its_own_hinge(2.0)
    cm.jl[:, dyn.JL_TONE] = 0.0
    cm.jl[:, dyn.JL_LO] = np.where(cm.joints.code == 0, -100.0, cm.jl[:, dyn.JL_LO])
    cm.jl[:, dyn.JL_HI] = np.where(cm.joints.code == 0, 100.0, cm.jl[:, dyn.JL_HI])
    cm.jl[1:, dyn.JL_CA] = cm.jl[1:, dyn.JL_CB] = cm.jl[1:, dyn.JL_CC] = 0.0
    cm.jl[cm.nocc:, RL_MY] = 1e9
    cm.tab_a[:] = 0.0
    n = cm.ndof
    rng = np.random.default_rng(5)
    q0 = np.zeros(n)
    q0[3:] = cm.jl[1:, dyn.JL_QREF] + rng.uniform(-0.05, 0.05, n - 3)
    v0 = rng.uniform(-0.5, 0.5, n)
    dt = 1e-4
    raw = assemble.run(cm, duration=0.3, dt=dt, output_interval=dt, integrator="euler", q0=q0, v0=v0,
                       with_contact=False)
    mm = mujoco.MjModel.from_xml_string(to_mjcf(cm, timestep=dt, integrator="Euler"))
    d = mujoco.MjData(mm)
    d.qpos[:] = q0
    d.qvel[:] = v0
    mujoco.mj_forward(mm, d)
    out = [d.qpos.copy()]
    for _ in range(raw.t.size - 1):
        mujoco.mj_step(mm, d)
        out.append(d.qpos.copy())
    out = np.array(out)
    assert np.ptp(raw.q[:, -1]) > 0.002 and np.ptp(raw.q[:, -2]) > 0.005, (np.ptp(raw.q[:, -1]), np.ptp(raw.q[:, -2]))
    assert np.abs(out - raw.q).max() <= 1e-6, np.abs(out - raw.q).max()


def test_head_restraint_faces_push_only_what_lies_within_the_pad():
    """Each face of the head restraint (front, rounded upper and lower edges) is a half-space
    clipped to its extent along the face; a point far behind it lies beyond the pad, not in
    it. At Euro NCAP Rear-High with a 20 mm backset the head turns ~67 deg rearward over
    the pad and, before the depth limit, the lower edge's band swept through the head 0.26 m
    behind that face (5-7 kN, NIC 227). Recomputed here from the run's own poses: every head
    chord carrying force from a face lies at most the pad thickness behind it."""
    pulse = resources.files("bmh.data").joinpath("pulses/euroncap_high.csv")
    r = simulate("bmh50m", "generic_seat", overrides={"head_restraint.backset": 20.0}, pulse=str(pulse))
    raw, cm = r.raw, r.raw.cm
    c = cm.contacts
    hr_pairs = [k for k, (s, p) in enumerate(cm.pair_names) if cm.plane_roles[c.plane[k]] == "head_restraint"]
    thick = cm.env.head_restraint.thickness
    ws = cm.workspace()
    deepest, loaded = 0.0, 0
    for i in range(0, raw.t.size, 5):
        q = raw.q[i]
        dyn.kinematics(q, np.zeros_like(q), q, cm.tree, ws, False)
        for k in hr_pairs:
            if raw.cn[i, k] <= 0.0:
                continue
            pl, b = c.plane[k], c.body[k]
            pb = c.pl_body[pl]
            cq, sq = np.cos(ws.th[pb]), np.sin(ws.th[pb])
            n = np.array([cq * c.pl_n[pl, 0] - sq * c.pl_n[pl, 1], sq * c.pl_n[pl, 0] + cq * c.pl_n[pl, 1]])
            P = ws.o[pb] + np.array([cq * c.pl_pt[pl, 0] - sq * c.pl_pt[pl, 1], sq * c.pl_pt[pl, 0] + cq * c.pl_pt[pl, 1]])
            tv = np.array([-n[1], n[0]])
            cb, sb = np.cos(ws.th[b]), np.sin(ws.th[b])
            A, B = (ws.o[b] + np.array([cb * e[0] - sb * e[1], sb * e[0] + cb * e[1]]) for e in (c.a[k], c.b[k]))
            # the part of the chord inside the face's extent along the face (what it pushes)
            sA, sB = (A - P) @ tv, (B - P) @ tv
            lo, hi = c.pl_ext[pl]
            fs = sorted(np.clip([(lo - sA) / (sB - sA), (hi - sA) / (sB - sA)], 0.0, 1.0)) if sB != sA else [0.0, 1.0]
            for f in fs:
                x = A + f * (B - A)
                deepest = max(deepest, float((P - x) @ n))
            loaded += 1
    assert loaded > 100  # the head does load the pad
    assert 0.0 < deepest <= thick + 1e-9, deepest


def _one_pair_contact(depth_behind: float, bounded: bool, loaded: bool) -> float:
    """Normal force of one 20 mm segment ``depth_behind`` [m] behind a rigid face (linear
    law 1e5 Pa/m, breadth 0.1 m) whose depth limit is 20 mm; ``loaded``: the pair carried
    pressure in the last accepted step."""
    from bmh.laws import N_CL

    claw = np.zeros((1, N_CL))
    claw[0, :] = [1e5, 0.0, 0.5, 0.0, 1e6, 0.0, 0.0, 0.05, 0.005]
    contacts = dyn.Contacts(
        np.array([0]), np.array([[0.0, -0.01]]), np.array([[0.0, 0.01]]), np.array([0.1]), np.array([0]),
        np.array([0]), np.array([[depth_behind, 0.0]]), np.array([[1.0, 0.0]]), claw, np.array([-1]),
        np.array([[-1.0, 1.0]]), np.array([bounded]), np.array([-1]), np.array([0.02]))
    p0 = 1e5 * depth_behind if loaded else 0.0
    mem = dyn.Memory(np.full((1, 2), p0), np.full((1, 2), depth_behind if loaded else -1.0), np.full(1, np.nan),
                     np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1))
    ws = dyn.make_workspace(1, 1)
    ws.cth[0] = 1.0
    dyn.contact_forces(contacts, mem, False, ws)
    return float(ws.cn[0])


def test_a_bounded_face_takes_no_new_contact_beyond_its_depth_but_keeps_a_loaded_one():
    # 10 mm behind, inside the 20 mm limit: 1e5 Pa/m x 0.01 m = 1 kPa over 20 mm x 0.1 m = 2 N
    assert _one_pair_contact(0.010, bounded=True, loaded=False) == pytest.approx(2.0, rel=1e-6)
    # first seen 50 mm behind a bounded face: beyond the part, no contact
    assert _one_pair_contact(0.050, bounded=True, loaded=False) == 0.0
    # a contact that already carried pressure keeps it when pushed deeper (the pad bottoms out)
    assert _one_pair_contact(0.050, bounded=True, loaded=True) == pytest.approx(10.0, rel=1e-6)
    # an unbounded plane has no depth limit
    assert _one_pair_contact(0.050, bounded=False, loaded=False) == pytest.approx(10.0, rel=1e-6)


def test_pelvis_rests_on_the_jari_seat_back_through_the_buttock_surface():
    """S6 is the buttocks' free surface 40 mm behind the sacral line that continues S5
    (its source line), with its own law; on the shipped JARI start it carries the pelvis's
    seat-back load (the lumbar region above it, S5, clears the flat back) -- with S6 on the
    sacral line the pelvis stood 27-39 mm in front of the back (issue 10)."""
    raw = tomllib.loads(resources.files("bmh.data").joinpath("models/bmh50m_first_estimate.toml").read_text())
    s6 = raw["contact_surfaces"]["s6"]
    line = np.array([[-150.0, -20.0], [-120.0, 60.0]])  # the sacral line (SAE x, z; mm)
    d = line[1] - line[0]
    n = np.array([-d[1], d[0]]) / np.hypot(*d)  # perpendicular, rearward (-x)
    assert n[0] < 0
    for edge, p in (("top", line[0]), ("bottom", line[1])):
        assert np.allclose(s6[edge]["value"], p + 40.0 * n, atol=0.1), edge
    assert s6["law"] == "buttock" and "buttock" in raw["contact_laws"]
    still = simulate("bmh50m", "jari", at_rest=True, duration_s=0.01, criteria=False)
    cn0 = dict(zip(still.raw.cm.pair_names, still.raw.cn[0]))
    assert cn0[("s6", "seat_back")] > 1.0
    assert cn0[("s5", "seat_back")] == 0.0
    assert still.summary["seat_contact"]["pelvis_on_back"]["initial_force_n"] == pytest.approx(cn0[("s6", "seat_back")])
