"""Protocol pulses as data: sourced dV, files consistent with their TOML, corridor check."""

from __future__ import annotations

import numpy as np
import pytest

from bmh.cli.main import main
from bmh.env.pulse import pulse_metrics, read_pulse_csv
from bmh.errors import InputError
from bmh.protocols import pulses as P
from bmh.units import G0

NAMES = sorted(P.BUILTIN_PULSES)
# dV of each pulse as its source gives it (docs/protocols.md, References), km/h
DV_KMH = {"euroncap-mid": 16.0, "euroncap-high": 24.0, "iiwpg-16": 16.0, "fmvss202a": 17.3}


@pytest.mark.parametrize("name", NAMES)
def test_csv_is_what_the_toml_generates(name):
    text = P.load_pulse(name).csv_path.read_text()
    assert text == P.generate_csv(name)


@pytest.mark.parametrize("name", NAMES)
def test_builtin_pulse_has_its_dv_and_is_an_ordinary_pulse_file(name):
    b = P.load_pulse(name)
    t, a = read_pulse_csv(b.csv_path)  # usable as `bmh run --pulse`
    m = pulse_metrics(t, a)
    assert m["delta_v"] * 3.6 == pytest.approx(DV_KMH[name], abs=0.02)
    # sourced dV carries an SRC tag; the FMVSS 202a value is a recollection
    src = b.meta["shape"]["delta_v"]["source"]
    assert src.startswith("SRC") == (name != "fmvss202a")
    assert b.meta["meta"]["provenance"] == "estimate"
    for key in ("time_margin", "accel_margin", "t0_level"):
        assert b.meta["corridor"][key]["source"].startswith("estimate")


def test_triangle_peak_matches_its_duration():
    # a triangle of dV over T peaks at 2 dV / T (the derivation in the TOML)
    b = P.load_pulse("euroncap-mid")
    assert b.accel_m_s2.max() / G0 == pytest.approx(2 * (16 / 3.6) / 0.091 / G0, abs=0.02)


def test_corridor_bounds_the_nominal_and_mid_has_no_down_slope_corridor():
    for name in NAMES:
        b = P.load_pulse(name)
        lo, hi = b.lower_m_s2, b.upper_m_s2
        ok = ~np.isnan(lo)
        assert np.all(b.accel_m_s2[ok] >= lo[ok])
        ok = ~np.isnan(hi)
        assert np.all(b.accel_m_s2[ok] <= hi[ok])
    mid = P.load_pulse("euroncap-mid")
    t_peak = mid.time_s[np.argmax(mid.accel_m_s2)]
    after = mid.time_s > t_peak + 0.0035
    assert np.all(np.isnan(mid.upper_m_s2[after])) and np.all(np.isnan(mid.lower_m_s2[after]))
    high = P.load_pulse("euroncap-high")
    t_peak = high.time_s[np.argmax(high.accel_m_s2)]
    assert not np.all(np.isnan(high.upper_m_s2[high.time_s > t_peak + 0.01]))


@pytest.mark.parametrize("name", NAMES)
def test_builtins_pass_their_own_check_also_shifted_in_time(name):
    b = P.load_pulse(name)
    assert P.check_pulse(b.time_s, b.accel_m_s2, name).ok
    # a lab record with 20 ms of pre-trigger zero: alignment at the 1 g crossing
    t = np.concatenate([[0.0], b.time_s + 0.02])
    a = np.concatenate([[0.0], b.accel_m_s2])
    chk = P.check_pulse(t, a, name)
    assert chk.ok, chk.failures
    assert chk.details["shift_s"] == pytest.approx(-0.02, abs=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_80_percent_dv_is_rejected_naming_the_criterion(name):
    b = P.load_pulse(name)
    chk = P.check_pulse(b.time_s, 0.8 * b.accel_m_s2, name)
    assert not chk.ok
    assert any(f.startswith("delta_v:") for f in chk.failures)
    assert any(f.startswith("corridor:") for f in chk.failures)


def test_a_pulse_with_the_right_dv_but_the_wrong_shape_fails_the_corridor():
    # rectangle with dV 16 km/h over 91 ms: right dV, far outside the triangle's corridor
    t = np.array([0.0, 1e-4, 0.091, 0.0911, 0.2])
    amp = (16 / 3.6) / 0.091
    a = np.array([0.0, amp, amp, 0.0, 0.0])
    chk = P.check_pulse(t, a, "euroncap-mid")
    assert not any(f.startswith("delta_v") for f in chk.failures)
    assert any(f.startswith("corridor: above") for f in chk.failures)


def test_unknown_pulse_name():
    with pytest.raises(InputError, match="euroncap-mid"):
        P.load_pulse("euroncap-low")


def test_cli_pulse_check(tmp_path, capsys):
    b = P.load_pulse("euroncap-mid")
    assert main(["pulse", "check", str(b.csv_path), "--against", "euroncap-mid"]) == 0
    out = capsys.readouterr().out
    assert "PASS" in out and "dV 16.00 km/h" in out and "inside" in out
    bad = tmp_path / "sled.csv"
    np.savetxt(bad, np.column_stack([b.time_s, 0.8 * b.accel_m_s2 / G0]), delimiter=",",
               header="time_s,accel_x_g", comments="")
    assert main(["pulse", "check", str(bad), "--against", "euroncap-mid"]) == 1
    cap = capsys.readouterr()
    assert "FAIL" in cap.out and "12.80 km/h" in cap.out
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and "delta_v" in err[0] and "corridor" in err[0]
