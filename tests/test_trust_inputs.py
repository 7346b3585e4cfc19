"""Issue 22 (Trust II): the input faults found by a fuzz of main, one regression test each.

Each test fails on the code before the fix (the fault as the issue describes it) and
passes after; the expected values come from the issue's statement of the right behaviour
(a refusal naming the item, the same result for a shifted pulse, exit 0 for a closed
stdout), not from the code's own output.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from bmh.cli.main import main
from bmh.errors import BmhError, InputError
from bmh.fsutil import LOCK_NAME
from bmh.model import load_case
from bmh.responses import max_head_retraction, pelvis_separation_time
from bmh.run import check_case_plausible, run_case, simulate


def _jari_pulse() -> tuple[np.ndarray, np.ndarray]:
    _, env = load_case("bmh50m", "jari")
    return np.asarray(env.pulse.time_s), np.asarray(env.pulse.accel_m_s2)


# ----------------------------------------------------------------- 1 and 6: huge parametric pulse
@pytest.mark.parametrize("dv_kmh", [1e4, 1e5, 1e9])
def test_huge_delta_v_is_refused_before_the_pulse_is_built(dv_kmh):
    # before: 1e4 built 1.6e7 samples (2.1 GB) and then blamed "the time_s column", 1e5 ran
    # for minutes, 1e9 failed with NumPy's "Unable to allocate 11.4 TiB"
    tracemalloc.start()
    try:
        with pytest.raises(BmhError) as exc:
            load_case("bmh50m", "jari", overrides={"pulse.delta_v": dv_kmh})
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    msg = str(exc.value)
    assert msg.startswith("pulse.delta_v: dV ") and "km/h" in msg and "ending by 10 s" in msg, msg
    assert "time_s" not in msg and "column" not in msg and "allocate" not in msg, msg
    assert peak < 50e6, f"{peak / 1e6:.0f} MB allocated before the refusal"


def test_parametric_pulse_outside_the_limits_names_no_csv_column():
    # 200 km/h at 1.8 g lasts 3.1 s: small enough to build, refused by the plausibility check
    mspec, espec = load_case("bmh50m", "jari", overrides={"pulse.delta_v": 200.0})
    with pytest.raises(InputError) as exc:
        check_case_plausible(mspec, espec)
    msg = str(exc.value)
    assert "pulse power_triangle" in msg and "--force" in msg, msg
    assert "time_s" not in msg and "column" not in msg, msg


# ----------------------------------------------------------------- 2: a late pulse
def test_shifted_pulse_gives_the_same_motion():
    # the occupant is at rest until the pulse starts, so a pulse that starts 50 ms later must
    # give the same motion 50 ms later; before, the damping schedule counted from t = 0
    # (the issue: TS1 17.3 instead of 19.7 deg for a 0.5 s shift)
    t, a = _jari_pulse()
    shift = 0.05
    ref = simulate("bmh50m", "jari", pulse=(t, a), duration_s=0.3, criteria=False)
    late = simulate("bmh50m", "jari", pulse=(t + shift, a), duration_s=0.3 + shift, criteria=False)
    assert late.raw.cm.pulse_onset_s == pytest.approx(shift, abs=1e-12)
    assert ref.raw.cm.pulse_onset_s == 0.0
    for seg, v in ref.summary["torso_max_rotation_deg"].items():
        assert late.summary["torso_max_rotation_deg"][seg] == pytest.approx(v, abs=1e-9), seg
    for ev in ("max_head_retraction_s", "pelvis_seatback_separation_s"):
        assert late.summary["events"][ev] == pytest.approx(ref.summary["events"][ev] + shift, abs=1.5e-4), ev
    k = int(round(shift / 1e-4))  # output interval 0.1 ms: the late run's sample k is the reference's 0
    d = np.abs(late.responses["head_rel_t1_rot_deg"].values[k:k + 3001] - ref.responses["head_rel_t1_rot_deg"].values)
    assert d.max() < 1e-9, f"head-T1 angle differs by {d.max():.3g} deg"


def test_builtin_pulses_start_at_zero():
    # the built-in pulses rise from a = 0 at t = 0: their onset is 0, so their results stay
    from bmh.env.pulse import power_triangle, pulse_onset

    t, a = _jari_pulse()
    assert pulse_onset(t, a) == 0.0
    t2, a2 = power_triangle(16 / 3.6, 10 * 9.80665, 5 * 9.80665, 0.5, start_s=0.0123)
    assert pulse_onset(t2, a2) == pytest.approx(0.0123, abs=1e-5)  # the last sample at rest
    assert pulse_onset(t2, 3.0 * a2) == pulse_onset(t2, a2)  # scaling does not move it
    assert pulse_onset(t2, 0.0 * a2) == 0.0


# ----------------------------------------------------------------- 3: zero and scaled pulses
def test_zero_pulse_is_refused_unless_forced_and_then_recorded():
    with pytest.raises(InputError, match=r"scaled by 0: the pulse is zero at every sample.*--force"):
        simulate("bmh50m", "jari", pulse_scale=0.0, duration_s=0.05, criteria=False)
    forced = simulate("bmh50m", "jari", pulse_scale=0.0, duration_s=0.05, criteria=False, force=True)
    assert forced.summary["run"]["force"] is True
    assert any("zero at every sample" in w for w in forced.summary["warnings"])
    # a run without a pulse on purpose says so
    still = simulate("bmh50m", "jari", at_rest=True, duration_s=0.05, criteria=False)
    assert still.summary["warnings"] == [] and still.summary["run"]["at_rest"] is True
    assert still.summary["events"]["max_head_retraction_s"] is None  # nothing moves: no retraction
    with pytest.raises(InputError, match="at_rest"):
        simulate("bmh50m", "jari", at_rest=True, pulse_scale=2.0, duration_s=0.05)


def test_scaled_pulse_meets_the_limits():
    mspec, espec = load_case("bmh50m", "jari")
    with pytest.raises(InputError, match=r"scaled by 10: dV 93 km/h is outside the plausible 2-60 km/h"):
        check_case_plausible(mspec, espec, pulse_scale=10.0)


# ----------------------------------------------------------------- 4: head-restraint geometry
@pytest.mark.parametrize("overrides, expected", [
    ({"head_restraint.backset.unit": "m"}, r"head_restraint\.backset: 50\.0 m = 50000 mm, expected 0 to 350 mm.*"
                                            r"is the unit mm\?"),
    ({"head_restraint.height": -2000.0}, r"head_restraint\.height: -2000\.0 mm, expected -250 to 250 mm.*"
                                         r"measured from the top of the head, not from the floor"),
    ({"head_restraint.backset": 500.0}, r"head_restraint\.backset: 500\.0 mm, expected 0 to 350 mm"),
    ({"head_restraint.height": 400.0}, r"head_restraint\.height: 400\.0 mm.*is the sign wrong|"
                                       r"head_restraint\.height: 400\.0 mm, expected -250 to 250 mm"),
])
def test_absurd_head_restraint_geometry_is_refused(overrides, expected):
    mspec, espec = load_case("bmh50m", "generic_seat", overrides=overrides)
    with pytest.raises(InputError, match=expected):
        check_case_plausible(mspec, espec)
    assert check_case_plausible(mspec, espec, force=True)  # forced: recorded as a warning


def test_plausible_head_restraint_geometry_passes():
    for ov in ({}, {"head_restraint.backset": 20.0}, {"head_restraint.backset": 150.0},
               {"head_restraint.height": -100.0}):
        mspec, espec = load_case("bmh50m", "generic_seat", overrides=ov)
        assert check_case_plausible(mspec, espec) == [], ov


# ----------------------------------------------------------------- 5: time options
@pytest.mark.parametrize("option", ["--dt", "--duration", "--output-interval"])
@pytest.mark.parametrize("value", ["0ms", "-1ms", "1e999ms", "0s", "nanms", "infs"])
def test_bad_time_option_is_one_clear_line(option, value, tmp_path, capsys):
    code = main(["run", "jari", option, value, "--out", str(tmp_path / "o"), "--no-plots", "--no-animation"])
    err = capsys.readouterr().err.strip()
    assert code == 1 and err.startswith(f"bmh: error: {option} "), err
    assert "internal error" not in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kwargs, match", [
    ({"dt_s": 0.0}, r"--dt 0\.0 s: expected a finite time > 0"),
    ({"duration_s": float("nan")}, r"--duration nan s"),
    ({"output_interval_s": float("inf")}, r"--output-interval inf s"),
    ({"dt_s": -1e-4}, r"--dt -0\.0001 s"),
    ({"dt_s": 1e-4, "output_interval_s": 1.5e-4}, r"--output-interval: 0\.15 ms, expected a whole multiple of dt"),
    ({"duration_s": 5e-4}, r"--duration: 0\.5 ms, expected at least 10 steps of dt"),
])
def test_bad_time_arguments_of_simulate(kwargs, match):
    with pytest.raises(InputError, match=match):
        simulate("bmh50m", "jari", **kwargs)


def test_run_case_checks_the_time_options_before_dividing(tmp_path):
    with pytest.raises(InputError, match=r"--output-interval 0\.0 s"):
        run_case(tmp_path / "o", output_interval_s=0.0, plots=False, animation=False)


# ----------------------------------------------------------------- 7: closed stdout
def test_closed_stdout_is_not_an_error(tmp_path):
    out = tmp_path / "run"
    # the reader is gone before bmh prints (as `| head -1` once it has its line): every
    # write to stdout fails with EPIPE
    p = subprocess.Popen([sys.executable, "-m", "bmh.cli.main", "run", "jari", "--duration", "150ms",
                          "--out", str(out), "--no-plots", "--no-animation"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout is not None
    p.stdout.close()
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err.decode()
    assert err.decode().strip() == ""
    manifest = json.loads((out / ".bmh-run.json").read_text())
    assert manifest["status"] == "complete" and "summary.json" in manifest["files"]
    assert json.loads((out / "summary.json").read_text())["run"]["duration_s"] == 0.15


@pytest.mark.parametrize("args", [["model", "show"], ["protocol", "list"], ["--help"]])
def test_closed_stdout_is_not_an_error_for_any_command(args):
    """`bmh ... | head -1` for every command (not only `bmh run`): click turned the broken
    pipe into exit status 1 with no message; the reader has what it wanted, so 0 and quiet."""
    p = subprocess.Popen([sys.executable, "-m", "bmh.cli.main", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout is not None
    p.stdout.read(5)  # `head` takes the first bytes and goes
    p.stdout.close()
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err.decode()
    assert err.decode().strip() == ""


# ----------------------------------------------------------------- 8: one writer per folder
def test_run_refuses_a_folder_in_use_by_another_bmh_process(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    holder = {"pid": os.getppid(), "host": socket.gethostname(), "started": "now", "what": "bmh study"}
    (out / LOCK_NAME).write_text(json.dumps(holder))  # a live process (our parent) holds it
    with pytest.raises(InputError, match=r"is in use by bmh study \(pid \d+ .*another bmh process is writing it"):
        run_case(out, duration_s=0.15, plots=False, animation=False)
    assert sorted(os.listdir(out)) == [LOCK_NAME]  # untouched


def test_run_holds_the_lock_while_it_runs_and_releases_it(tmp_path, monkeypatch):
    import bmh.run as run_mod

    out = tmp_path / "run"
    seen = {}
    real = run_mod.simulate

    def spy(*a, **k):
        if "lock" not in seen:  # the first run (into `out`)
            seen["lock"] = json.loads((out / LOCK_NAME).read_text())
        return real(*a, **k)

    monkeypatch.setattr(run_mod, "simulate", spy)
    run_case(out, duration_s=0.15, plots=False, animation=False)
    assert seen["lock"]["pid"] == os.getpid() and seen["lock"]["what"] == "bmh run"
    assert not (out / LOCK_NAME).exists()
    assert LOCK_NAME not in json.loads((out / ".bmh-run.json").read_text())["files"]
    # a failed run releases it, and a folder made only for the lock goes again
    bad = tmp_path / "bad"
    with pytest.raises(BmhError):
        run_case(bad, overrides={"joints.no_such_joint.stiffness": 1.0}, duration_s=0.05, plots=False,
                 animation=False)
    assert not bad.exists()


# ----------------------------------------------------------------- 10: events at the first samples
def test_no_retraction_event_at_the_first_samples():
    t = np.arange(0, 0.1, 1e-4)
    forward = 1e-2 * t  # the OC only moves forward relative to T1 (a close head restraint)
    forward[2] = -1e-17  # round-off at the start
    r = max_head_retraction(t, forward, np.zeros_like(t))
    assert r["time_s"] is None and r["at_window_end"] is False
    small = -4e-3 * t  # 0.4 mm rearward: below the 1 mm that counts
    assert max_head_retraction(t, small, np.zeros_like(t))["time_s"] is None
    real = -0.15 * t  # 15 mm by 0.1 s
    assert max_head_retraction(t, real, np.zeros_like(t))["time_s"] == pytest.approx(t[-1])


def test_no_pelvis_separation_for_a_pelvis_that_only_touches():
    t = np.arange(0, 0.01, 1e-4)
    f = np.full(t.size, 1.2)
    f[2:] = 0.5  # a wobble around the 1 N threshold at the start
    assert pelvis_separation_time(t, f) is None
    f = np.concatenate([np.linspace(5, 800, 50), np.linspace(800, 0, 50)])
    assert pelvis_separation_time(t, f) == pytest.approx(t[99])


def test_generic_seat_close_head_restraint_has_no_retraction_at_0_2_ms():
    r = simulate("bmh50m", "generic_seat", overrides={"head_restraint.backset": 20.0}, duration_s=0.15,
                 criteria=False)
    ev = r.summary["events"]["max_head_retraction_s"]
    assert ev is None or ev > 0.01, ev
    assert r.summary["head_retraction"]["value_m"] > -1e-3  # the OC never went 1 mm rearward


def test_cli_reports_no_retraction_in_words(tmp_path, capsys):
    code = main(["run", "generic_seat", "--set", "head_restraint.backset=20", "--duration", "150ms",
                 "--out", str(tmp_path / "o"), "--no-plots", "--no-animation"])
    out = capsys.readouterr().out
    assert code == 0
    assert "max head retraction at (none" in out, out


def test_case_variants_keep_the_damping_times_from_the_pulse_onset(tmp_path):
    """The case pipeline's variants write damping times straight into the compiled arrays:
    they count from the pulse onset too, so a variant of a late pulse equals a fresh run
    with the same override (and the variant path was taken: no re-parse)."""
    from bmh.case import Case, CaseSpec

    t, a = _jari_pulse()
    shift = 0.05
    csv = tmp_path / "late.csv"
    np.savetxt(csv, np.column_stack([t + shift, a]), delimiter=",", header="time_s,accel_x_m_s2", comments="")
    ov = {"joints.t3.damping_t2": 120.0, "joints.t3.damping_a": 2.0}
    case = Case(CaseSpec("bmh50m", "jari", pulse=str(csv), duration_s=0.3 + shift, warm_start=False,
                         responses=("torso_max_rotation_deg.TS1", "events.max_head_retraction_s")))
    assert case._plan("joints.t3.damping_t2") is not None  # written into the arrays, not re-parsed
    got = case.simulate(ov)["responses"]
    ref = simulate("bmh50m", "jari", pulse=str(csv), duration_s=0.3 + shift, overrides=ov, criteria=False)
    assert got["torso_max_rotation_deg.TS1"] == ref.summary["torso_max_rotation_deg"]["TS1"]
    assert got["events.max_head_retraction_s"] == ref.summary["events"]["max_head_retraction_s"]
