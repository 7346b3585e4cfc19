"""Component validation: joint laws vs segment data, physiological stiffness bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bmh.validation import components as comp


def _law(k, tone=0.0, lo=-10.0, hi=10.0, kend=None):
    law = {"k": k, "lo": math.radians(lo), "hi": math.radians(hi), "kend": kend or 10 * k, "khard": 0.0,
           "tone_nm": tone}
    law["e0_rad"] = tone / k  # linear inside the ROM: joint_static_torque(e0) = k e0 = tone
    return law


def test_model_rotation_of_a_linear_law_is_moment_over_stiffness():
    # 2 N m flexion on a 57.2958 N m/rad (1 N m/deg) joint: 2 deg flexion, whatever the tone
    k = 180.0 / math.pi
    for tone in (0.0, 1.5, -2.0):
        th = comp.model_rotation_deg([_law(k, tone)], np.array([2.0, -3.0, 0.0]))
        np.testing.assert_allclose(th, [2.0, -3.0, 0.0], atol=2e-3)
    # two joints in series under the same moment: the rotations add (1 + 0.5 N m/deg)
    th = comp.model_rotation_deg([_law(k), _law(2 * k, 0.7)], np.array([1.0]))
    np.testing.assert_allclose(th, [1.5], atol=2e-3)


def test_model_rotation_past_the_end_stop():
    # ROM +-10 deg from e0 = 0: a 1 N m/deg joint takes 10 N m at 10 deg, then kend = 5 N m/deg
    k = 180.0 / math.pi
    law = _law(k, kend=5 * k)
    th = comp.model_rotation_deg([law], np.array([-20.0]))  # 20 N m extension
    np.testing.assert_allclose(th, [-(10.0 + 10.0 / 5.0)], atol=5e-3)
    # the inverse gives the moment back
    np.testing.assert_allclose(comp.model_moment_nm([law], th), [-20.0], atol=0.05)


def test_secant_and_tangent_by_hand():
    c = comp.SegmentCurve("x", "C4-C5", "extension", "mean", np.array([0.0, -1.0, -2.0, -4.0]),
                          np.array([-0.5, -2.0, -3.0, -4.0]))
    sec, tan = comp._secant_and_tangent(c)
    assert sec == pytest.approx(4.0 / 4.0)
    assert tan == pytest.approx((4.0 - 2.0) / (4.0 - 3.0))  # from the last point <= 2 N m


def test_segment_data_loaded_with_every_level():
    curves = comp.load_segment_data()
    labels = {c.label for c in curves}
    for lvl in ("C0-C1", "C1-C2", "C2-C3", "C3-C4", "C4-C5", "C5-C6", "C6-C7"):
        assert f"Panjabi2001 {lvl} extension" in labels
    for lvl in ("C0-C2", "C4-C5", "C6-C7"):
        assert f"Nightingale2007 {lvl} flexion" in labels
    assert "Yamamoto1989 L1-L5 (series) flexion" in labels
    # Panjabi C2-C3 at -1 N m: -2.73 deg (data file)
    c = next(c for c in curves if c.label == "Panjabi2001 C2-C3 extension")
    k = int(np.argmin(c.moment_nm))
    assert c.rotation_deg[k] == pytest.approx(-2.73384)


def test_physiological_bounds_from_the_data():
    b = comp.physiological_stiffness_bounds()
    # C4-C5: lowest secant = Panjabi flexion 1.00919 N m / 5.51935 deg; upper = 2 x the
    # Nightingale flexion end tangent (3.51238 - 1.51033) / (8.74521 - 6.4681)
    assert b["C4-C5"]["lower_nm_per_deg"] == pytest.approx(1.00919 / 5.51935, rel=1e-6)
    assert b["C4-C5"]["upper_nm_per_deg"] == pytest.approx(2 * (3.51238 - 1.51033) / (8.74521 - 6.4681), rel=1e-6)
    for lvl, x in b.items():
        assert 0 < x["lower_nm_per_rad"] < x["upper_nm_per_rad"], lvl
        # in-vivo bounds of a cervical level stay below ~5 N m/deg (~290 N m/rad)
        assert x["upper_nm_per_rad"] < 300.0, lvl


@pytest.fixture(scope="module")
def shipped():
    return comp.segment_comparison("bmh50m", "jari")


def test_shipped_comparison_rows_and_plot(shipped, tmp_path):
    assert len(shipped["rows"]) >= 20
    for r in shipped["rows"]:
        # an RMS over the curve's points is at least the one point at the largest moment
        # divided by sqrt(points), and it is finite (NaN fails the comparison)
        at_max = abs(r["model_rotation_at_max_deg"] - r["data_rotation_at_max_deg"])
        assert r["rms_rotation_deg"] >= at_max / np.sqrt(r["points"]) - 1e-12, r["data"]
    p = comp.write_segment_plot(shipped, tmp_path / "segments.png")
    from PIL import Image

    with Image.open(p) as im:  # a readable PNG with drawn content (not a blank canvas)
        grey = np.asarray(im.convert("L"), dtype=float)
    assert grey.shape[0] > 300 and grey.shape[1] > 300 and np.mean(grey < 200) > 0.01


def test_shipped_lower_neck_unloaded_position_near_the_posture(shipped):
    """The unloaded position e0 (tone / stiffness) of C2-C3 ... C7-T1 lies within 2 deg of
    the posture: the posture-holding tone does not preload the lower neck far into its range."""
    lower = [s for s in shipped["stiffness"] if s["joint"] not in ("oc_c1", "c1_c2")]
    assert len(lower) == 6 and all(abs(s["e0_deg"]) < 2.0 for s in lower), [(s["joint"], s["e0_deg"]) for s in lower]


@pytest.mark.xfail(strict=True, reason=(
    "issue 10 open: the 2026-12-19 recalibration puts OC-C1 / C1-C2 at 18.9 N m/rad (in-vivo bounds 4.6-84.8; "
    "5.0 before), so the tone that holds the head in the posture (0.5-0.7 N m) preloads them 1.6 / 2.1 deg "
    "(6-8 deg before) -- C1-C2 still just beyond 2 deg (docs/calibration.md)"))
def test_shipped_upper_neck_unloaded_position_near_the_posture(shipped):
    upper = [s for s in shipped["stiffness"] if s["joint"] in ("oc_c1", "c1_c2")]
    assert len(upper) == 2 and all(abs(s["e0_deg"]) < 2.0 for s in upper), [(s["joint"], s["e0_deg"]) for s in upper]


def test_shipped_neck_within_physiological_bounds(shipped):
    """No cervical level of the shipped model is stiffer (or softer) than its in-vivo bounds
    from the segment data -- the bounds of the calibration's starting file guarantee it
    for the calibrated values; checked here against the bounds recomputed from the data."""
    bad = [s["joint"] for s in shipped["stiffness"] if not s["within"]]
    assert bad == []
    assert len(shipped["stiffness"]) == 8  # OC-C1 ... C7-T1


def test_shipped_end_stops_stiffer_than_joints(shipped):
    bad = [s["joint"] for s in shipped["stiffness"] if not s["end_stop_stiffer_than_joint"]]
    assert bad == []


# --------------------------------------------------------------------------- fixed root
DATA = __import__("pathlib").Path(__file__).parent / "data"


def test_fixed_root_pendulum_matches_the_analytic_solution():
    """A pendulum (m = 1 kg, CG 0.2 m below the hinge, I_cg = 0.002 kg m^2, k = 1 N m/rad)
    on a root welded to a base that accelerates at a0 = 0.5 m/s^2 from t = 0: in the base
    frame the field -m a0 swings it about theta* = -m a0 l / (m g l + k):
    theta(t) = theta* (1 - cos(w t)), w^2 = (m g l + k) / (I_cg + m l^2). The root never moves."""
    from bmh.core import assemble
    from bmh.model import load_case
    from bmh.units import G0

    m, e = load_case(DATA / "fixed_root_pendulum.toml", DATA / "fixed_root_env.toml")
    assert e.root_fixed
    cm = assemble.equilibrate(assemble.build(m, e))
    raw = assemble.run(cm, with_contact=False)
    theta, t = raw.q[:, 3], raw.t
    K = 1.0 * G0 * 0.2 + 1.0
    w = math.sqrt(K / (0.002 + 1.0 * 0.2 ** 2))
    ts = -1.0 * 0.5 * 0.2 / K
    np.testing.assert_allclose(theta, ts * (1 - np.cos(w * t)), atol=5e-3 * abs(ts))  # 0.5 %: the linearisation (theta ~ 4 deg)
    assert np.abs(raw.q[:, :3]).max() == 0.0 and np.abs(raw.v[:, :3]).max() == 0.0


def test_head_neck_model_is_bmh50m_s_neck():
    """head_neck.toml copies bmh50m's T1..head bodies and neck joint laws (stiffness, ROM,
    end stops, passive damping level)."""
    from bmh.model import load_model

    full, hn = load_model("bmh50m"), load_model("head_neck")
    for b in hn.bodies:
        fb = full.bodies[full.body_index(b.name)]
        assert (b.mass, b.cg, b.inertia) == (fb.mass, fb.cg, fb.inertia), b.name
    for j in hn.joints:
        fj = full.joint(j.name)
        assert (j.stiffness, j.rom, j.end_stiffness, j.end_hardening, j.centre) == (
            fj.stiffness, fj.rom, fj.end_stiffness, fj.end_hardening, fj.centre), j.name
        assert j.damping == (fj.damping[0],) * 3, j.name  # passive: the pre-activation level throughout


@pytest.fixture(scope="module")
def stemper():
    return comp.stemper_case()


def test_stemper_case_runs_on_a_fixed_t1(stemper):
    raw = stemper["result"].raw
    assert np.abs(raw.q[:, :3]).max() == 0.0  # T1 welded to the mini-sled
    # the 2.6 m/s pulse file integrates to 2.385 m/s (data README)
    assert stemper["pulse"]["delta_v_kmh"] / 3.6 == pytest.approx(2.385, abs=0.005)
    sc = stemper["scores"]
    assert set(sc) == set(comp.STEMPER_QUANTITIES)
    for q, s in sc.items():
        assert 0.0 <= s["iso18571"] <= 1.0 and 0.0 <= s["inside_fraction"] <= 1.0, q
    # the head extends and moves rearward relative to T1
    assert sc["head-T1_angle"]["model_peak"] > 5.0
    assert sc["head-T1_retraction"]["model_peak"] < -5.0


def test_corridor_inside_fraction_by_hand():
    import xarray as xr

    t = np.arange(0, 0.1001, 0.001)
    cor = {"head-T1_angle": {"time_s": t, "lower": 100 * t, "upper": 100 * t + 2.0, "mean": 100 * t + 1.0}}
    y = np.where(t < 0.05, 100 * t + 1.0, 100 * t + 5.0)  # inside for the first 50 samples
    ds = xr.Dataset({"head_rel_t1_rot_deg": ("time_s", y)}, coords={"time_s": t})
    s = comp.stemper_scores(ds, cor)["head-T1_angle"]
    assert s["inside_fraction"] == pytest.approx(50 / 101)
    exact = comp.stemper_scores(xr.Dataset({"head_rel_t1_rot_deg": ("time_s", 100 * t + 1.0)},
                                           coords={"time_s": t}), cor)["head-T1_angle"]
    assert exact["iso18571"] == pytest.approx(1.0) and exact["inside_fraction"] == 1.0


def test_cli_run_head_neck_writes_the_stemper_channels(tmp_path):
    import csv

    from bmh.cli.main import main

    pulse = tmp_path / "t1.csv"
    pulse.write_text((__import__("importlib").resources.files("bmh") / "data/experiments/stemper2004_2p6_t1_pulse.csv").read_text())
    out = tmp_path / "hn"
    rc = main(["run", "head_neck", "--pulse", str(pulse), "--out", str(out), "--no-animation"])
    assert rc in (0, None)
    with (out / "responses.csv").open() as fh:
        head = next(csv.reader(fh))
    assert "head_rel_t1_rot_deg" in head and "head_cg_rel_t1_x_m" in head
    import json
    s = json.loads((out / "summary.json").read_text())
    assert s["model"]["name"] == "head_neck" and s["environment"]["name"] == "head_neck_stemper2004"


def test_head_neck_overrides_of_the_shipped_model_change_nothing(stemper):
    """head_neck is bmh50m's neck: giving it bmh50m's neck again reproduces the case."""
    again = comp.stemper_case(overrides=comp.head_neck_overrides("bmh50m"))
    for q, s in stemper["scores"].items():
        assert again["scores"][q]["iso18571"] == pytest.approx(s["iso18571"], abs=1e-12), q


def test_physiological_first_estimate_inside_the_bounds():
    """bmh50m_physio_first_estimate (the start of a recalibration): every cervical level
    inside its in-vivo bounds, every end stop stiffer than its joint."""
    r = comp.segment_comparison("bmh50m_physio_first_estimate", "jari_first_estimate")
    assert [s["joint"] for s in r["stiffness"] if not s["within"]] == []
    assert [s["joint"] for s in r["stiffness"] if not s["end_stop_stiffer_than_joint"]] == []
    # its file bounds lie inside the per-level bounds derived from the data (rounded to 0.1)
    from bmh.model import load_model

    m = load_model("bmh50m_physio_first_estimate")
    by = {p.path: p for p in m.parameters}
    b = r["bounds"]
    lo, hi = by["neck_defaults.stiffness"].bounds
    for lvl in ("C2-C3", "C3-C4", "C4-C5", "C5-C6", "C6-C7"):
        assert b[lvl]["lower_nm_per_rad"] <= lo + 0.05 and hi <= b[lvl]["upper_nm_per_rad"] + 0.05, lvl
    lo, hi = by["joints.oc_c1.stiffness"].bounds
    for lvl in ("C0-C1", "C1-C2"):
        assert b[lvl]["lower_nm_per_rad"] <= lo + 0.05 and hi <= b[lvl]["upper_nm_per_rad"] + 0.05, lvl
    # muscle damping starts no earlier than the earliest neck EMG onset (59 ms)
    assert by["neck_defaults.damping_t1"].bounds[0] == pytest.approx(59.0)  # file unit: ms
