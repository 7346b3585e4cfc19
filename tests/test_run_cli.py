"""`bmh run` / `bmh model show` end to end, through the CLI entry point."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from bmh.cli.main import main
from bmh.fsutil import MANIFEST, output_directory
from bmh.responses import CHANNELS

REQUIRED_COLUMNS = [
    "time_s", "sled_accel_x_m_s2", "t1_x_m", "t1_z_m", "t1_rot_deg", "t1_accel_x_m_s2",
    "t1_accel_z_m_s2", "head_rot_deg", "head_rel_t1_rot_deg", "oc_rel_t1_x_m", "oc_rel_t1_z_m",
    "head_accel_x_m_s2", "head_accel_z_m_s2", "ic_x_m", "ic_z_m", "spine_elongation_m",
    "ts1_rot_deg", "ts2_rot_deg", "ts3_rot_deg", "ts4_rot_deg", "ts5_rot_deg",
    "upper_neck_fx_n", "upper_neck_fz_n", "upper_neck_my_nm", "lower_neck_fx_n",
    "lower_neck_fz_n", "lower_neck_my_nm", "seatback_force_n", "seatpan_force_n",
]


@pytest.fixture(scope="module")
def jari_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "jari"
    assert main(["run", "jari", "--out", str(out)]) == 0
    return out


def test_run_writes_everything(jari_run):
    out = jari_run
    for f in ["responses.csv", "responses.nc", "summary.json", "parameters.csv", "animation.gif", "motion.png",
              "plots/fig11_t1.png", "plots/fig12_head.png", "plots/fig13_ic_spine.png", "plots/fig15_torso.png"]:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    header = (out / "responses.csv").read_text().splitlines()[0].split(",")
    assert set(REQUIRED_COLUMNS) <= set(header)
    data = np.loadtxt(out / "responses.csv", delimiter=",", skiprows=1)
    t = data[:, 0]
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.3)
    assert np.diff(t).max() <= 1e-3 + 1e-12  # 1 kHz or finer
    assert np.all(np.isfinite(data))
    ds = xr.open_dataset(out / "responses.nc", engine="h5netcdf")
    for c in CHANNELS:
        assert "units" in ds[c].attrs
    np.testing.assert_allclose(ds["t1_x_m"].values, data[:, header.index("t1_x_m")], rtol=1e-6, atol=1e-9)
    ds.close()


def test_summary_contents(jari_run):
    s = json.loads((jari_run / "summary.json").read_text())
    assert s["model"]["total_mass_kg"] == pytest.approx(74.175, abs=1e-9)
    assert s["pulse"]["delta_v_kmh"] == pytest.approx(9.3, abs=0.1)
    assert s["pulse"]["peak_accel_g"] == pytest.approx(3.8, abs=0.05)
    assert set(s["torso_max_rotation_deg"]) == {"TS1", "TS2", "TS3", "TS4", "TS5"}
    for c in CHANNELS:
        assert set(s["peaks"][c]) >= {"max", "t_max_s", "min", "t_min_s"}
    assert 0 < s["events"]["max_head_retraction_s"] < 0.3
    assert "pelvis_seatback_separation_s" in s["events"]
    # ramping: the largest rise of T1sp / IC until the pelvis leaves the seat back,
    # recomputed from the written time histories
    data = np.genfromtxt(jari_run / "responses.csv", delimiter=",", names=True)
    t_sep = s["events"]["pelvis_seatback_separation_s"]
    win = data["time_s"] <= (t_sep if t_sep is not None else 1.0)
    for p, ch in (("t1", "t1_z_m"), ("ic", "ic_z_m")):
        assert s["ramping"][f"{p}_rise_m"] == pytest.approx(max(0.0, -data[ch][win].min()), abs=1e-8)  # CSV digits
    assert s["ramping"]["window_end_s"] == pytest.approx(data["time_s"][win][-1])


@pytest.fixture(scope="module", params=[("bmh50m_first_estimate", "jari_first_estimate"), ("bmh50m", "jari")],
                ids=["first_estimate", "calibrated"])
def case_responses(request):
    from bmh.run import simulate

    return simulate(*request.param, criteria=False).responses


def test_rear_impact_kinematics_are_plausible(case_responses):
    """The first-estimate parameters must already behave like a rear impact (not the
    paper's numbers -- that is the calibration's job), and so must the calibrated model."""
    ds = case_responses
    t = ds.time_s.values
    early = t <= 0.15
    # the torso is pressed into the seat back: large seat-back force during the pulse
    assert ds.seatback_force_n.values[early].max() > 1000
    # T1 is pushed rearward relative to the sled, then comes forward again (by 300 ms only
    # ~3 mm in the shipped model: its pelvis leaves the seat back late, at 214 ms -- a
    # documented miss, docs/calibration.md)
    t1x = ds.t1_x_m.values
    assert t1x.min() < -0.02 and t1x[-1] > t1x.min() + 0.002
    # T1 rotates rearward (positive)
    assert ds.t1_rot_deg.values.max() > 5
    # and, calibrated, ramps up: z (down +) goes more than 5 mm above its start while the
    # torso is in the seat back (before 175 ms, when the paper's pelvis leaves it), not only
    # in the rebound. The first estimates do not: with the pelvis resting on the seat back
    # (buttock surface S6) their T1 rises 0 mm -- the rise is a fitted target
    # (himmetoglu2009_physio), reached by the calibrated back and buttock laws
    if ds.attrs["model_name"] == "bmh50m":
        assert ds.t1_z_m.values[t <= 0.175].min() < -0.005
    # the head lags: it first flexes relative to T1 while the OC moves back (S-shape) ...
    hrel = ds.head_rel_t1_rot_deg.values
    i_flex = int(np.argmin(hrel[early]))
    assert hrel[i_flex] < -0.5
    assert ds.oc_rel_t1_x_m.values.min() < -0.003
    # ... then extends relative to T1
    assert hrel.max() > 10 and t[int(np.argmax(hrel))] > t[i_flex]
    # the spine straightens: the IC-T1 distance grows while the torso is loaded
    assert ds.spine_elongation_m.values.max() > 0.002


def test_run_with_pulse_csv_and_set(tmp_path, capsys):
    p = tmp_path / "p.csv"
    t = np.linspace(0, 0.1, 101)
    a = 2.0 * np.sin(np.pi * t / 0.1)
    p.write_text("time_s,accel_x_g\n" + "\n".join(f"{x},{y}" for x, y in zip(t, a)) + "\n")
    out = tmp_path / "r"
    rc = main(["run", "--pulse", str(p), "--out", str(out), "--set", "joints.t3.stiffness=600",
               "--duration", "100ms", "--no-plots", "--no-animation"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    # half-sine 2 g over 100 ms: dV = 2 * 9.80665 * 0.1 * 2/pi = 1.2486 m/s = 4.495 km/h
    assert s["pulse"]["delta_v_kmh"] == pytest.approx(2 * 9.80665 * 0.1 * 2 / np.pi * 3.6, rel=1e-3)
    assert s["run"]["overrides"] == {"joints.t3.stiffness": 600}
    # no CASE: the seat used is said, in the console and in the summary (issue 23)
    said = capsys.readouterr()
    lines = said.out.splitlines()
    assert lines[1].startswith("  seat: no CASE or --env given: the seat is the built-in JARI rigid seat"), lines
    assert "with the pulse p.csv" in lines[1]
    assert s["environment"]["name"] == "jari_rigid_seat"
    assert s["environment"]["note"] == lines[1].removeprefix("  seat: ")


def test_errors_are_one_line_and_leave_results_untouched(tmp_path, capsys):
    out = tmp_path / "keep"
    with output_directory(out) as tmp:  # an earlier result of bmh: replaceable, so the input errors show
        (tmp / "marker.txt").write_text("old result")
    cases = [
        ["run", "jari", "--out", str(out), "--set", "joints.t3.stiffness=-5"],
        ["run", "jari", "--out", str(out), "--set", "nonsense.key=1"],
        ["run", "--pulse", str(tmp_path / "missing.csv"), "--out", str(out)],
        ["run", "jari", "--out", str(out), "--dt", "0.1"],
        ["run", "--out", str(out)],
    ]
    for argv in cases:
        rc = main(argv)
        err = capsys.readouterr().err.strip()
        assert rc != 0, argv
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert (out / "marker.txt").read_text() == "old result"
        assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "marker.txt"]
    # no temporary directories are left next to it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"]


def test_blow_up_run_writes_nothing(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["run", "jari", "--out", str(out), "--dt", "2ms", "--integrator", "rk4", "--no-plots", "--no-animation"])
    assert rc == 1
    assert "rk4 needs dt <= 0.0025 ms for the shipped models (at 2 ms" in capsys.readouterr().err
    assert not out.exists()
    # forced: it blows up, says so with the step it needs, and writes nothing
    rc = main(["run", "jari", "--out", str(out), "--dt", "2ms", "--integrator", "rk4", "--no-plots", "--no-animation",
               "--force"])
    assert rc == 1
    err = capsys.readouterr().err
    # the case's own limit from its joint damping (bmh50m: 2.785 / 6.61e5 1/s = 0.00421 ms)
    assert "numerical failure" in err and "rk4 is stable for this case only at dt < 0.00421 ms" in err
    assert not out.exists()


def test_model_show(capsys):
    assert main(["model", "show"]) == 0
    text = capsys.readouterr().out
    assert "joints.t3.stiffness" in text and "SEED: Table 5" in text
    assert "bodies.head.mass" in text and "kg" in text
    assert main(["model", "show", "--source-class", "seed"]) == 0
    text = capsys.readouterr().out
    assert "estimate:" not in text
