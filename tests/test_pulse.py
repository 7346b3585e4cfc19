"""Sled pulses: the JARI shape meets the three stated numbers; CSV input and errors."""

from __future__ import annotations

import numpy as np
import pytest

from bmh.env.pulse import power_triangle, pulse_metrics, read_pulse_csv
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
    with pytest.raises(InputError, match="pulse.mean"):
        power_triangle(2.0, 10.0, 12.0, 0.4)


def test_read_csv_in_g(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("time_s,accel_x_g\n0,0\n0.05,2\n0.1,0\n")
    t, a = read_pulse_csv(p)
    assert a[1] == pytest.approx(2 * G0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,accel_x_g\n0,0\n", "no 'time_s' column"),
        ("time_s,acc\n0,0\n0.1,1\n", "no acceleration column"),
        ("time_s,accel_x_g\n0,0\n0.1,abc\n", "line 3: .*expected two numbers"),
        ("time_s,accel_x_g\n0,0\n0.1,1\n0.05,2\n", "time does not increase at sample 2"),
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
