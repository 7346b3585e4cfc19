"""`bmh validate` / bmh.validation.validate and the Morris screening (bmh.study.sensitivity).

Few model runs (each ~40 ms, a validate call ~2 s of plots): one validation with a
2-trajectory sensitivity shared by most tests, two without sensitivity for the end-stop
check, two small Morris designs and one CLI run.
"""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest
import xarray as xr

import bmh
from bmh.calibration.calibrate import ParamDef
from bmh.calibration.targets import load_targets, score
from bmh.cli.main import main
from bmh.errors import InputError
from bmh.model import load_case
from bmh.run import simulate
from bmh.study import make_executor
from bmh.study.sensitivity import morris_screening, param_label
from bmh.validation import ValidationReport, end_stop_excursions, validate

TARGET_SETS = ("himmetoglu2009_physio", "himmetoglu2009_bmh", "representative_volunteer")
#: the shipped model's documented misses of its own targets (tests/test_calibration_full.py)
from test_calibration_full import DOCUMENTED_MISSES  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> ValidationReport:
    out = tmp_path_factory.mktemp("validation") / "report"
    with make_executor("serial") as ex:
        return validate(out, sensitivity_trajectories=2, executor=ex)


# --------------------------------------------------------------------------- the report folder


def test_report_files_exist(report):
    out = report.out_dir
    files = ["report.md", "validation.json", "motion.png", "sensitivity.png", "sensitivity_runs.csv",
             "motion_high_severity.png",
             *(f"plots/{n}" for n in ("fig11_t1.png", "fig12_head.png", "fig13_ic_spine.png", "fig15_torso.png", "pulse.png"))]
    # the shipped model runs through at 35 km/h (docs/validation.md), so its motion strip is there
    assert report.high_severity["numerical_failure"] is False
    for f in files:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
        if f.endswith(".png"):
            assert (out / f).read_bytes()[:8] == PNG_MAGIC, f
    assert not [p.name for p in out.parent.iterdir() if p.name.startswith(".report.tmp-")]


def test_report_md_tables_and_images(report):
    md = (report.out_dir / "report.md").read_text()
    for name in TARGET_SETS:
        assert f"### Target set `{name}`" in md
        section = md.split(f"### Target set `{name}`")[1].split("\n### ")[0].split("\n## ")[0]
        for t in load_targets(name).targets:
            lines = [ln for ln in section.splitlines() if ln.startswith(f"| {t.name} | `{t.quantity}` |")]
            assert len(lines) == 1, t.name
            row = next(r for r in report.rows[name] if r["name"] == t.name)
            assert ("PASS" in lines[0]) == row["pass"] and ("FAIL" in lines[0]) == (not row["pass"])
            assert " ".join(t.source.split()).replace("|", "\\|") in lines[0]
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    for needed in ("plots/fig11_t1.png", "plots/fig12_head.png", "plots/fig13_ic_spine.png", "plots/fig15_torso.png",
                   "motion.png", "sensitivity.png"):
        assert needed in links
    for link in links:
        assert (report.out_dir / link).is_file(), link
    for section in ("## 3. High-severity check", "## 4. Parameters and their sources", "### Parameters with bounds",
                    "## 5. Sensitivity (Morris screening)"):
        assert section in md
    # the shipped model passes its own validation but for the documented misses
    # (docs/validation.md, "The verdict")
    assert report.all_pass is (not DOCUMENTED_MISSES)
    assert ("**Overall: PASS**" in md) is (not DOCUMENTED_MISSES)


def test_validation_json_rows_agree_with_score(report):
    doc = json.loads((report.out_dir / "validation.json").read_text())
    assert doc["report"] == "bmh-validation" and doc["all_pass"] == report.all_pass
    assert doc["bmh_version"] == bmh.__version__ != "unknown"
    # the same summary scored again, and an independent rerun of the deterministic model
    from bmh.calibration.calibrate import scenario_summary

    fresh = simulate("bmh50m", "jari").summary
    for name in TARGET_SETS:
        ts = load_targets(name)
        # targets of a scenario (the 35 km/h run) are scored on that run's summary
        scen = {n: scenario_summary(ts, n, "bmh50m", "jari", {}) for n in ts.scenario_names()}
        f_json, rows_json = score(doc["summary"], ts, scen)
        f_run, rows_run = score(fresh, ts, scen)
        stored = doc["targets"][name]["rows"]
        assert [r["name"] for r in stored] == [t.name for t in ts.targets]
        for a, b, c in zip(stored, rows_json, rows_run):
            assert a["pass"] == b["pass"] == c["pass"], a["name"]
            for k in ("model", "target", "error", "lower", "upper", "cost"):
                if a.get(k) is None:
                    assert b.get(k) is None and c.get(k) is None
                else:
                    assert a[k] == pytest.approx(b[k], rel=1e-12, abs=1e-15)
                    assert a[k] == pytest.approx(c[k], rel=1e-6, abs=1e-9)  # rerun: solver round-off only
        assert doc["targets"][name]["objective"] == pytest.approx(f_json, rel=1e-9)
        assert report.objectives[name] == pytest.approx(f_run, rel=1e-6)
    # the verdict of the shipped model: every target of the first set and the high-severity
    # check pass (a failing target or check is test_target_miss_fails_the_verdict and
    # test_soft_end_stop_fails_the_high_severity_check)
    assert {r["name"] for r in doc["targets"][TARGET_SETS[0]]["rows"] if not r["pass"]} == DOCUMENTED_MISSES
    assert doc["high_severity"]["pass"] is True and doc["all_pass"] is (not DOCUMENTED_MISSES)


def test_parameter_listing_and_counts(report):
    mspec, espec = load_case("bmh50m", "jari")
    params = [*mspec.parameters, *espec.parameters]
    assert sum(report.source_class_counts.values()) == len(params)
    for c in ("seed", "src", "derived", "estimate", "calibrated"):
        assert c in report.source_class_counts
    # every parameter that has bounds or is calibrated is listed, and nothing else
    expected = {p.path for p in params if p.bounds is not None or p.source.lower().startswith("calibrated")}
    assert {p["path"] for p in report.parameters} == expected
    some = next(p for p in report.parameters if p["path"] == "joints.l3_l4.damping_a")
    assert some["bounds"] == [0.5, 5.0] and some["source"] and some["bounds_source"]
    md = (report.out_dir / "report.md").read_text()
    assert "| `joints.l3_l4.damping_a` |" in md


# --------------------------------------------------------------------------- high-severity check


def test_high_severity_reports_every_joint(report):
    hs = report.high_severity
    assert hs["pulse_scale"] == pytest.approx(35.0 / 9.3, rel=1e-6)
    assert not hs["numerical_failure"]
    assert hs["delta_v_kmh"] == pytest.approx(35.0, abs=0.1)
    joints = [j.name for j in load_case("bmh50m", "jari")[0].joints]
    assert [r["joint"] for r in hs["joints"]] == joints
    # independent evaluation of the same 35 km/h run
    ds = simulate("bmh50m", "jari", pulse_scale=35.0 / 9.3, criteria=False).responses
    for r in hs["joints"]:
        d = ds["joint_deflection_deg"].sel(joint=r["joint"]).values
        lo = float(ds["joint_rom_lower_deg"].sel(joint=r["joint"]))
        hi = float(ds["joint_rom_upper_deg"].sel(joint=r["joint"]))
        excursion = max(0.0, d.max() - hi, lo - d.min())
        assert r["excursion_deg"] == pytest.approx(excursion, rel=1e-6, abs=1e-6)
        # the shipped model: every joint within the 5 deg margin (docs/validation.md)
        assert excursion <= 5.0 and r["pass"] is True, r["joint"]
    assert hs["pass"] is True and hs["failed_joints"] == []
    md = (report.out_dir / "report.md").read_text()
    for r in hs["joints"]:
        assert re.search(rf"^\| `{r['joint']}` \|.*\| {r['excursion_deg']:.2f} \|", md, re.M), r["joint"]


def _synthetic(defl: np.ndarray, lo: list[float], hi: list[float]) -> xr.Dataset:
    t = np.arange(defl.shape[0]) * 0.01
    return xr.Dataset({"joint_deflection_deg": (("time_s", "joint"), defl),
                       "joint_rom_lower_deg": (("joint",), np.array(lo)),
                       "joint_rom_upper_deg": (("joint",), np.array(hi))},
                      coords={"time_s": t, "joint": ["a", "b", "c"]})


def test_end_stop_excursions_by_hand():
    # joint a: ROM [-5, 10], reaches 13 at t = 0.02 s -> 3 deg beyond, extension side
    # joint b: stays inside [-5, 10] -> 0
    # joint c: ROM [-4, 4], reaches -9.5 at t = 0.03 s -> 5.5 deg beyond, flexion side
    defl = np.array([[0.0, 0.0, 0.0], [8.0, 9.9, -2.0], [13.0, -4.9, -6.0], [11.0, 1.0, -9.5]])
    rows = end_stop_excursions(_synthetic(defl, [-5, -5, -4], [10, 10, 4]), margin_deg=5.0)
    a, b, c = rows
    assert (a["excursion_deg"], a["side"], a["t_excursion_s"], a["pass"]) == (pytest.approx(3.0), "extension", pytest.approx(0.02), True)
    assert (b["excursion_deg"], b["side"], b["t_excursion_s"], b["pass"]) == (0.0, "inside", None, True)
    assert (c["excursion_deg"], c["side"], c["t_excursion_s"], c["pass"]) == (pytest.approx(5.5), "flexion", pytest.approx(0.03), False)
    # only the checked joints count
    rows = end_stop_excursions(_synthetic(defl, [-5, -5, -4], [10, 10, 4]), margin_deg=2.0, joints=["b"])
    assert [r["pass"] for r in rows] == [True, True, True] and [r["checked"] for r in rows] == [False, True, False]


def test_soft_end_stop_fails_the_high_severity_check(tmp_path):
    """The same check on one joint: a stiff end stop holds T11-T12 within a few degrees
    at 35 km/h, a soft one (lowest end stiffness of its bounds, no hardening) lets it
    bottom out, and the check fails."""
    stiff = validate(tmp_path / "stiff", sensitivity=False, end_stop_joints=["t11_t12"],
                     overrides={"joints.t11_t12.end_stiffness": 5000.0, "joints.t11_t12.end_hardening": 5.0e5})
    soft = validate(tmp_path / "soft", sensitivity=False, end_stop_joints=["t11_t12"],
                    overrides={"joints.t11_t12.end_stiffness": 200.0, "joints.t11_t12.end_hardening": 0.0})
    s = next(r for r in stiff.high_severity["joints"] if r["joint"] == "t11_t12")
    w = next(r for r in soft.high_severity["joints"] if r["joint"] == "t11_t12")
    assert stiff.high_severity["pass"] and s["pass"]
    assert not soft.high_severity["pass"] and not soft.all_pass
    assert soft.high_severity["failed_joints"] == ["t11_t12"]
    assert w["excursion_deg"] > 5.0 > s["excursion_deg"]
    assert w["side"] == "extension"  # the torso bends rearward over the seat back
    md = (tmp_path / "soft" / "report.md").read_text()
    assert "high-severity check (35 km/h): FAIL" in md
    assert "**Overall: FAIL**" in md and "**Overall: PASS**" not in md
    assert "Overrides: `joints.t11_t12.end_stiffness = 200.0`" in md
    assert "Not run (`--no-sensitivity`)" in md


def test_target_miss_fails_the_verdict(tmp_path):
    """A target of the first set that misses fails the verdict even when the 35 km/h check
    passes: a T3 joint ~5x as stiff as Table 5 gives (565 N m/rad) holds TS1 below
    the paper's 22.3 +- 2.5 deg."""
    rep = validate(tmp_path / "miss", sensitivity=False, overrides={"joints.t3.stiffness": 3000.0})
    failed = [r["name"] for r in rep.rows["himmetoglu2009_physio"] if not r["pass"]]
    assert "TS1 largest rotation" in failed
    assert rep.high_severity["pass"] is True
    assert rep.all_pass is False
    md = (tmp_path / "miss" / "report.md").read_text()
    assert "**Overall: FAIL**" in md


def test_bad_input_leaves_the_folder_alone(tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    with pytest.raises(InputError, match="no_such_targets"):
        validate(out, targets=["no_such_targets"], sensitivity=False)
    with pytest.raises(InputError, match="end_stop_margin_deg"):
        validate(out, end_stop_margin_deg=-1.0, sensitivity=False)
    with pytest.raises(InputError, match="not a joint"):
        validate(out, end_stop_joints=["t99"], sensitivity=False)
    with pytest.raises(InputError, match=r"sensitivity_outputs: 'torso_max_rotation_deg\.TS6' is not a number of "
                                         r"summary\.json; nearest valid path: 'torso_max_rotation_deg\.TS[1-5]'"):
        validate(out, sensitivity_outputs=["peaks.t1_x_m.min", "torso_max_rotation_deg.TS6"])
    with pytest.raises(InputError, match="no \\[calibration\\] parameters"):
        validate(out, targets=["representative_volunteer"])
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


# --------------------------------------------------------------------------- Morris screening


def test_sensitivity_section(report):
    sens = report.sensitivity
    ts = load_targets(TARGET_SETS[0])
    assert len(sens["parameters"]) == len(ts.parameters)
    assert sens["runs"] == 2 * (len(ts.parameters) + 1)
    assert sens["outputs"] == [t.quantity for t in ts.targets if not t.quantity.startswith("pulse.") and not t.scenario]
    f = sens["failed"]
    assert f["count"] == f["numerical"] + f["invalid"]
    with open(report.out_dir / "sensitivity_runs.csv") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == sens["runs"] + 1
    assert sum(r[-1] != "" for r in rows[1:]) == f["count"]
    md = (report.out_dir / "report.md").read_text()
    for q in sens["outputs"]:
        r = sens["results"][q]
        if r is not None:
            assert f"### `{q}`" in md
            assert f"| 1 | `{r['ranking'][0]}` |" in md


def test_param_label():
    assert param_label(["joints.t3.damping_t1"]) == "joints.t3.damping_t1"
    assert param_label(["joints.t3.damping_t1", "joints.t5.damping_t1"]) == "joints.{t3,t5}.damping_t1"
    assert param_label(["a.b", "c.d"]) == "a.b+c.d"


# the shoulder's damping is constant (A = B = C), so its switching time t2 cannot matter
CONSTANT_SHOULDER = {"joints.shoulder.damping_a": 0.5, "joints.shoulder.damping_b": 0.5,
                     "joints.shoulder.damping_c": 0.5}


def test_morris_screening_hand_checkable():
    defs = [
        ParamDef(("joints.elbow.damping_a", "joints.elbow.damping_b", "joints.elbow.damping_c"),
                 0.06, 1.5, True, 0.3, "N*m*s/rad", "test"),  # the file's bounds
        # the in-ROM stiffness of the joint right above TS5, 0.5x to 2x its Table 5 value
        ParamDef(("joints.l3_l4.stiffness",), 112.5, 450.0, True, 225.0, "N*m/rad", "test"),
        ParamDef(("joints.shoulder.damping_t2",), 110.0, 170.0, False, 130.0, "ms", "test"),
    ]
    outputs = ["torso_max_rotation_deg.TS5", "pulse.delta_v_kmh"]
    with make_executor("serial") as ex:
        res = morris_screening(defs, outputs, trajectories=4, levels=4, seed=3, executor=ex,
                               overrides=CONSTANT_SHOULDER)
    elbow, lumbar, shoulder_t2 = res["parameters"]
    assert res["runs"] == 4 * (3 + 1) and res["failed"]["count"] == 0
    ts5, dv = res["results"]["torso_max_rotation_deg.TS5"], res["results"]["pulse.delta_v_kmh"]
    # the pulse does not depend on the occupant
    assert all(v == 0.0 for v in dv["mu_star"].values())
    # constant damping: the switching time has no effect at all
    assert ts5["mu_star"][shoulder_t2] == 0.0 and ts5["sigma"][shoulder_t2] == 0.0
    # the lowest torso joint (next to TS5) matters more for TS5 than the elbow (the arms
    # swing beside the seat back and move the torso only through the shoulder)
    assert ts5["mu_star"][lumbar] > 0.0
    assert ts5["mu_star"][elbow] < 0.5 * ts5["mu_star"][lumbar]
    assert ts5["ranking"][0] == lumbar
    for key in ("mu_star", "sigma", "mu_star_conf"):
        assert set(ts5[key]) == set(res["parameters"])
        assert all(math.isfinite(v) and v >= 0 for v in ts5[key].values())
    assert res["ranking"][0] == lumbar


def test_morris_counts_failed_runs():
    """Sampled damping onsets outside the bounds (the EMG-onset window) are rejected by the loader: counted as
    'invalid' and replaced by the mean, never raised."""
    fixed = {"joints.l3_l4.damping_t2": 130.0, "joints.l3_l4.damping_t3": 180.0, "joints.l3_l4.damping_t4": 220.0}
    defs = [ParamDef(("joints.l3_l4.damping_t1",), 80.0, 120.0, False, 100.0, "ms", "test"),
            ParamDef(("joints.l3_l4.damping_a",), 0.5, 5.0, True, 4.0, "N*m*s/rad", "test")]
    with make_executor("serial") as ex:
        res = morris_screening(defs, ["torso_max_rotation_deg.TS5"], trajectories=4, seed=5, executor=ex,
                               overrides=fixed)
    u = np.array(res["samples_u"])
    t1 = 80.0 + 40.0 * u[:, 0]
    bad = (t1 < 84.0) | (t1 > 110.0)  # outside the file's bounds [84, 110] ms (EMG onsets)
    assert bad.any() and not bad.all()  # the design (seed 5) has both
    assert res["failed"]["invalid"] == int(bad.sum()) and res["failed"]["numerical"] == 0
    assert res["failures"] == ["invalid" if b else None for b in bad]
    assert res["missing"]["torso_max_rotation_deg.TS5"] == int(bad.sum())
    assert any("outside its bounds" in m for m in res["failed"]["messages"])
    # an elementary effect is valid when both of its runs are: 2 steps per trajectory of 3 runs
    steps_valid = {lab: 0 for lab in res["parameters"]}
    for base in range(0, len(u), 3):
        for s in range(2):
            a, b = base + s, base + s + 1
            i = int(np.argmax(np.abs(u[b] - u[a])))
            steps_valid[res["parameters"][i]] += int(not bad[a] and not bad[b])
    assert res["results"]["torso_max_rotation_deg.TS5"]["valid_effects"] == steps_valid
    assert all(v is None for v, b in zip((row[0] for row in res["values"]), bad) if b)


def test_morris_rejects_bad_arguments():
    d = ParamDef(("joints.l3_l4.damping_a",), 0.5, 60.0, True, 4.0, "N*m*s/rad", "test")
    with pytest.raises(InputError, match="trajectories"):
        morris_screening([d], ["peaks.t1_x_m.min"], trajectories=1)
    with pytest.raises(InputError, match="levels"):
        morris_screening([d], ["peaks.t1_x_m.min"], levels=3)
    with pytest.raises(InputError, match="twice"):
        morris_screening([d, d], ["peaks.t1_x_m.min"])
    with pytest.raises(InputError, match="no outputs"):
        morris_screening([d], [])


# --------------------------------------------------------------------------- CLI


def test_cli_validate_exit_code_follows_the_verdict(tmp_path, capsys):
    out = tmp_path / "val"
    rc = main(["validate", "--out", str(out), "--no-sensitivity", "--executor", "serial",
               "--set", "joints.t11_t12.end_stiffness=200", "--set", "joints.t11_t12.end_hardening=0"])
    doc = json.loads((out / "validation.json").read_text())
    assert doc["sensitivity"] is None and doc["high_severity"]["pass"] is False
    assert doc["overrides"] == {"joints.t11_t12.end_stiffness": 200.0, "joints.t11_t12.end_hardening": 0.0}
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and err[0].startswith("bmh: validation failed:")
    assert "high-severity" in err[0]


@pytest.mark.parametrize("args, message", [
    (["--targets", "no_such_targets"], "no_such_targets"),
    (["--end-stop-margin", "-2"], "end_stop_margin_deg"),
    (["--trajectories", "1"], "--trajectories"),
    (["--set", "joints.nope.stiffness=3"], "joints.nope"),
])
def test_cli_validate_bad_input_one_line(tmp_path, capsys, args, message):
    out = tmp_path / "val"
    rc = main(["validate", "--out", str(out), "--executor", "serial", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and message in err[0] and err[0].startswith("bmh: error:")
    assert not out.exists()


@pytest.mark.slow
def test_morris_process_pool_gives_the_serial_result():
    """The runs go through the executor: a process pool (spawned workers) computes the
    same design and the same indices as this process."""
    defs = [ParamDef(("joints.l3_l4.damping_a",), 0.5, 5.0, True, 4.0, "N*m*s/rad", "test"),
            ParamDef(("joints.t11_t12.damping_a",), 0.5, 5.0, True, 3.0, "N*m*s/rad", "test")]
    outputs = ["torso_max_rotation_deg.TS4", "peaks.t1_x_m.min"]
    with make_executor("serial") as ex:
        serial = morris_screening(defs, outputs, trajectories=3, executor=ex)
    with make_executor("process", 2) as ex:
        pooled = morris_screening(defs, outputs, trajectories=3, executor=ex)
    assert pooled["samples_u"] == serial["samples_u"]
    np.testing.assert_allclose(np.array(pooled["values"], dtype=float), np.array(serial["values"], dtype=float),
                               rtol=1e-12)
    assert serial["failed"]["count"] == 0  # every sample inside the bounds: a real comparison
    for q in outputs:
        assert pooled["results"][q]["ranking"] == serial["results"][q]["ranking"]


def test_morris_follows_a_missed_seated_balance_from_the_shipped_case():
    """The seat back at 25 deg (within its file bounds 15-30 deg) with the posture of the
    shipped seat kept (the factor moves the seat's set-up angle `seating.back_angle` with the
    back, so the occupant is not re-seated: docs/model.md, "Seating" -- re-seated, the 25 deg
    back balances directly): the equilibrium solver's fixed starts miss the seated balance
    there (issue 22 item 11: 74 of the 390 runs of the default screen failed so), the screen
    follows it from the shipped 20.25 deg instead. The runs at 15, 20 and 30 deg solve
    directly and are not retried."""
    d = ParamDef(("seat.planes.seat_back.normal_angle", "seating.back_angle"), 15.0, 30.0, False, 20.2533, "deg",
                 "test")
    outputs = ["seat_contact.seat_back.initial_force_n", "torso_max_rotation_deg.TS1"]
    with make_executor("serial") as ex:
        res = morris_screening([d], outputs, trajectories=3, levels=4, seed=1, executor=ex)
    angles = 15.0 + 15.0 * np.array(res["samples_u"])[:, 0]
    assert sorted(set(np.round(angles, 6))) == [15.0, 20.0, 25.0, 30.0]  # the design has all four
    assert res["failed"]["count"] == 0
    assert res["continued"] == [i for i, a in enumerate(angles) if abs(a - 25.0) < 1e-9]
    assert res["failed"]["continued"] == len(res["continued"]) == 1
    # the followed balance is a seated one: the back carries the occupant at rest, and its
    # load lies between the neighbouring angles' (a more reclined back carries more)
    f = {round(a): row[0] for a, row in zip(angles, res["values"])}
    assert f[20] < f[25] < f[30], f


def test_morris_over_the_seat_back_angle_needs_no_continuation_with_seating():
    """The same screen with the occupant re-seated at each angle (the seating procedure):
    every angle balances directly, none is followed from the shipped case."""
    d = ParamDef(("seat.planes.seat_back.normal_angle",), 15.0, 30.0, False, 20.2533, "deg", "test")
    with make_executor("serial") as ex:
        res = morris_screening([d], ["seat_contact.seat_back.initial_force_n"], trajectories=3, levels=4, seed=1,
                               executor=ex)
    assert res["failed"]["count"] == 0 and res["continued"] == []
