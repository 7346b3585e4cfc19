"""Scaled occupants (bmh.model.scale, `bmh scale`): targets, laws, round trip, similarity."""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from bmh.cli.main import main
from bmh.core import assemble
from bmh.errors import InputError
from bmh.model import load_model
from bmh.model import scale as sc
from bmh.model.load import parse_environment, parse_model
from bmh.run import simulate

MEMBERS = ("05f", "50f", "95m")
TINY = Path(__file__).parent / "data" / "models" / "tiny.toml"


def _raw(path: str) -> dict:
    return tomllib.loads(resources.files("bmh.data").joinpath(path).read_text())


def _params(spec) -> dict:
    return {p.path: p for p in spec.parameters}


# ----------------------------------------------------------------------------- targets
@pytest.mark.parametrize("member", MEMBERS)
def test_builtin_member_mass_and_stature_meet_targets(member):
    spec = load_model(f"bmh{member}")
    tgt = sc.FAMILY[member]
    assert spec.total_mass == pytest.approx(tgt.mass_kg, rel=1e-5)
    assert sc.model_stature(spec) == pytest.approx(tgt.stature_m, rel=1e-5)


def test_targets_from_the_sources():
    # hand-computed from protocols-seats-scaling §6.1: 108.0 lb, 59.1 in; AnyBody laws
    assert sc.FAMILY["05f"].mass_kg == pytest.approx(108.0 * 0.45359237, abs=0.02)
    assert sc.FAMILY["05f"].stature_m == pytest.approx(59.1 * 0.0254, abs=0.001)
    assert sc.FAMILY["50f"].mass_kg == pytest.approx(58.0)
    assert sc.FAMILY["50f"].stature_m == pytest.approx(1.61)
    assert sc.FAMILY["95m"].mass_kg == pytest.approx(74 + 11.5 * 1.64)
    assert sc.FAMILY["95m"].stature_m == pytest.approx(1.75 + 0.068 * 1.64)
    assert sc.model_stature(load_model("bmh50m")) == pytest.approx(1.753)


def test_builtin_files_are_what_the_command_writes():
    for m in MEMBERS:
        text, _ = sc.scale_occupant("bmh50m", m)
        assert text == resources.files("bmh.data").joinpath(f"models/bmh{m}.toml").read_text(), m


@pytest.mark.parametrize("member", MEMBERS)
def test_every_scaled_parameter_says_how(member):
    ref, new = _params(load_model("bmh50m")), _params(load_model(f"bmh{member}"))
    assert set(ref) == set(new)
    unscaled = ("rom", "arc", "damping_t1", "damping_t2", "damping_t3", "damping_t4", "unloading_ratio",
                "friction", "friction_velocity", "limit_rate_lower", "limit_rate_upper", "normal_angle")
    for path, p in new.items():
        key = path.rsplit(".", 1)[1]
        if key in unscaled or (path.startswith("contact_laws") and key == "damping"):
            assert p.value == ref[path].value and p.source == ref[path].source, path
        else:
            assert p.source.startswith("DERIVED: scaled from bmh50m by "), path
            assert p.source.endswith(f"; original: {ref[path].source}"), path


# ----------------------------------------------------------------------------- laws
def test_laws_on_the_05f_by_hand():
    ref, f = _params(load_model("bmh50m")), _params(load_model("bmh05f"))
    _text, rep = sc.scale_occupant("bmh50m", "05f")
    lam, lam_n = rep["lambda_L"], rep["lambda_N"]
    # neck scale of the 5th female = sqrt(FMVSS 208 tension intercepts 4287 / 6806 N), and
    # the moment intercepts agree with lambda^3 (155 / 310 N m)
    assert lam_n == pytest.approx(math.sqrt(4287 / 6806), rel=1e-9)
    assert lam_n**3 == pytest.approx(155 / 310, rel=0.005)

    def v(p, key):
        return p[key].value

    assert v(f, "joints.t3.stiffness") == pytest.approx(565.0 * lam**3, rel=1e-5)
    assert v(f, "joints.t3.damping_a") == pytest.approx(v(ref, "joints.t3.damping_a") * lam**4, rel=1e-5)
    assert v(f, "neck_defaults.stiffness") == pytest.approx(v(ref, "neck_defaults.stiffness") * lam_n**3, rel=1e-5)
    assert v(f, "joints.oc_c1.damping_a") == pytest.approx(v(ref, "joints.oc_c1.damping_a") * lam_n**4, rel=1e-5)
    # unscaled: ROMs, activation times, dimensionless contact terms
    for key in ("joints.t3.rom", "neck_defaults.rom", "joints.t3.damping_t1", "contact_laws.torso.friction",
                "contact_laws.torso.unloading_ratio", "contact_laws.torso.damping"):
        assert v(f, key) == v(ref, key), key
    # tissue pressure rule
    assert v(f, "contact_laws.torso.loading_linear") == pytest.approx(v(ref, "contact_laws.torso.loading_linear") / lam, rel=1e-5)
    assert v(f, "contact_laws.torso.loading_quadratic") == pytest.approx(v(ref, "contact_laws.torso.loading_quadratic") / lam**2, rel=1e-5)
    assert v(f, "contact_laws.torso.unloading_offset") == pytest.approx(5.0 * lam, rel=1e-5)
    # masses: Hybrid III 5th-female head fraction 8.23 / 108.03 lb of 49.0 kg
    head = load_model("bmh05f").bodies[load_model("bmh05f").body_index("head")]
    assert head.mass == pytest.approx(49.0 * 8.23 / 108.03, rel=1e-5)
    lam_m = head.mass / 4.6
    assert v(f, "bodies.head.inertia") == pytest.approx(0.0269 * lam_m * lam**2, rel=1e-5)
    lam_m_torso = rep["lambda_m"]["torso"]
    assert v(f, "contact_surfaces.s1.breadth") == pytest.approx(350.0 * math.sqrt(lam_m_torso / lam), rel=1e-5)
    # a scaled length: thigh length hip-knee x lambda_L
    s50, s05 = load_model("bmh50m"), load_model("bmh05f")
    d = [np.linalg.norm(np.subtract(s.joint("knee").centre, s.joint("hip").centre)) for s in (s50, s05)]
    assert d[1] == pytest.approx(d[0] * lam, rel=1e-5)


def test_male_scaling_uses_one_mass_ratio():
    s50, s95 = load_model("bmh50m"), load_model("bmh95m")
    ratios = [b2.mass / b1.mass for b1, b2 in zip(s50.bodies, s95.bodies)]
    assert np.ptp(ratios) < 1e-5 and ratios[0] == pytest.approx(sc.FAMILY["95m"].mass_kg / 74.175, rel=1e-5)


def test_round_trip_50m_05f_50m(tmp_path):
    p05 = tmp_path / "x05f.toml"
    sc.write_scaled_occupant(p05, "bmh50m", "05f")
    back = tmp_path / "back50m.toml"
    sc.write_scaled_occupant(back, p05, "50m")
    ref, new = _params(load_model("bmh50m")), _params(load_model(back))
    assert set(ref) == set(new)
    for path, p in ref.items():
        a, b = np.atleast_1d(np.asarray(p.value, float)), np.atleast_1d(np.asarray(new[path].value, float))
        # 5e-5: the way back re-derives its ratios from the scaled file, whose values are
        # written to 6 significant digits (two roundings, each amplified by a cubed ratio)
        np.testing.assert_allclose(b, a, rtol=5e-5, atol=1e-3 if p.unit == "mm" else 0, err_msg=path)
        if p.bounds is not None:
            np.testing.assert_allclose(new[path].bounds, p.bounds, rtol=5e-5, err_msg=path)


# ----------------------------------------------------------------------------- runs
# A run that blows up is an error of simulate itself (never a result of NaNs), so these tests
# check what a scaled occupant must do, each for a stated reason.
JARI_DV_KMH = 9.3  # the JARI sled test of the paper (Himmetoglu 2009, Ono/Davidsson 1999)
MID = str(resources.files("bmh.data").joinpath("pulses/euroncap_mid.csv"))  # Euro NCAP Rear-Mid, 16 km/h
_RUNS: dict = {}


def _run(member: str, env: str, pulse: str | None = None):
    key = (member, env, pulse)
    if key not in _RUNS:
        _RUNS[key] = simulate(f"bmh{member}", env, pulse=pulse) if pulse else simulate(f"bmh{member}", env)
    return _RUNS[key]


def _whiplash_motion(r, dv_kmh: float) -> None:
    """The motion every rear-impact volunteer shows (the paper's Figs. 11-13): the pulse
    delivers its delta-v, the upper neck retracts (OC behind T1) and the head extends
    relative to T1 (positive: rearward, docs/conventions.md)."""
    assert r.summary["pulse"]["delta_v_kmh"] == pytest.approx(dv_kmh, abs=0.05)
    assert r.summary["peaks"]["oc_rel_t1_x_m"]["min"] < -0.01
    assert r.summary["peaks"]["head_rel_t1_rot_deg"]["max"] > 10.0
    nic = r.summary["criteria"]["NIC"]["value"]
    assert nic is not None and nic > 0  # a rearward head-T1 velocity makes NIC positive


@pytest.mark.parametrize("member", MEMBERS)
def test_member_sits_in_equilibrium_on_jari_and_runs(member):
    name = f"bmh{member}"
    still = simulate(name, "jari", at_rest=True, duration_s=0.05, criteria=False)
    assert np.max(np.abs(still.raw.q - still.raw.q[0])) < 1e-6  # at rest: stays
    # seated like bmh50m: leaning on the seat back at t = 0, not pitched off it
    back = [i for i, (_s, pl) in enumerate(still.raw.cm.pair_names) if pl == "seat_back"]
    assert still.raw.cn[0, back].sum() > 0.05 * 9.81 * still.model.total_mass  # > 5 % of weight
    assert abs(np.degrees(still.raw.cm.q0[2])) < 1.0
    _whiplash_motion(_run(member, "jari"), JARI_DV_KMH)


@pytest.mark.parametrize("member", MEMBERS)
def test_member_runs_16kmh_pulse(member):
    _whiplash_motion(_run(member, "jari", MID), 16.0)


@pytest.mark.parametrize("pulse", [None, MID], ids=["jari", "rear_mid"])
def test_seat_back_force_scales_with_the_occupant_mass(pulse):
    # Newton on the rigid JARI seat: the same pulse accelerates every member the same way, so
    # the seat-back force per kg of occupant is nearly the same across the family (it differs
    # only by posture and tissue laws): within 15 % of bmh50m's, and heavier pushes harder
    runs = {m: _run(m, "jari", pulse) for m in (*MEMBERS, "50m")}
    peak = {m: float(r.responses["seatback_force_n"].max()) for m, r in runs.items()}
    per_kg = {m: peak[m] / runs[m].model.total_mass for m in runs}
    for m in MEMBERS:
        assert per_kg[m] == pytest.approx(per_kg["50m"], rel=0.15), (m, per_kg)
    by_mass = sorted(runs, key=lambda m: runs[m].model.total_mass)
    assert [peak[m] for m in by_mass] == sorted(peak.values()), peak


def test_generic_seat():
    hr_peak = {}
    for m in MEMBERS:
        still = simulate(f"bmh{m}", "generic_seat", at_rest=True, duration_s=0.05, criteria=False)
        assert np.max(np.abs(still.raw.q - still.raw.q[0])) < 1e-6
        r = _run(m, "generic_seat")
        # every member's head reaches the head restraint during the run, and a heavier head
        # (Hybrid III fractions: 05f < 50f < 95m) loads it harder under the same pulse
        assert r.summary["events"]["head_restraint_contact_start_s"] is not None, m
        hr_peak[m] = float(r.responses["head_restraint_force_n"].max())
    head = {m: load_model(f"bmh{m}").bodies[load_model(f"bmh{m}").body_index("head")].mass for m in MEMBERS}
    by_head = sorted(MEMBERS, key=head.__getitem__)
    assert [hr_peak[m] for m in by_head] == sorted(hr_peak.values()) and min(hr_peak.values()) > 0, hr_peak


# ----------------------------------------------------------------------------- similarity
def _scale_env(raw: dict, lam: float) -> dict:
    out = copy.deepcopy(raw)
    for pl in out["seat"]["planes"].values():
        pl["point"]["value"] = [c * lam for c in pl["point"]["value"]]
        if "extent" in pl:
            pl["extent"]["value"] = [c * lam for c in pl["extent"]["value"]]
    return out


def _similar_runs(mraw, eraw, lam, lam_t, *, contact=True, duration=0.3, dt=1e-4):
    """(reference run, run of the model scaled by exact similarity under the scaled pulse)."""
    lam_a = lam / lam_t**2
    out = []
    for s, st, sa in ((1.0, 1.0, 1.0), (lam, lam_t, lam_a)):
        m = parse_model(sc.similarity_scale_document(mraw, s, s**3, st))
        e = parse_environment(_scale_env(eraw, s))
        cm = assemble.build(m, e)
        # the same pulse table on the scaled time base
        cm = dataclasses.replace(cm, tab_dt=cm.tab_dt * st, tab_a=cm.tab_a * sa)
        if contact:
            cm = assemble.equilibrate(cm)
            q0 = None
        else:
            q0 = np.zeros(cm.ndof)
            q0[3:] = np.linspace(0.15, -0.1, cm.ndof - 3)  # released from a deflected posture
        out.append(assemble.run(cm, duration=duration * st, dt=dt * st, output_interval=dt * st,
                                q0=q0, with_contact=contact))
    return out


def _similarity_errors(a, b, lam, lam_t):
    """Largest deviation from the predicted factors, relative to the channel's peak."""
    lam_m, lam_a = lam**3, lam / lam_t**2

    def rel(x_ref, x, f):
        peak = np.max(np.abs(f * x_ref))
        return np.max(np.abs(x - f * x_ref)) / peak if peak > 0 else np.max(np.abs(x))

    return max(rel(a.q[:, :2], b.q[:, :2], lam),  # root position x lam
               rel(a.q[:, 2:], b.q[:, 2:], 1.0),  # angles x 1
               rel(a.F, b.F, lam_m * lam_a),  # forces x m a
               rel(a.T, b.T, lam_m * lam_a * lam),  # moments x m a l
               rel(a.cn, b.cn, lam_m * lam_a))  # contact forces


def _tiny_linear() -> dict:
    raw = tomllib.loads(TINY.read_text())
    for j in [*raw["joints"].values(), raw["neck_defaults"]]:
        if "stiffness" in j:  # end stop = in-ROM stiffness, no hardening: linear joint laws
            j["end_stiffness"]["value"] = j["stiffness"]["value"]
            j["end_hardening"]["value"] = 0.0
    return raw


def test_similarity_tiny_linear_no_contact_froude():
    # gravity present: exact similarity needs accelerations x 1 (Froude): lengths x lam,
    # time x sqrt(lam), masses x lam^3 -> forces x lam^3, moments x lam^4
    lam = 0.8
    env = _raw("environments/jari_rigid_seat.toml")
    env["contacts"]["pairs"] = [["back", "seat_back"]]  # not evaluated: contact off
    env.pop("posture")
    a, b = _similar_runs(_tiny_linear(), env, lam, math.sqrt(lam), contact=False, duration=0.2)
    assert np.max(np.abs(a.q[:, 2:])) > 0.01  # it moves
    assert _similarity_errors(a, b, lam, math.sqrt(lam)) < 1e-9


def test_similarity_full_model_on_jari_froude():
    lam = 0.86
    mraw, eraw = _raw("models/bmh50m.toml"), _raw("environments/jari_rigid_seat.toml")
    a, b = _similar_runs(mraw, eraw, lam, math.sqrt(lam))
    # stated tolerance 1e-9 of the peak: only the two equilibrium solves (residual < 1e-9
    # of body weight) and round-off differ
    assert _similarity_errors(a, b, lam, math.sqrt(lam)) < 1e-9


def test_similarity_breaks_under_gravity_with_length_time_scaling():
    # negative control: time x lam, acceleration x 1/lam (lambda_E = 1) is not similar with
    # gravity unscaled -- the comparison must see it
    lam = 0.86
    mraw, eraw = _raw("models/bmh50m.toml"), _raw("environments/jari_rigid_seat.toml")
    a, b = _similar_runs(mraw, eraw, lam, lam)
    assert _similarity_errors(a, b, lam, lam) > 0.01


# ----------------------------------------------------------------------------- thresholds
def test_occupant_thresholds():
    male = sc.occupant_thresholds("95m")
    assert "female_proposal" not in male and male["male_limits"]["NIC"]["rear_mid"]["hpl"] == 11.0
    fem = sc.occupant_thresholds("05f")
    prop = fem["female_proposal"]
    assert prop["status"] == "proposal"
    assert prop["NIC"]["rear_mid"]["hpl"] == pytest.approx(8.8)  # 11 x 0.8
    assert prop["NIC"]["rear_high"]["capping"] == pytest.approx(20.4)  # 25.5 x 0.8
    assert prop["Nkm_intercepts"]["shear_anterior_n"] == pytest.approx(507.0)  # 845 x 0.6
    assert prop["Nkm_intercepts"]["moment_extension_nm"] == pytest.approx(28.5)  # 47.5 x 0.6
    assert sc.occupant_thresholds(sex="female")["female_proposal"]["status"] == "proposal"
    assert sc.occupant_sex("bmh50f") == "female" and sc.occupant_sex("bmh95m") == "male"
    assert sc.occupant_sex("my_model") is None


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, msg", [
    (["--to", "07f"], "unknown family member"),
    (["--mass-kg", "-5", "--stature-m", "1.6"], "--mass-kg -5.0: expected a positive number"),
    (["--mass-kg", "60", "--stature-m", "0"], "--stature-m 0.0: expected a positive number"),
    (["--mass-kg", "60", "--stature-m", "1.30"], "outside the range of the scaling laws"),
    (["--mass-kg", "60", "--stature-m", "2.10"], "outside the range of the scaling laws"),
    (["--mass-kg", "60"], "give --to MEMBER"),
])
def test_bad_input_one_line_error(tmp_path, capsys, args, msg):
    out = tmp_path / "x.toml"
    assert main(["scale", "bmh50m", *args, "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_source_without_the_bmh_segments_is_refused(tmp_path, capsys):
    out = tmp_path / "t.toml"
    assert main(["scale", str(TINY), "--to", "05f", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert "family scaling needs exactly the bmh bodies" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_cli_custom_size_and_no_overwrite(tmp_path, capsys):
    out = tmp_path / "my.toml"
    assert main(["scale", "bmh50m", "--mass-kg", "61", "--stature-m", "1.62", "--sex", "female",
                 "--out", str(out)]) == 0
    spec = load_model(out)
    assert spec.name == "my" and spec.total_mass == pytest.approx(61, rel=1e-5)
    assert sc.model_stature(spec) == pytest.approx(1.62, rel=1e-5)
    before = out.read_text()
    assert main(["scale", "bmh50m", "--to", "05f", "--out", str(out)]) == 1
    assert "exists" in capsys.readouterr().err and out.read_text() == before
    assert main(["scale", "bmh50m", "--to", "05f", "--out", str(out), "--overwrite"]) == 0
    assert load_model(out).name == "bmh05f"
    foreign = tmp_path / "mine.toml"
    foreign.write_text("# my own occupant\n")
    assert main(["scale", "bmh50m", "--to", "05f", "--out", str(foreign), "--overwrite"]) == 1
    assert "not written by bmh scale" in capsys.readouterr().err
    assert foreign.read_text() == "# my own occupant\n"
    with pytest.raises(InputError):
        sc.target_from_name("99x")
