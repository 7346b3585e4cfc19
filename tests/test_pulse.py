"""Sled pulses: the JARI shape meets the three stated numbers; CSV input and errors."""

from __future__ import annotations

import numpy as np
import pytest

from bmh.env.pulse import (
    check_pulse_plausible,
    power_triangle,
    pulse_metrics,
    pulse_problems,
    read_pulse_csv,
)
from bmh.errors import InputError
from bmh.units import G0


def test_jari_pulse_meets_dv_peak_mean():
    dv = 9.3 / 3.6
    t, a = power_triangle(dv, 3.8 * G0, 1.8 * G0, 0.4, dt_s=1e-5)
    m = pulse_metrics(t, a)
    assert m["delta_v"] * 3.6 == pytest.approx(9.3, abs=0.01)
    assert m["peak"] / G0 == pytest.approx(3.8, abs=0.005)
    # mean := dV / duration; duration by the 0.1 % threshold loses only the very toes
    assert m["mean"] / G0 == pytest.approx(1.8, abs=0.01)
    # the analytic duration is dV / mean = 2.5833 / 17.652 = 0.14635 s
    assert m["duration"] == pytest.approx(2.58333 / (1.8 * G0), rel=0.005)


def test_metrics_of_a_hand_made_triangle():
    # triangle 0 -> 10 m/s^2 at 50 ms -> 0 at 100 ms: dV = 0.5 m/s, mean 5 m/s^2
    t = np.array([0.0, 0.05, 0.1, 0.2])
    a = np.array([0.0, 10.0, 0.0, 0.0])
    m = pulse_metrics(t, a)
    assert m["delta_v"] == pytest.approx(0.5)
    assert m["peak"] == 10.0
    assert m["duration"] == pytest.approx(0.1 - 2 * 0.05e-3, rel=1e-9)  # 0.1 % toes cut
    assert m["mean"] == pytest.approx(0.5 / m["duration"])


def test_power_triangle_rejects_mean_above_peak():
    with pytest.raises(InputError, match=r"pulse\.mean"):
        power_triangle(2.0, 10.0, 12.0, 0.4)


def test_read_csv_in_g(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("time_s,accel_x_g\n0,0\n0.05,2\n0.1,0\n")
    _t, a = read_pulse_csv(p)
    assert a[1] == pytest.approx(2 * G0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,accel_x_g\n0,0\n", "no 'time_s' column"),
        ("time_s,acc\n0,0\n0.1,1\n", "no acceleration column"),
        ("time_s,accel_x_g\n0,0\n0.1,abc\n", "line 3: .*expected two numbers"),
        ("time_s,accel_x_g\n0,0\n0.1,1\n0.1,2\n", r"lines 3 and 4: time_s=0\.1 twice, expected each time once"),
        ("time_s,accel_x_m_s2\n0,0\n0.1,nan\n", "non-finite value at sample 1"),
        ("time_s,accel_x_g\n0,0\n", "1 samples, expected at least 2"),
        ("time_s,accel_x_m_s2\n0,0\n0.1,50000\n", "peak .* g, expected < 1000 g"),
    ],
)
def test_bad_csv(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        read_pulse_csv(p)


# ------------------------------------------------------------------ plausibility


def triangle(peak_m_s2: float, length_s: float, end_s: float | None = None):
    """Hand-made triangle: dV = peak * length / 2, mean = dV / length."""
    t = [0.0, length_s / 2, length_s]
    a = [0.0, peak_m_s2, 0.0]
    if end_s is not None:
        t.append(end_s)
        a.append(0.0)
    return np.array(t), np.array(a)


def test_plausible_triangle_has_no_problem():
    # 10 g over 90 ms (about the IIWPG pulse): dV = 0.5 * 98.07 * 0.09 = 4.413 m/s = 15.9 km/h
    t, a = triangle(10 * G0, 0.09, 0.3)
    report, problems = pulse_problems(t, a, run_duration_s=0.3)
    assert problems == []
    assert report["window"]["delta_v"] == pytest.approx(0.5 * 10 * G0 * 0.09)


def test_time_in_ms_is_named():
    t, a = triangle(10 * G0, 0.09, 0.3)
    with pytest.raises(InputError, match=r"dV 1\.589e\+04 km/h.*time looks like ms.*--force"):
        check_pulse_plausible(t * 1e3, a, run_duration_s=None)


def test_values_in_g_under_m_s2_are_named():
    t, a = triangle(10 * G0, 0.09, 0.3)
    _, problems = pulse_problems(t, a / G0, column="accel_x_m_s2", run_duration_s=0.3)
    # dV 15.89 km/h / 9.80665 = 1.62 km/h
    assert len(problems) == 1 and "values look like g" in problems[0] and "dV 1.62 km/h" in problems[0]


def test_m_s2_under_accel_x_g_is_named():
    t, a = triangle(10 * G0, 0.09, 0.3)
    _, problems = pulse_problems(t, a * G0, column="accel_x_g", run_duration_s=0.3)
    assert "values look like m/s^2" in problems[0]


def test_opposite_sign_is_a_decelerating_sled():
    t, a = triangle(10 * G0, 0.09, 0.3)
    with pytest.raises(InputError, match=r"the sled decelerates \(dV -15\.89 km/h.*--pulse-sign -1"):
        check_pulse_plausible(t, -a, run_duration_s=0.3)


def test_pulse_longer_than_the_run_reports_the_window():
    # 10 g over 90 ms, then 0.1 g until 10 s: 0.981 m/s^2 * 9.91 s = 9.72 m/s more
    t = np.array([0.0, 0.045, 0.09, 0.0900001, 10.0])
    a = np.array([0.0, 10 * G0, 0.0, 0.1 * G0, 0.1 * G0])
    report, problems = pulse_problems(t, a, run_duration_s=0.3)
    dv_run = 0.5 * 10 * G0 * 0.09 + 0.1 * G0 * (0.3 - 0.09)
    assert report["window"]["delta_v"] == pytest.approx(dv_run, rel=1e-5)
    assert report["record"]["delta_v"] == pytest.approx(0.5 * 10 * G0 * 0.09 + 0.1 * G0 * 9.91, rel=1e-5)
    assert problems[0].startswith("the pulse goes on after the simulated 300 ms")
    assert f"dV {dv_run * 3.6:.4g} km/h inside the run" in problems[0]


@pytest.mark.parametrize("peak_g, length_s, what", [
    (1.0, 0.03, "dV"),          # dV 0.53 km/h
    (60.0, 0.03, "peak"),       # peak 60 g
    (4.0, 0.8, "duration"),     # 800 ms
])
def test_limits(peak_g, length_s, what):
    t, a = triangle(peak_g * G0, length_s, 1.0)
    _, problems = pulse_problems(t, a, run_duration_s=1.0)
    assert any(p.startswith(what) and "outside the plausible" in p for p in problems), problems
    # forced: no error, the problems are returned
    _, forced = check_pulse_plausible(t, a, run_duration_s=1.0, force=True)
    assert forced == problems


def test_both_acceleration_columns_refused(tmp_path):
    p = tmp_path / "both.csv"
    p.write_text("time_s,accel_x_m_s2,accel_x_g\n0,0,0\n0.05,9.8,1\n0.1,0,0\n", encoding="utf-8")
    with pytest.raises(InputError, match="both accel_x_m_s2 and accel_x_g columns"):
        read_pulse_csv(p)


def test_bom_and_locale_independent(tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbf" + "# Prüfstand µ\ntime_s,accel_x_g\n0,0\n0.05,4\n0.1,0\n".encode())  # noqa: RUF001
    _t, a = read_pulse_csv(p)
    assert a[1] == pytest.approx(4 * G0)
    bad = tmp_path / "latin1.csv"
    bad.write_bytes("# Prüfstand\ntime_s,accel_x_g\n0,0\n".encode("latin-1"))
    with pytest.raises(InputError, match=r"latin1.csv'.*not UTF-8"):
        read_pulse_csv(bad)


def test_a_pulse_file_rewritten_in_place_is_read_anew(tmp_path):
    """Pulse files are parsed once per content: the same path rewritten at once with other
    values of the same size (same mtime tick) gives the new values, and the arrays handed
    out are the caller's own."""
    from bmh.env.pulse import read_pulse_csv

    p = tmp_path / "p.csv"
    rows = "\n".join(f"{i * 1e-3:.3f},{v:.1f}" for i, v in enumerate([0.0, 5.0, 9.0, 5.0, 0.0]))
    p.write_text("time_s,accel_x_m_s2\n" + rows + "\n")
    _, a1 = read_pulse_csv(p)
    p.write_text("time_s,accel_x_m_s2\n" + rows.replace("9.0", "7.0") + "\n")
    _, a2 = read_pulse_csv(p)
    assert a1[2] == 9.0 and a2[2] == 7.0
    a2[0] = 123.0  # writable, and not the cached copy
    assert read_pulse_csv(p)[1][0] == 0.0
