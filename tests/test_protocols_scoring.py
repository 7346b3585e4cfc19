"""Euro NCAP whiplash scoring: hand-worked cases, and agreement with the official Euro NCAP
rating calculator (package ``euroncap-rating-2026``, test extra) on random value sets and
on every band threshold.

How the official calculator is driven: its public entry point scores a whole filled-in
workbook. The test reads the calculator's own packaged template (``data/cp_template.xlsx``,
the sheets the crash-protection loader needs), writes each value set into the ``Value``
column of the ``CP - Rear Whiplash`` sheet (Rear-Mid, Rear-High and both Static-Front seats
at once), sets the body-region inspection to 0 % (the template leaves it blank, which
the calculator treats as "not scored"), and calls
``euroncap_rating_2026.crash_protection.data_loader.load_data`` -- the calculator's own
parse + score pipeline (criterion colours, coupled T1/T-HRC rule, whiplash mean rule,
capping, max points) without the workbook file I/O. The dummies' ``score``/``capping``
and each criterion's ``color``/``score`` are then compared with bmh's.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import random

import pytest

from bmh.errors import InputError
from bmh.protocols import euroncap_whiplash as ew
from bmh.units import G0

# ---------------------------------------------------------------------------------------
# hand-worked cases (independent of both implementations)
# ---------------------------------------------------------------------------------------

BASE = {"NIC": 5.0, "upper_neck_fx_pos": 10.0, "upper_neck_fz": 100.0}


def test_worked_example_nic_17_5_is_orange():
    # by hand: band width (24-11)/3 = 4.33; edges 11/15.33/19.67/24
    s = ew.score_pulse("mid", {**BASE, "NIC": 17.5})
    assert s.criteria["NIC"].colour == "orange"
    assert s.criteria["NIC"].score_pct == 40.0
    # mean of (40, 100, 100) = 80 % of 1.5 points
    assert s.points == pytest.approx(1.2)
    assert not s.capped


@pytest.mark.parametrize("value,colour", [
    (10.99, "green"), (11.0, "yellow"), (15.32, "yellow"), (15.33, "orange"),
    (15.325, "orange"),  # rounds half-up to 15.33
    (15.324, "yellow"), (19.66, "orange"), (19.67, "brown"), (23.99, "brown"),
    (24.0, "red"), (26.99, "red")])
def test_band_edges_closed_left_open_right(value, colour):
    s = ew.score_pulse("mid", {**BASE, "NIC": value})
    assert s.criteria["NIC"].colour == colour
    assert not s.capped


def test_all_green_gives_full_points_and_capping_zeroes():
    assert ew.score_pulse("high", BASE).points == 1.5
    s = ew.score_pulse("high", {**BASE, "NIC": 25.5})  # at the capping limit
    assert s.capped and s.points == 0.0 and s.capped_by == ["NIC"]
    s = ew.score_pulse("high", {**BASE, "Nkm": 0.77})
    assert not s.capped and s.points == 1.5


def test_coupled_t1_thrc_capping_only_together():
    g15 = 15.55 * G0
    one = ew.score_pulse("mid", {**BASE, "t1_accel_x": g15, "t_hrc_start": 0.05})
    assert not one.capped
    assert one.criteria["t1_accel_x"].colour == "green"  # alone it does not count
    other = ew.score_pulse("mid", {**BASE, "t1_accel_x": 10 * G0, "t_hrc_start": 0.092})
    assert not other.capped
    both = ew.score_pulse("mid", {**BASE, "t1_accel_x": g15, "t_hrc_start": 0.092})
    assert both.capped and both.points == 0.0
    assert set(both.capped_by) == {"t1_accel_x", "t_hrc_start"}
    # no head-restraint contact at all counts as later than 92 ms
    none = ew.score_pulse("mid", {**BASE, "t1_accel_x": g15, "t_hrc_start": math.inf})
    assert none.capped
    assert none.criteria["t_hrc_start"].value_protocol is None


def test_mean_of_three_scores():
    # NIC yellow 80, Fx brown 20 (150 N in [136.67, 190)), Fz orange 40 (600 in [590, 670))
    s = ew.score_pulse("mid", {"NIC": 12.0, "upper_neck_fx": 150.0, "upper_neck_fz": 600.0})
    assert [s.criteria[k].colour for k in ("NIC", "upper_neck_fx_pos", "upper_neck_fz")] == \
        ["yellow", "brown", "orange"]
    assert s.points == pytest.approx((80 + 20 + 40) / 3 / 100 * 1.5, abs=1e-4)


def test_geometry_per_seat():
    good = ew.score_geometry(0.830, 0.040)
    assert good.points == 0.5 and good.score_pct == 100.0
    # backset at the 45 mm pass/fail limit fails: 0 points for the seat
    assert ew.score_geometry(0.830, 0.045).points == 0.0
    # effective height 800 mm: inverted bands 825 / 813.33 / 801.67 / 790 -> brown 20 %
    mid = ew.score_geometry(0.800, 0.040)
    assert mid.criteria["effective_height_test"].colour == "brown"
    assert mid.points == pytest.approx(0.1)
    assert mid.assumptions  # lowest/rearmost = test position is stated


def test_bad_input_names_the_item():
    with pytest.raises(InputError, match="pulse 'low'"):
        ew.score_pulse("low", BASE)
    with pytest.raises(InputError, match="upper_neck_fz"):
        ew.score_pulse("mid", {"NIC": 1.0, "upper_neck_fx": 1.0})
    with pytest.raises(InputError, match="'foo'"):
        ew.score_pulse("mid", {**BASE, "foo": 1.0})
    with pytest.raises(InputError, match="seatback_rotation"):
        ew.score_pulse("mid", {**BASE, "seatback_rotation": 0.1})  # a high-pulse criterion
    with pytest.raises(InputError, match="NaN"):
        ew.score_pulse("mid", {**BASE, "Nkm": float("nan")})


# ---------------------------------------------------------------------------------------
# the official calculator
# ---------------------------------------------------------------------------------------
SHEETS = ["CP - Rear Whiplash", "CP - Body region scores", "Input parameters",
          "CP - Dummy Scores", "Test Scores"]
LOADCASE = {"mid": "Rear-Mid", "high": "Rear-High"}
SEATS = ("Driver", "Front Passenger")
# protocol unit -> factor from the protocol unit to SI (bmh's API takes SI)
TO_SI = {"m^2/s^2": 1.0, "1": 1.0, "m/s": 1.0, "N": 1.0, "N*m": 1.0, "g": G0, "ms": 1e-3,
         "deg": math.pi / 180, "mm": 1e-3}


@pytest.fixture(scope="module")
def official():
    import pandas as pd  # a dependency of bmh

    pytest.importorskip("euroncap_rating_2026", reason="needs euroncap_rating_2026 (test extra)")
    from importlib.resources import files

    from euroncap_rating_2026.crash_protection import data_loader

    path = files("data").joinpath("cp_template.xlsx")
    # the calculator's own template ships in its wheel (top-level package `data`): an installed
    # calculator without it is a broken install, not a reason to skip the cross-check
    assert path.is_file(), "euroncap_rating_2026 is installed without its data/cp_template.xlsx"
    dfs = pd.read_excel(str(path), sheet_name=SHEETS)
    brs = dfs["CP - Body region scores"]
    brs["Inspection [%]"] = brs["Inspection [%]"].astype(float)
    rows = brs.index[brs["Stage subelement"].astype(str).str.contains("Whiplash")]
    i0 = int(rows[0])
    # Rear-Mid, Rear-High, Static-Front x2, Static-Rear x2: inspection 0 %
    brs.loc[i0:i0 + 5, "Inspection [%]"] = 0.0
    return pd, data_loader, dfs


def _rows(dfs):
    """(loadcase, seat, calculator row name) -> row index of the whiplash sheet."""
    df = dfs["CP - Rear Whiplash"]
    out = {}
    lc = seat = None
    for i, r in df.iterrows():
        if isinstance(r["Loadcase"], str):
            lc = r["Loadcase"]
        if isinstance(r["Seat position"], str):
            seat = r["Seat position"]
        out[(lc, seat, r["Criteria"])] = i
    return out


def test_limits_table_equals_the_official_template(official):
    """The TOML limits (typed in from the template) against the template itself."""
    pd, _, dfs = official
    df = dfs["CP - Rear Whiplash"]
    idx = _rows(dfs)
    lim = ew.load_limits()

    def same(a, b):
        return (a is None and pd.isna(b)) or (a is not None and not pd.isna(b)
                                              and float(a) == pytest.approx(float(b)))

    n = 0
    for pulse, lc in LOADCASE.items():
        names = set()
        for row in lim["pulses"][pulse]["criteria"].values():
            r = df.loc[idx[(lc, "Driver", row.calculator)]]
            assert same(row.hpl, r["HPL"]) and same(row.lpl, r["LPL"]), row
            assert same(row.capping, r["Capping"]), row
            names.add(row.calculator)
            n += 1
        in_sheet = {k[2] for k in idx if k[0] == lc}
        assert names == in_sheet  # no criterion of the template left out
    for row in lim["static_front"]["criteria"].values():
        for seat in SEATS:
            r = df.loc[idx[("Static-Front", seat, row.calculator)]]
            assert same(row.hpl, r["HPL"]) and same(row.lpl, r["LPL"]), row
            n += 1
    assert n == 13 + 14 + 8


def _official_score(official, sets):
    """Score one mid, one high and two static-front value sets (protocol units) with the
    official calculator; returns {key: (dummy score, capping, {calculator name: (colour,
    score)})}."""
    _, data_loader, dfs = official
    idx = _rows(dfs)
    df = dfs["CP - Rear Whiplash"].copy()
    df["Value"] = df["Value"].astype(object)
    for (lc, seat), vals in sets.items():
        for name, v in vals.items():
            df.loc[idx[(lc, seat, name)], "Value"] = v
    run = dict(dfs)
    run["CP - Rear Whiplash"] = df
    logging.disable(logging.CRITICAL)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            sheet_dict, _ = data_loader.load_data(run)
    finally:
        logging.disable(logging.NOTSET)
    out = {}
    for load_case in sheet_dict["CP - Rear Whiplash"]:
        for seat in load_case.seats:
            d = seat.dummy
            crit = {c.name: (c.color, c.score) for br in d.body_region_list for c in br._criteria}
            out[(load_case.name, seat.name)] = (d.score, d.capping, crit)
    return out


def _random_value(rng, lim, thresholds):
    top = lim.capping if lim.capping is not None else max(lim.hpl, lim.lpl) * 1.1
    r = rng.random()
    if r < 0.35 and thresholds:  # on, just below/above, or half a cent off a threshold
        t = rng.choice(thresholds)
        return round(t + rng.choice([0.0, -0.01, 0.01, -0.005, 0.005, 0.004, -0.004]), 4)
    if r < 0.45 and lim.capping is not None:
        return round(lim.capping + rng.choice([0.0, -0.01, 0.01, -0.005, 0.005]), 4)
    if r < 0.8:
        return round(rng.uniform(0, 1.15 * top), 2)
    return rng.uniform(0, 1.15 * top)  # full float precision


def _edges(lim):
    out = [float(t) for t in lim.thresholds()] if lim.scored else []
    if lim.capping is not None:
        out.append(lim.capping)
    return out


def _compare(official, sets_bmh, sets_off):
    """Score sets with both; return the number of value sets compared and the largest
    difference of points; assert colours, capping and scores agree."""
    res = _official_score(official, sets_off)
    lim = ew.load_limits()
    max_diff = 0.0
    for key, vals in sets_bmh.items():
        lc = key[0]
        o_score, o_cap, o_crit = res[key]
        if lc == "Static-Front":
            mine = ew.score_geometry(vals["effective_height_test"], vals["backset_test"],
                                     effective_height_lowest=vals["effective_height_lowest"],
                                     backset_lowest=vals["backset_lowest"])
            table = lim["static_front"]["criteria"]
            assert not o_cap
        else:
            pulse = {v: k for k, v in LOADCASE.items()}[lc]
            mine = ew.score_pulse(pulse, vals)
            table = lim["pulses"][pulse]["criteria"]
            assert mine.capped == bool(o_cap), (key, vals, o_crit)
        for k, row in table.items():
            colour, score = o_crit[row.calculator]
            c = mine.criteria[k]
            if c.value is None:
                # not given: bmh leaves it unassessed (colour None); the calculator leaves
                # it blank too, except that its coupled T1/T-HRC rule paints a blank
                # partner green -- nothing to compare
                continue
            assert c.colour == colour, (key, k, vals[k], o_crit)
            if row.scored:
                assert c.score_pct == score, (key, k, vals[k])
        assert mine.points == pytest.approx(o_score, abs=1e-9), (key, vals, o_crit)
        max_diff = max(max_diff, abs(mine.points - o_score))
    return len(sets_bmh), max_diff


def _value_sets(rng):
    lim = ew.load_limits()
    bmh_sets, off_sets = {}, {}
    for pulse, lc in LOADCASE.items():
        vb, vo = {}, {}
        for k, row in lim["pulses"][pulse]["criteria"].items():
            v = _random_value(rng, row, _edges(row))
            vo[row.calculator] = v
            vb[k] = v * TO_SI[row.unit]
        bmh_sets[(lc, "Driver")], off_sets[(lc, "Driver")] = vb, vo
    for seat in SEATS:
        vb, vo = {}, {}
        for k, row in lim["static_front"]["criteria"].items():
            v = _random_value(rng, row, _edges(row))
            if k.startswith("effective_height"):
                v = v if rng.random() < 0.5 else round(rng.uniform(770, 840), 2)
            vo[row.calculator] = v
            vb[k] = v * TO_SI[row.unit]
        bmh_sets[("Static-Front", seat)], off_sets[("Static-Front", seat)] = vb, vo
    return bmh_sets, off_sets


def test_random_value_sets_agree_with_official_calculator(official):
    rng = random.Random(20261215)
    n_sets = 0
    max_diff = 0.0
    for _ in range(75):  # 75 workbooks x 4 value sets (mid, high, 2 front seats) = 300
        b, o = _value_sets(rng)
        n, d = _compare(official, b, o)
        n_sets += n
        max_diff = max(max_diff, d)
    assert n_sets >= 200
    print(f"official calculator cross-check: {n_sets} random value sets, "
          f"max |points difference| = {max_diff:.3g}")


def test_every_threshold_agrees_with_official_calculator(official):
    """Each band edge and capping limit of every criterion, exactly, +-0.01 and +-0.005
    (the 2-decimal rounding), one criterion at a time, the others at safe values."""
    lim = ew.load_limits()
    safe_pulse = {"NIC": 5.0, "Upper Neck Fx (+)": 10.0, "Upper Neck Fz": 100.0}
    safe_geo = {"Effective height - Test position": 830.0,
                "Effective height - Lowest and rearmost": 830.0,
                "Backset - Test position": 20.0, "Backset - Lowest and rearmost": 20.0}
    slots: dict[tuple[str, str], list] = {("Rear-Mid", "Driver"): [], ("Rear-High", "Driver"): [],
                                          ("Static-Front", "Driver"): [],
                                          ("Static-Front", "Front Passenger"): []}
    offsets = (0.0, -0.01, 0.01, -0.005, 0.005, -0.0049)
    for pulse, lc in LOADCASE.items():
        for row in lim["pulses"][pulse]["criteria"].values():
            slots[(lc, "Driver")] += [(row, e + off) for e in _edges(row) for off in offsets]
    geo = [(row, e + off) for row in lim["static_front"]["criteria"].values()
           for e in _edges(row) for off in offsets]
    slots[("Static-Front", "Driver")] = geo[0::2]
    slots[("Static-Front", "Front Passenger")] = geo[1::2]
    n_cases = sum(len(v) for v in slots.values())
    n_sets = 0
    # each workbook carries one case per slot (loadcase x seat), the other rows safe values
    for i in range(max(len(v) for v in slots.values())):
        sets_b, sets_o = {}, {}
        for key, cases in slots.items():
            if i >= len(cases):
                continue
            row, v = cases[i]
            lc = key[0]
            table = (lim["static_front"]["criteria"] if lc == "Static-Front"
                     else lim["pulses"][{v_: k for k, v_ in LOADCASE.items()}[lc]]["criteria"])
            vo = dict(safe_geo if lc == "Static-Front" else safe_pulse)
            vo[row.calculator] = v
            sets_o[key] = vo
            sets_b[key] = {k: vo[r.calculator] * TO_SI[r.unit] for k, r in table.items()
                           if r.calculator in vo}
        n, d = _compare(official, sets_b, sets_o)
        assert d == 0.0
        n_sets += n
    # the coupled pair at and around both capping limits
    for t1 in (15.54, 15.55, 15.56):
        for thrc in (91.99, 92.0, 92.01):
            vo = {**safe_pulse, "T1 acceleration": t1, "T-HRC start": thrc}
            vb = {"NIC": 5.0, "upper_neck_fx_pos": 10.0, "upper_neck_fz": 100.0,
                  "t1_accel_x": t1 * G0, "t_hrc_start": thrc * 1e-3}
            n, d = _compare(official, {("Rear-Mid", "Driver"): vb}, {("Rear-Mid", "Driver"): vo})
            assert d == 0.0
            n_sets += n
    assert n_sets == n_cases + 9
    print(f"official calculator threshold cases: {n_sets}, all equal")
