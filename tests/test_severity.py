"""Severity sweep (9.3 / 16 / 24 / 35 km/h) and its plausibility limits.

The limits are asserted on the shipped model. It meets all of them but one: over the whole
record (rebound included) the unbelted occupant without muscles floats above the seat pan
for 133-185 ms at 16-35 km/h (issue 20; strict xfails, so a fix shows as a failure here).
"""

from __future__ import annotations

import numpy as np
import pytest

from bmh.responses import longest_gap_s
from bmh.validation import severity as sev


def test_longest_gap_by_hand():
    t = np.arange(0, 0.2001, 0.001)
    f = np.full(t.size, 100.0)
    f[(t >= 0.030) & (t < 0.050)] = 0.0  # 20 ms
    f[(t >= 0.100) & (t < 0.170)] = 0.5  # 70 ms, below the 1 N threshold
    assert longest_gap_s(t, f, 0.2) == (pytest.approx(0.070), pytest.approx(0.100))
    # only the part inside the window counts
    assert longest_gap_s(t, f, 0.120) == (pytest.approx(0.020), pytest.approx(0.030))
    assert longest_gap_s(t, np.full(t.size, 5.0), 0.2) == (0.0, None)


def _metrics(dv, t1_ratio=2.0, gap=0.0, ext=20.0, nkm=0.3, nic=5.0):
    return {"delta_v_kmh": dv, "t1_accel_ratio": t1_ratio, "end_stop_excursion_deg": 1.0,
            "nkm": nkm, "nic_m2_s2": nic,
            "neck_my": {"upper": {"extension_nm": ext, "flexion_nm": 1.0},
                        "lower": {"extension_nm": 0.5 * ext, "flexion_nm": 1.0}},
            "contact": {"seat_back": {"in_contact_at_start": True, "longest_loss_during_pulse_s": gap},
                        "thighs_on_pan": {"in_contact_at_start": False, "longest_loss_during_pulse_s": 0.3},
                        "seat_pan": {"in_contact_at_start": True, "longest_loss_during_pulse_s": 0.0,
                                     "longest_loss_whole_run_s": 0.0, "loss_start_whole_run_s": None}}}


def test_seat_pan_limit_by_hand():
    m = _metrics(16.0)
    m["contact"]["seat_pan"] = {"in_contact_at_start": True, "longest_loss_during_pulse_s": 0.0,
                                "longest_loss_whole_run_s": 0.051, "loss_start_whole_run_s": 0.2}
    lim = sev.check_limits(m)["seat_pan_whole_record"]
    assert lim["pass"] is False and lim["value"] == 0.051 and lim["start_s"] == 0.2
    m["contact"]["seat_pan"]["longest_loss_whole_run_s"] = 0.049
    assert sev.check_limits(m)["seat_pan_whole_record"]["pass"] is True
    # a pan the occupant does not touch at t = 0 cannot be lost; no pan at all: not applicable
    m["contact"]["seat_pan"]["in_contact_at_start"] = False
    assert sev.check_limits(m)["seat_pan_whole_record"]["pass"] is None
    del m["contact"]["seat_pan"]
    assert sev.check_limits(m)["seat_pan_whole_record"]["pass"] is None


def test_limits_by_hand():
    ok = sev.check_limits(_metrics(9.3))
    assert all(v["pass"] for v in ok.values())
    bad = sev.check_limits(_metrics(9.3, t1_ratio=3.1, gap=0.051, ext=48.0, nkm=1.2, nic=16.0))
    assert [k for k, v in bad.items() if v["pass"] is False] == [
        "t1_accel_ratio", "seat_contact", "neck_moment_extension", "nkm", "nic"]
    assert bad["seat_contact"]["group"] == "seat_back"  # a group not in contact at t=0 does not count
    # the neck tolerances apply only at the volunteer severity
    hi = sev.check_limits(_metrics(35.0, ext=200.0, nkm=5.0, nic=200.0))
    assert hi["neck_moment_extension"]["pass"] is None and hi["nkm"]["pass"] is None
    assert hi["t1_accel_ratio"]["pass"] is True


@pytest.fixture(scope="module")
def sweep():
    return sev.severity_sweep("bmh50m", "jari")


def test_sweep_runs_every_severity(sweep, tmp_path):
    dvs = [r["metrics"]["delta_v_kmh"] for r in sweep["runs"]]
    np.testing.assert_allclose(dvs, sev.DEFAULT_DELTA_V_KMH, atol=0.05)
    assert not any(r["numerical_failure"] for r in sweep["runs"])
    # the scaled pulse: peak 3.8 g x dV / 9.3
    peaks = [r["metrics"]["sled_peak_g"] for r in sweep["runs"]]
    np.testing.assert_allclose(peaks, [3.8 * dv / 9.3 for dv in sev.DEFAULT_DELTA_V_KMH], rtol=0.01)
    files = sev.write_severity(sweep, tmp_path / "sev")
    assert [p.name for p in files] == ["severity.md", "severity.csv", "severity.json"]
    assert "| 35.0 |" in files[0].read_text()


def _limit(sweep, dv, key):
    r = next(r for r in sweep["runs"] if abs(r["delta_v_kmh_requested"] - dv) < 1e-9)
    return r["limits"][key]


@pytest.mark.parametrize("key", ["t1_accel_ratio", "seat_contact", "seat_pan_whole_record", "end_stops",
                                 "neck_moment_extension", "neck_moment_flexion", "nkm", "nic"])
def test_volunteer_severity_limits(sweep, key):
    lim = _limit(sweep, 9.3, key)
    assert lim["pass"] is True, lim



@pytest.mark.parametrize("dv, key", [
    (16.0, "t1_accel_ratio"), (24.0, "t1_accel_ratio"), (35.0, "t1_accel_ratio"),
    (16.0, "seat_contact"),
    (24.0, "seat_contact"),
    (35.0, "seat_contact"),
    (16.0, "end_stops"), (24.0, "end_stops"), (35.0, "end_stops"),
])
def test_higher_severity_limits(sweep, dv, key):
    lim = _limit(sweep, dv, key)
    assert lim["pass"] is True, lim


@pytest.mark.xfail(strict=True, reason="issue 20: no belt, no muscles -- the pelvis and thighs leave the pan in the "
                                       "rebound for 133 ms (16 km/h), 159 ms (24), 185 ms (35)")
@pytest.mark.parametrize("dv", [16.0, 24.0, 35.0])
def test_higher_severity_seat_pan_whole_record(sweep, dv):
    lim = _limit(sweep, dv, "seat_pan_whole_record")
    assert lim["pass"] is True, lim


def test_cli_validate_suites(tmp_path, capsys):
    """--suite severity writes only OUT/severity (exit 1: the shipped model floats above the pan
    in the rebound at 16-35 km/h, issue 20 -- the one limit it misses, named on stderr);
    the default (all) adds the paper report and components/ in the same folder, whose
    report.md carries the severity table; a rerun into the same folder is allowed."""
    from bmh.cli.main import main

    out = tmp_path / "v"
    rc = main(["validate", "--out", str(out), "--suite", "severity"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "severity limits fail" in err[0], err
    assert (out / "severity" / "severity.md").is_file() and not (out / "report.md").exists()
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("severity ")] or None
    table = (out / "severity" / "severity.md").read_text()
    assert table.count("FAIL: seat_pan_whole_record") == 3 and "seat_pan_whole_record" in table, lines
    rc = main(["validate", "--out", str(out), "--no-sensitivity", "--executor", "serial"])
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    # exit 1: the documented misses of the shipped model (paper targets; the pan unloaded in the
    # rebound at 16-35 km/h, issue 20); every cervical level is inside its bounds
    assert rc == 1 and "targets of himmetoglu2009_physio fail" in err[0] and "severity limits fail" in err[0]
    assert "cervical stiffness" not in err[0]
    assert "components: 0 of 8 cervical levels beyond their stiffness bounds" in cap.out
    assert "ensemble: 20 calibrated parameter sets" in cap.out
    report = (out / "report.md").read_text()
    assert "## Severity sweep" in report and "components/stemper2004.png" in report
    assert "## Calibration ensemble: criteria ranges" in report and "| NIC | m^2/s^2 |" in report
    for f in ("components/components.md", "components/segments.png", "components/stemper2004.png",
              "severity/severity.csv", "validation.json", "ensemble/ensemble_ranges.md", "ensemble/ensemble_ranges.json"):
        assert (out / f).is_file(), f
