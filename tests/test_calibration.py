"""Calibration: targets, scoring, bounds, journal/resume, reproducibility, TOML output."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from bmh.calibration import load_targets, score
from bmh.calibration.calibrate import calibrate, parameter_defs, set_values_in_toml
from bmh.calibration.targets import TargetSet
from bmh.errors import InputError, ModelDefinitionError
from bmh.model import load_case


def _small_targets(n_params: int = 3) -> TargetSet:
    ts = load_targets("himmetoglu2009_bmh")
    params = (("joints.t11_t12.damping_a",), ("joints.l3_l4.damping_a",), ("contact_laws.torso.friction",))[:n_params]
    return TargetSet(ts.name, ts.description, ts.model, ts.environment, ts.targets[:5], params,
                     {"seed": 3, "popsize": 6, "sigma0": 0.3}, ts.source_path)


def test_builtin_targets_are_the_paper_numbers():
    ts = load_targets("himmetoglu2009_bmh")
    by = {t.quantity: t for t in ts.targets}
    # Table 4 (BMH column) and §4 events of the seed paper
    assert [by[f"torso_max_rotation_deg.TS{i}"].value for i in range(1, 6)] == [22.3, 19.4, 13.0, -7.3, -9.7]
    assert by["events.max_head_retraction_s"].value == 0.089
    assert by["events.pelvis_seatback_separation_s"].value == 0.175
    vol = load_targets("representative_volunteer")
    assert [t.value for t in vol.targets] == [17.0, 13.0, 5.0, -9.0, -4.0]
    assert all(t.source.startswith(("SEED", "estimate")) for t in ts.targets + vol.targets)


def test_score_hand_computed():
    ts = load_targets("himmetoglu2009_bmh")
    summary = {"torso_max_rotation_deg": {"TS1": 22.3 + 2.5, "TS2": 19.4, "TS3": 13.0 - 5.0, "TS4": -7.3, "TS5": -9.7},
               "events": {"max_head_retraction_s": 0.089, "pelvis_seatback_separation_s": None},
               "pulse": {"delta_v_kmh": 9.3, "peak_accel_g": 3.8, "mean_accel_g": 1.8},
               "peaks": {"head_rel_t1_rot_deg": {"max": 63.0}, "t1_x_m": {"min": -0.05}},
               "ramping": {"t1_rise_m": 0.01}}
    f, rows = score(summary, ts, {"high_severity": {"end_stops": {"max_excursion_deg": 5.5}}})
    r = {row["quantity"]: row for row in rows}
    assert r["torso_max_rotation_deg.TS1"]["cost"] == pytest.approx(1.0) and r["torso_max_rotation_deg.TS1"]["pass"]
    assert r["torso_max_rotation_deg.TS3"]["cost"] == pytest.approx(4.0) and not r["torso_max_rotation_deg.TS3"]["pass"]
    # a missing event costs the fixed penalty and fails
    assert r["events.pelvis_seatback_separation_s"]["cost"] == 100.0
    # range: 63 deg is 3 deg above 60 with a 3 deg tolerance -> cost 1
    assert r["peaks.head_rel_t1_rot_deg.max"]["cost"] == pytest.approx(1.0)
    # the 35 km/h scenario: 5.5 deg fails the 5 deg margin; the fit aims at <= 4.8 deg,
    # 0.7 deg short with a tolerance of 0.5 deg -> cost 1.96
    assert r["end_stops.max_excursion_deg"]["cost"] == pytest.approx(1.96)
    assert not r["end_stops.max_excursion_deg"]["pass"]
    assert r["end_stops.max_excursion_deg"]["scenario"] == "high_severity"
    # the T1 ramp (10 mm rise) is inside its fit range: no cost
    assert f == pytest.approx(1.0 + 4.0 + 100.0 + 1.0 + 1.96)
    # without the scenario's summary its target counts as missing
    f2, _ = score(summary, ts)
    assert f2 == pytest.approx(f - 1.96 + 100.0)


def test_range_fit_subrange_costs_short_of_the_aim_but_passes(tmp_path):
    ts = load_targets("himmetoglu2009_bmh")
    t1 = next(t for t in ts.targets if t.quantity == "ramping.t1_rise_m")
    assert (t1.lower, t1.upper, t1.tolerance, t1.fit_lower, t1.fit_upper) == (0.005, 0.08, 0.003, 0.008, 0.08)
    one = TargetSet(ts.name, "", ts.model, ts.environment, (t1,), (), {}, "")
    for rise, cost, ok in [(0.010, 0.0, True),  # 2 mm beyond the aimed 8 mm: free
                           (0.006, (0.002 / 0.003) ** 2, True),  # inside the range, 2 mm short of the aim
                           (0.004, (0.004 / 0.003) ** 2, False),  # outside: 4 mm short of the aim
                           (0.081, (0.001 / 0.003) ** 2, False)]:  # above the range: fit_upper = upper
        f, rows = score({"ramping": {"t1_rise_m": rise}}, one)
        assert f == pytest.approx(cost) and rows[0]["pass"] is ok, rise
    bad = tmp_path / "t.toml"
    bad.write_text('[meta]\nname = "x"\n[[targets]]\nname = "r"\nkind = "range"\nquantity = "ramping.t1_rise_m"\n'
                   'lower = 0.0\nupper = 1.0\nfit_upper = 1.5\nunit = "m"\nsource = "estimate: x"\n')
    with pytest.raises(InputError, match=r"targets\[0\] \('r'\): fit range \[0, 1\.5\], expected lower <= fit_lower < fit_upper <= upper \(\[0, 1\]\)"):
        load_targets(bad)


def test_bounds_are_enforced_by_the_loader():
    with pytest.raises(ModelDefinitionError, match=r"joints\.t3\.damping_a\.value: 100\.0 N\*m\*s/rad, outside its bounds \[0\.5, 5\.0\]"):
        load_case(overrides={"joints.t3.damping_a": 100.0})


def test_parameter_defs_need_bounds():
    ts = _small_targets()
    bad = TargetSet(ts.name, "", ts.model, ts.environment, ts.targets, (("joints.t3.stiffness",),), {}, "")
    with pytest.raises(InputError, match="has no bounds"):
        parameter_defs(bad, ts.model, ts.environment)
    defs = parameter_defs(ts, ts.model, ts.environment)
    assert [d.paths for d in defs] == [p for p in ts.parameters]
    for d in defs:
        assert d.lower <= d.initial <= d.upper
        assert d.value(d.u(d.initial)) == pytest.approx(d.initial)


def test_calibration_reduces_objective_resumes_and_is_reproducible(tmp_path):
    ts = _small_targets()  # popsize 6
    a = calibrate(ts, tmp_path / "a", max_evaluations=26)
    assert a.objective < a.initial_objective
    lines = (tmp_path / "a" / "journal.jsonl").read_text().splitlines()
    # exactly the budget: 26 CMA-ES evaluations (phases of 15 and 11, each cut to its
    # budget) + the start point, one journal line each after the header
    assert a.evaluations == 26 + 1
    assert len(lines) == 1 + a.evaluations
    assert sum(json.loads(x).get("phase") == 0 for x in lines[1:]) == int(0.6 * 26)
    # same seed, fresh folder: identical result
    b = calibrate(ts, tmp_path / "b", max_evaluations=26)
    np.testing.assert_array_equal(a.best_u, b.best_u)
    # interrupted: the journal keeps its header, 10 evaluations and half a line
    (tmp_path / "c").mkdir()
    cut = lines[:11] + [lines[11][: len(lines[11]) // 2]]
    (tmp_path / "c" / "journal.jsonl").write_text("\n".join(cut))
    seen = []
    c = calibrate(ts, tmp_path / "c", max_evaluations=26, progress=lambda *a: seen.append(a))
    assert c.evaluated_now == a.evaluations - 10
    np.testing.assert_array_equal(a.best_u, c.best_u)
    assert c.objective == a.objective
    c_lines = (tmp_path / "c" / "journal.jsonl").read_text().splitlines()
    assert len(c_lines) == len(lines) and all(json.loads(x) for x in c_lines)  # the cut line was repaired
    # progress: (done, total, best, computed now); the replayed ones are not "computed"
    assert seen[-1][0] == seen[-1][1] == 27 and seen[-1][3] == 17
    # outputs: named and described as calibrated, load, values inside bounds and marked
    rep = json.loads((tmp_path / "a" / "calibration.json").read_text())
    assert rep["evaluations"] == a.evaluations
    assert rep["files"] == ["bmh50m_calibrated.toml", "jari_rigid_seat_calibrated.toml"]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == [
        ".bmh-run.json", "bmh50m_calibrated.toml", "calibration.json", "jari_rigid_seat_calibrated.toml",
        "journal.jsonl"]
    m, e = load_case(tmp_path / "a" / "bmh50m_calibrated.toml", tmp_path / "a" / "jari_rigid_seat_calibrated.toml")
    assert m.name == "bmh50m_calibrated"
    meta = tomllib.loads((tmp_path / "a" / "bmh50m_calibrated.toml").read_text())["meta"]
    assert "calibrated by `bmh calibrate himmetoglu2009_bmh`" in meta["description"]
    assert "before calibration" not in meta["description"]
    cal = {p.path: p for p in m.parameters + e.parameters if p.source_class == "calibrated"}
    assert set(cal) == {"joints.t11_t12.damping_a", "joints.l3_l4.damping_a", "contact_laws.torso.friction"}
    for p in cal.values():
        lo, hi = p.bounds
        assert lo <= p.value <= hi


def test_fast_path_scores_like_simulate():
    """The calibration's fast path (no warm start) gives bmh.run.simulate's score exactly."""
    from bmh.calibration.calibrate import evaluate_point, run_and_score

    ts = load_targets("himmetoglu2009_bmh")
    over = {"joints.t3.damping_a": 3.0, "contact_laws.torso.friction": 0.45}
    f, rows, _ = run_and_score(ts.model, ts.environment, over, ts)
    r = evaluate_point(ts.model, ts.environment, over, ts)
    assert r["objective"] == f and r["rows"] == rows


def test_journal_of_another_calibration_is_refused(tmp_path):
    ts = _small_targets()
    calibrate(ts, tmp_path / "a", max_evaluations=6)
    other = _small_targets(2)
    before = (tmp_path / "a" / "journal.jsonl").read_text()
    with pytest.raises(InputError, match=r"written for another calibration \(differs in: parameters\)"):
        calibrate(other, tmp_path / "a", max_evaluations=6)
    assert (tmp_path / "a" / "journal.jsonl").read_text() == before


def test_calibration_output_folder_with_user_files_is_refused(tmp_path):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"holds 1 file bmh did not write \(notes\.txt\)"):
        calibrate(_small_targets(), tmp_path / "o", max_evaluations=6)
    assert [p.name for p in (tmp_path / "o").iterdir()] == ["notes.txt"]


def test_set_values_in_toml_keeps_comments():
    text = '# c\n[joints.t3]\nparent = "ts2"\nstiffness = { value = 565.0, unit = "N*m/rad", source = "SEED: Table 5" }\n'
    out, missing = set_values_in_toml(text, {"joints.t3.stiffness": 600.0, "joints.t3.nothing": 1.0}, "x")
    assert missing == ["joints.t3.nothing"]
    d = tomllib.loads(out)
    assert d["joints"]["t3"]["stiffness"]["value"] == 600.0
    assert d["joints"]["t3"]["stiffness"]["source"] == "calibrated: x (first estimate: SEED: Table 5)"
    assert out.startswith("# c\n")
