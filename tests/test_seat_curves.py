"""Seats from measurements (issue #21 item 2): foam force-deflection and recliner
moment-rotation curves read from CSV files with units, refused with the item named when
malformed, used directly by the laws (piecewise-linear tables), and a built-in seat
defined only by curves that runs the Euro NCAP protocol."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest

from bmh import laws
from bmh.errors import ModelDefinitionError
from bmh.model import load_environment
from bmh.model.curves import read_curve

GOOD = """# a test curve
branch,deflection_mm,force_N
loading,0,0
loading,10,100
loading,20,300
unloading,20,300
unloading,15,100
unloading,5,0
"""


def _csv(tmp_path, text, name="c.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_a_curve_is_read_in_si_with_the_unloading_branch_turned_round(tmp_path):
    c = read_curve(_csv(tmp_path, GOOD), "force_deflection", "seat.foams.f.curve")
    assert c.loading == ((0.0, 0.01, 0.02), (0.0, 100.0, 300.0))
    assert c.unloading == ((0.005, 0.015, 0.02), (0.0, 100.0, 300.0))
    kn = GOOD.replace("deflection_mm,force_N", "deflection_m,force_kN")
    c = read_curve(_csv(tmp_path, kn), "force_deflection", "x")
    assert c.loading[0][1] == 10.0 and c.loading[1][2] == 300e3


@pytest.mark.parametrize(("text", "match"), [
    (GOOD.replace("loading,10,100", "loading,25,100"), r"line 5: loading deflection 20 mm after 25 mm .*non-monotonic"),
    (GOOD.replace("force_N", "force_lbf"), r"column 'force_lbf' \(unit lbf\), expected 'force_<unit>'"),
    (GOOD.replace("deflection_mm", "deflection"), r"column 'deflection' \(unit \(none\)\)"),
    (GOOD.replace("deflection_mm,force_N", "deflection_deg,force_N"), r"column 'deflection_deg' \(unit deg\)"),
    (GOOD.replace("unloading,15,100", "unloading,15,250"), r"line 7: unloading force 250 N at 15 mm above the loading"),
    (GOOD.replace("loading,10,100", "loading,10,-1"), r"line 4: force -1 N, expected >= 0"),
    (GOOD.replace("unloading,15,100\n", ""), r"unloading branch with 2 point\(s\), expected at least 3"),
    (GOOD.replace("loading,0,0", "loading,1,0"), r"loading starts at \(1 mm, 0 N\), expected \(0, 0\)"),
    (GOOD.replace("unloading,20,300", "unloading,18,300"), r"unloading starts at 18 mm, expected the maximum"),
    (GOOD.replace("unloading,5,0", "unloading,5,10"), r"unloading ends at 10 N, expected 0"),
    (GOOD.replace("loading,20,300\nunloading", "loading,20,100\nunloading"), r"loading force 100 N .* expected the force to rise"),
    (GOOD.replace("loading,10,100", "sideways,10,100"), r"branch 'sideways', expected 'loading' or 'unloading'"),
    (GOOD.replace("loading,10,100", "loading,ten,100"), r"deflection 'ten', expected a finite number"),
])
def test_malformed_curves_are_refused_with_the_item_named(tmp_path, text, match):
    with pytest.raises(ModelDefinitionError, match=r"^seat\.foams\.f\.curve: c\.csv.*" + match):
        read_curve(_csv(tmp_path, text), "force_deflection", "seat.foams.f.curve")


def test_a_recliner_curve_needs_rotation_and_moment_units(tmp_path):
    text = GOOD.replace("deflection_mm,force_N", "rotation_deg,moment_N*m")
    c = read_curve(_csv(tmp_path, text), "moment_rotation", "seat.bodies.b.curve")
    assert c.loading[0][1] == pytest.approx(math.radians(10.0))
    with pytest.raises(ModelDefinitionError, match=r"column 'deflection_mm'.*expected 'rotation_<unit>'"):
        read_curve(_csv(tmp_path, GOOD), "moment_rotation", "seat.bodies.b.curve")


def _table(curve_text, tmp_path, area=1.0):
    c = read_curve(_csv(tmp_path, curve_text), "force_deflection", "x")
    (lx, ly), (ux, uy) = c.loading, c.unloading
    tab = np.array([*lx, *(y / area for y in ly), *ux, *(y / area for y in uy)])
    sr = max((b - a) / (d - c) for a, b, c, d in zip(uy, uy[1:], ux, ux[1:]))
    x = np.zeros(laws.N_CONTACT_X)
    x[[laws.CV_OL, laws.CV_NL, laws.CV_OU, laws.CV_NU, laws.CV_SR]] = [0, len(lx), 2 * len(lx), len(ux), sr / area]
    return tab, x


def test_curve_law_loading_unloading_and_reloading_by_hand(tmp_path):
    """GOOD in SI with area 1: L = 1e4 d (d <= 10 mm), then 100 + 2e4 (d - 0.01); U from
    (5 mm, 0) at 1e4 per m to (15 mm, 100), then 4e4 per m to (20 mm, 300): its steepest
    slope sr = 4e4 Pa/m."""
    tab, x = _table(GOOD, tmp_path)
    assert x[laws.CV_SR] == pytest.approx(4e4)

    def p(d, p_prev, d_prev):
        return laws.curve_pressure_and_slope(d, p_prev, d_prev, tab, x)

    fresh = (1e300, 0.0)
    # loading: on L, with its slope
    assert p(0.005, *fresh) == pytest.approx((50.0, 1e4))
    assert p(0.015, *fresh) == pytest.approx((200.0, 2e4))
    # from the test maximum (20 mm, 300 N) unloading follows the measured unloading branch
    assert p(0.017, 300.0, 0.02) == pytest.approx((180.0, 4e4))
    assert p(0.010, 300.0, 0.02) == pytest.approx((50.0, 1e4))
    assert p(0.004, 300.0, 0.02)[0] == 0.0
    # from a smaller maximum, 15 mm (200 N): down along sr, 200 - 4e4 * 0.001 = 160 at 14 mm
    # (between U(14 mm) = 90 and L(14 mm) = 180) ...
    assert p(0.014, 200.0, 0.015) == pytest.approx((160.0, 4e4))
    # ... until it meets U: 200 - 4e4 * 0.003 = 80 at 12 mm is still above U = 70; at 11 mm
    # 40 < U = 60, so U
    assert p(0.012, 200.0, 0.015)[0] == pytest.approx(80.0)
    assert p(0.011, 200.0, 0.015) == pytest.approx((60.0, 1e4))
    # reloading from (14 mm, 160) climbs along sr, never above L
    assert p(0.0145, 160.0, 0.014)[0] == pytest.approx(180.0)
    assert p(0.016, 160.0, 0.014) == pytest.approx((220.0, 2e4))  # L (sr would give 240)
    # beyond the test maximum: the last loading segment extended
    assert p(0.025, *fresh)[0] == pytest.approx(400.0)


def test_curve_law_is_continuous_and_non_decreasing_for_any_memory(tmp_path):
    """What the series solver needs: for a fixed memory the pressure is a non-decreasing
    function of the deflection without jumps."""
    tab, x = _table(GOOD, tmp_path)
    d = np.linspace(0.0, 0.03, 3001)
    for p_prev, d_prev in [(1e300, 0.0), (300.0, 0.02), (200.0, 0.015), (160.0, 0.014), (0.0, 0.004), (50.0, 0.012)]:
        p = np.array([laws.curve_pressure_and_slope(v, p_prev, d_prev, tab, x)[0] for v in d])
        assert np.all(np.diff(p) >= -1e-9), (p_prev, d_prev)
        assert np.abs(np.diff(p)).max() <= 4e4 * (d[1] - d[0]) * 1.0001, (p_prev, d_prev)  # steepest slope


def _recliner_row(text, tmp_path):
    from bmh.core import assemble

    c = read_curve(_csv(tmp_path, text, "r.csv"), "moment_rotation", "x")
    row = np.zeros(laws.N_JL)
    assemble._put_recliner_curve(row, c)
    return row


def test_recliner_curve_of_a_bilinear_recliner_is_the_elastic_plastic_recliner(tmp_path):
    """A bilinear elastic-plastic curve (100 N m/deg to 900 N m at 9 deg, then 15 N m/deg;
    unloading elastic) gives the built-in recliner law's moment and permanent set on a
    loading-unloading-reloading history (both rules coincide for this curve)."""
    text = """branch,rotation_deg,moment_N*m
loading,0,0
loading,9,900
loading,30,1215
unloading,30,1215
unloading,20,215
unloading,17.85,0
"""
    row = _recliner_row(text, tmp_path)
    k, my, k2 = 100.0 / math.radians(1.0), 900.0, 15.0 / math.radians(1.0)
    hist = np.radians(np.concatenate([np.linspace(0, 15, 40), np.linspace(15, 2, 40), np.linspace(2, 25, 60),
                                      np.linspace(25, 10, 60)]))
    em, ep = 0.0, 0.0
    for e in hist:
        m_curve = laws.recliner_curve_moment(e, em, row)
        m_law = laws.recliner_moment(e, ep, k, my, k2)
        # (forward of the set as far as the built-in law's lower yield line the two differ:
        # the history stays short of it -- 3.6 deg forward of the 13.6 deg set, -360 N m)
        assert m_curve == pytest.approx(m_law, rel=1e-9, abs=1e-6), math.degrees(e)
        em = max(em, e)
        ep = laws.recliner_set(e, ep, k, my, k2)
    # after the 15 deg load, the set is the elastic return: 15 - 990 / 100 = 5.1 deg
    assert laws.recliner_curve_moment(math.radians(5.1), math.radians(15.0), row) == pytest.approx(0.0, abs=1e-9)


def test_recliner_curve_points_are_limited_with_the_item_named(tmp_path):
    pts = "\n".join(f"loading,{i},{100 * i}" for i in range(20))
    text = f"branch,rotation_deg,moment_N*m\n{pts}\nunloading,19,1900\nunloading,18,1000\nunloading,10,0\n"
    (tmp_path / "generic_seat_curves").mkdir()
    _csv(tmp_path / "generic_seat_curves", text, "recliner.csv")
    env_text = resources.files("bmh.data").joinpath("environments/generic_seat_curves.toml").read_text()
    for name in ("back_foam", "cushion_foam", "hr_foam"):
        src = resources.files("bmh.data").joinpath(f"environments/generic_seat_curves/{name}.csv").read_text()
        _csv(tmp_path / "generic_seat_curves", src, f"{name}.csv")
    path = tmp_path / "seat.toml"
    path.write_text(env_text, encoding="utf-8")
    with pytest.raises(ModelDefinitionError, match=r"seat\.bodies\.seat_back\.curve: recliner\.csv: 20 loading .*"
                                                   r"at most 12 per branch"):
        load_environment(path)


def test_the_curve_seat_file_reads_its_curves_relative_to_itself():
    env = load_environment("generic_seat_curves")
    foams = {f.name: f for f in env.foams}
    assert {f.law for f in foams.values()} == {"measured_curve"}
    assert dict(foams["back_foam"].params)["indenter_area"] == pytest.approx(math.pi * 0.1**2, rel=1e-7)
    assert env.bodies[0].law == "recliner_curve" and env.bodies[0].curve is not None
    # the sampled curve is the generic seat's loading law: F = (kl d + kq d^2) A at 50 mm
    xs, ys = foams["back_foam"].curve.loading
    i = xs.index(pytest.approx(0.05))
    assert ys[i] == pytest.approx((3e5 * 0.05 + 1e7 * 0.05**2) * math.pi * 0.1**2, rel=1e-5)


@pytest.fixture(scope="module")
def protocol_scores(tmp_path_factory):
    from bmh.protocols import run_protocol

    root = tmp_path_factory.mktemp("curve_seat")
    return {env: run_protocol("euroncap-whiplash", environment=env, out_dir=root / env, report=False).score
            for env in ("generic_seat", "generic_seat_curves")}


#: how close the curve-defined copy must come to the law-defined seat (relative, on every
#: criterion of each pulse). Reason: the recliner curve is the recliner law exactly (bilinear,
#: sampled at its yield point) and the foam curves are their laws sampled every 5 mm (chord
#: error of the quadratic < 0.1 kPa); what remains is the measured unloading branch standing
#: for the Fig. 7 law's unloading curve and hysteresis slope -- the same path for unloading
#: that starts below the branch's kink (where the slope line from the test maximum meets the
#: unloading curve), a different one above it -- and the tissue-on-foam solver's 1e-7 stopping
#: point. 5 % covers that; the upper-neck forward shear at Rear-High is a small rebound peak
#: (~0.4 kN) after the deepest foam loading of the protocol, where the unloading paths differ
#: most: 15 % (measured on the day this was written: 9.6 %; every other criterion within 3 %).
TOLERANCE = 0.05
TOLERANCE_EXCEPT = {("high", "upper_neck_fx_pos"): 0.15}


def test_the_curve_seat_runs_the_euroncap_protocol_and_scores_as_the_law_seat(protocol_scores):
    law, curves = protocol_scores["generic_seat"], protocol_scores["generic_seat_curves"]
    assert curves["environment"] == "generic_seat_curves"
    for key in ("mid", "high"):
        a, b = law["pulses"][key], curves["pulses"][key]
        assert a["points"] == b["points"] and a["neck_score_pct"] == b["neck_score_pct"], key
        assert set(a["criteria"]) == set(b["criteria"])
        for name in a["criteria"]:
            va, vb = a["criteria"][name]["value"], b["criteria"][name]["value"]
            assert vb is not None and math.isfinite(vb), (key, name)
            tol = TOLERANCE_EXCEPT.get((key, name), TOLERANCE)
            assert vb == pytest.approx(va, rel=tol), (key, name, va, vb)
    assert curves["geometry"]["backset_mm"] == pytest.approx(law["geometry"]["backset_mm"], abs=0.5)
