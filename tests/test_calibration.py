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
    with pytest.raises(ModelDefinitionError, match=r"joints\.t3\.damping_a\.value: 100\.0 N\*m\*s/rad, outside its bounds \[0\.5, 60\.0\]"):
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
    ts = _small_targets()
    a = calibrate(ts, tmp_path / "a", journal=tmp_path / "a.jsonl", max_evaluations=24)
    assert a.objective < a.initial_objective
    lines = (tmp_path / "a.jsonl").read_text().splitlines()
    assert len(lines) == 1 + a.evaluations  # header + one line per evaluation
    assert a.evaluations >= 24
    # same seed, fresh journal: identical result
    b = calibrate(ts, tmp_path / "b", journal=tmp_path / "b.jsonl", max_evaluations=24)
    np.testing.assert_array_equal(a.best_u, b.best_u)
    # interrupted: the journal keeps its header, 10 evaluations and half a line
    cut = lines[:11] + [lines[11][: len(lines[11]) // 2]]
    (tmp_path / "c.jsonl").write_text("\n".join(cut))
    c = calibrate(ts, tmp_path / "c", journal=tmp_path / "c.jsonl", max_evaluations=24)
    assert c.evaluated_now == a.evaluations - 10
    np.testing.assert_array_equal(a.best_u, c.best_u)
    # outputs: calibrated TOML loads, values inside bounds and marked calibrated
    rep = json.loads((tmp_path / "a" / "calibration.json").read_text())
    assert rep["evaluations"] == a.evaluations
    m, e = load_case(tmp_path / "a" / "bmh50m_first_estimate.toml", tmp_path / "a" / "jari_rigid_seat_first_estimate.toml")
    cal = {p.path: p for p in m.parameters + e.parameters if p.source_class == "calibrated"}
    assert set(cal) == {"joints.t11_t12.damping_a", "joints.l3_l4.damping_a", "contact_laws.torso.friction"}
    for p in cal.values():
        lo, hi = p.bounds
        assert lo <= p.value <= hi


def test_journal_of_another_calibration_is_refused(tmp_path):
    ts = _small_targets()
    calibrate(ts, tmp_path / "a", journal=tmp_path / "j.jsonl", max_evaluations=6)
    other = _small_targets(2)
    with pytest.raises(InputError, match="written for another calibration"):
        calibrate(other, tmp_path / "b", journal=tmp_path / "j.jsonl", max_evaluations=6)


def test_set_values_in_toml_keeps_comments():
    text = '# c\n[joints.t3]\nparent = "ts2"\nstiffness = { value = 565.0, unit = "N*m/rad", source = "SEED: Table 5" }\n'
    out, missing = set_values_in_toml(text, {"joints.t3.stiffness": 600.0, "joints.t3.nothing": 1.0}, "x")
    assert missing == ["joints.t3.nothing"]
    d = tomllib.loads(out)
    assert d["joints"]["t3"]["stiffness"]["value"] == 600.0
    assert d["joints"]["t3"]["stiffness"]["source"] == "calibrated: x (first estimate: SEED: Table 5)"
    assert out.startswith("# c\n")
