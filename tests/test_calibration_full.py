"""The shipped model against the paper, and the full calibration that produced it."""

from __future__ import annotations

import json
import tomllib
from importlib import resources

import numpy as np
import pytest

from bmh.calibration import load_targets, score
from bmh.calibration.calibrate import calibrate
from bmh.model import load_case
from bmh.run import simulate
from bmh.study import make_executor
from bmh.validation import DEFAULT_END_STOP_MARGIN_DEG

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]

PAPER = [
    "torso_max_rotation_deg.TS1", "torso_max_rotation_deg.TS2", "torso_max_rotation_deg.TS3",
    "torso_max_rotation_deg.TS4", "torso_max_rotation_deg.TS5",
    "events.max_head_retraction_s", "events.pelvis_seatback_separation_s",
]


#: the shipped model's targets file (issue 10: paper + physiology + severity + Stemper)
SHIPPED_TARGETS = "himmetoglu2009_physio"

#: targets of himmetoglu2009_physio the shipped model misses, exactly as docs/calibration.md
#: ("The shipped calibration") states them
DOCUMENTED_MISSES: frozenset[str] = frozenset({
    "TS1 largest rotation", "TS3 largest rotation",
    "time of maximum head retraction (most prominent S-shape)",
    "pelvis loses seat-back contact",
    "peak head extension relative to T1 (plausibility)",
})
#: targets of himmetoglu2009_bmh only (not in himmetoglu2009_physio) the shipped model misses
PAPER_ONLY_EXTRA_MISSES: frozenset[str] = frozenset()


def _shipped_rows(targets: str = SHIPPED_TARGETS):
    from bmh.calibration.calibrate import scenario_summary

    ts = load_targets(targets)
    base = scenario_summary(ts, "", "bmh50m", "jari", {})
    scen = {n: scenario_summary(ts, n, "bmh50m", "jari", {}) for n in ts.scenario_names()}
    return ts, score(base, ts, scen)[1]


@pytest.fixture(scope="module")
def shipped_rows():
    return _shipped_rows()


def test_shipped_default_reproduces_table_4_and_events(shipped_rows):
    """Table 4 BMH column +-2.5 deg, retraction 89 +- 8 ms, pelvis separation 175 +- 25 ms
    -- except the documented misses (the physiological constraints win, docs/calibration.md)."""
    _, rows = shipped_rows
    by = {r["quantity"]: r for r in rows if not r["scenario"]}
    failed = {by[q]["name"] for q in PAPER if not by[q]["pass"]}
    assert failed == DOCUMENTED_MISSES & {by[q]["name"] for q in PAPER}, failed


def test_shipped_model_passes_its_own_validation_as_documented(shipped_rows):
    """Every target of himmetoglu2009_physio (the paper numbers, the pulse, the physiology
    at 9.3 km/h, the severity scenarios at 16 / 24 / 35 km/h and the Stemper head-neck
    case) passes, or exactly the misses the docs state (by name)."""
    ts, rows = shipped_rows
    assert len(rows) == len(ts.targets)
    assert ts.scenario_names() == ["dv16", "dv24", "high_severity", "stemper2004"]
    missed = {r["name"]: (r["model"], r.get("target", [r.get("lower"), r.get("upper")])) for r in rows if not r["pass"]}
    assert set(missed) == DOCUMENTED_MISSES, missed
    doc = (ROOT / "docs" / "calibration.md").read_text()
    for name in DOCUMENTED_MISSES:
        assert name in doc, name


def test_shipped_model_against_the_paper_only_targets():
    """The paper-only target set (himmetoglu2009_bmh, the earlier calibration's): the same
    documented misses, plus those of its own targets stated in PAPER_ONLY_EXTRA_MISSES."""
    _, rows = _shipped_rows("himmetoglu2009_bmh")
    missed = {r["name"] for r in rows if not r["pass"]}
    assert missed == (DOCUMENTED_MISSES & {r["name"] for r in rows}) | PAPER_ONLY_EXTRA_MISSES, missed


def test_shipped_default_survives_35_kmh():
    """The paper's §3.3 check on the shipped model: the JARI pulse scaled to 35 km/h runs
    through (finite responses, the run reaches its full duration) and no joint rotates beyond
    its ROM limit by more than the documented margin (5 deg, docs/validation.md) -- the
    excursion computed here from the joint angles and ROM limits of the responses, not taken
    from the summary. (The severity limits of issue 10 -- T1 acceleration, seat contact,
    neck loads -- are asserted at the end, with the limits of bmh.validation.severity.)"""
    res = simulate("bmh50m", "jari", pulse_scale=35.0 / 9.3)
    ds = res.responses
    assert res.summary["pulse"]["delta_v_kmh"] == pytest.approx(35.0, abs=0.05)
    assert res.summary["pulse"]["peak_accel_g"] == pytest.approx(3.8 * 35.0 / 9.3, rel=0.02)
    t = ds["time_s"].values
    assert t[-1] == pytest.approx(res.environment.duration, abs=1e-9)
    d = ds["joint_deflection_deg"].values  # (time, joint), + = extension
    assert np.isfinite(d).all()
    lo, hi = ds["joint_rom_lower_deg"].values, ds["joint_rom_upper_deg"].values
    assert (lo < 0).all() and (hi > 0).all()
    excursion = np.maximum(np.maximum(d.max(axis=0) - hi, lo - d.min(axis=0)), 0.0)
    worst = str(ds["joint"].values[int(np.argmax(excursion))])
    margin = DEFAULT_END_STOP_MARGIN_DEG
    # the targets file and the validation report use the same documented margin
    hs = next(t for t in load_targets(SHIPPED_TARGETS).targets
              if t.scenario == "high_severity" and t.quantity == "end_stops.max_excursion_deg")
    assert hs.quantity == "end_stops.max_excursion_deg" and hs.upper == margin == 5.0
    assert excursion.max() <= margin, (worst, float(excursion.max()))
    assert res.summary["end_stops"]["max_excursion_deg"] == pytest.approx(float(excursion.max()), abs=1e-9)
    # not vacuous: at 35 km/h the end stops take load (joints run past their ROM limits
    # -- at 9.3 km/h they stay within about 0.6 deg of them)
    assert excursion.max() > 1.0 and int((excursion > 0.5).sum()) >= 4, dict(zip(ds["joint"].values, excursion))
    # the severity limits at 35 km/h (bmh.validation.severity.LIMITS): T1 x-acceleration
    # (CFC 60) <= 3 x the sled peak, no seat contact group lost for > 50 ms during the
    # pulse, no end-stop bottoming -- judged from the run's own metrics
    from bmh.validation import severity as sev

    m = sev.run_metrics(res)
    assert m["t1_accel_ratio"] == pytest.approx(m["t1_accel_x_cfc60_peak_g"] / m["sled_peak_g"])
    lim = sev.check_limits(m)
    assert {k for k, v in lim.items() if v["pass"] is None} == {k for k, v in sev.LIMITS.items() if v.get("volunteer_only")}
    failing = {k for k, v in lim.items() if v["pass"] is False}
    # the one known miss (issue 20): over the whole record, rebound included, the unbelted
    # occupant without muscles floats above the pan (185 ms at 35 km/h; limit 50 ms)
    assert failing == {"seat_pan_whole_record"}, {k: lim[k]["value"] for k in failing}
    assert lim["seat_pan_whole_record"]["value"] > 0.050
    # not vacuous: a body does leave the seat for a while (the limit is 50 ms)
    assert lim["seat_contact"]["value"] > 0.020, lim["seat_contact"]
    assert m["t1_accel_x_cfc60_peak_g"] > m["sled_peak_g"]  # not vacuous: T1 is loaded through the seat back


def test_shipped_calibrated_values_are_the_recorded_calibration():
    """The parameters marked calibrated in the shipped files are exactly the [calibration]
    parameters of himmetoglu2009_physio, with the values, bounds and units recorded in
    bmh50m_calibration.json, and the recorded per-target results are what the shipped
    model gives (the shipped TOML rounds to 6 significant digits)."""
    rec = json.loads(resources.files("bmh.data").joinpath("models/bmh50m_calibration.json").read_text())
    ts = load_targets(SHIPPED_TARGETS)
    assert rec["targets"] == ts.name
    assert [tuple(p["paths"]) for p in rec["parameters"]] == list(ts.parameters)
    m, e = load_case("bmh50m", "jari")
    by_path = {p.path: p for p in m.parameters + e.parameters}
    cal = {path for path, p in by_path.items() if p.source_class == "calibrated"}
    assert cal == {path for group in ts.parameters for path in group}
    for entry in rec["parameters"]:
        for path in entry["paths"]:
            p = by_path[path]
            assert p.source.startswith(f"calibrated: {SHIPPED_TARGETS}"), path
            assert p.value == pytest.approx(entry["value"], rel=1e-5), path
            assert list(p.bounds) == entry["bounds"] and p.unit == entry["unit"], path
    _, rows = _shipped_rows()
    assert [r["name"] for r in rows] == [r["name"] for r in rec["rows"]]
    for now, then in zip(rows, rec["rows"]):
        assert now["pass"] == then["pass"], now["name"]
        # within 5 % of the target's tolerance (rounding of the shipped values only)
        assert now["model"] == pytest.approx(then["model"], abs=0.05 * now["tolerance"]), now["name"]


@pytest.mark.slow
def test_full_calibration_reproduces_the_shipped_model(tmp_path):
    """`bmh calibrate himmetoglu2009_physio` (the winning seed and budget, as its targets
    file records them) from the first estimates gives the shipped values."""
    with make_executor("process", 2) as ex:
        res = calibrate(SHIPPED_TARGETS, tmp_path / "cal", executor=ex)
    assert {r["name"] for r in res.rows if not r["pass"]} == DOCUMENTED_MISSES
    shipped_m = tomllib.loads(resources.files("bmh.data").joinpath("models/bmh50m.toml").read_text())
    shipped_e = tomllib.loads(resources.files("bmh.data").joinpath("environments/jari_rigid_seat.toml").read_text())
    for path, value in res.best_overrides.items():
        node = shipped_m if path.split(".")[0] in shipped_m else shipped_e
        for k in path.split("."):
            node = node[k]
        assert node["value"] == pytest.approx(value, rel=1e-5), path
        assert node["source"].startswith(f"calibrated: {SHIPPED_TARGETS}")


def test_shipped_ensemble_members_reproduce_their_objective():
    """The shipped ensemble (bmh50m_ensemble.json): its best member is the shipped model's
    calibrated values, and two members rerun from the calibration's starting files give the
    objective the calibration journal recorded for them (so the ensemble is what `bmh
    ensemble` selected from these journals, not a stale file)."""
    from bmh.calibration.calibrate import evaluate_point
    from bmh.validation.ensemble_ranges import shipped_members

    doc = shipped_members()
    ts = load_targets(doc["targets"])
    assert doc["targets"] == SHIPPED_TARGETS and (doc["model"], doc["environment"]) == (ts.model, ts.environment)
    members = doc["members"]
    assert len(members) >= 5 and set(doc["allowed_misses"]) == DOCUMENTED_MISSES - {
        n for n in DOCUMENTED_MISSES if next(t for t in ts.targets if t.name == n).weight == 0}
    best = min(members, key=lambda m: m["objective"])
    m, e = load_case("bmh50m", "jari")
    by_path = {p.path: p for p in m.parameters + e.parameters}
    for path, v in best["overrides"].items():
        assert by_path[path].value == pytest.approx(v, rel=1e-5), path
    for mem in (best, max(members, key=lambda m: m["objective"])):
        got = evaluate_point(ts.model, ts.environment, mem["overrides"], ts)
        assert got["objective"] == pytest.approx(mem["objective"], rel=1e-9)
