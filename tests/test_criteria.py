"""Tests of bmh.criteria with hand-computed cases."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr

from bmh.criteria import (
    NkmIntercepts,
    channel_peak,
    criteria_summary,
    head_rebound_velocity,
    ndc,
    nic,
    nkm,
    t_hrc,
)
from bmh.errors import InputError
from bmh.responses import CHANNELS as RESPONSE_CHANNELS

DT_S = 1e-4  # 10 kHz, the model's default output rate


def time_base(t_end_s: float, dt_s: float = DT_S) -> np.ndarray:
    return np.arange(int(round(t_end_s / dt_s)) + 1) * dt_s


# ---------------------------------------------------------------------------------------
# NIC
# ---------------------------------------------------------------------------------------
def test_nic_constant_relative_acceleration():
    # a_T1 = 50 m/s^2, a_head = 0 from t = 0: a_rel = 50, v_rel = 50 t,
    # NIC(t) = 0.2 * 50 + (50 t)^2 = 10 + 2500 t^2, increasing -> max at the window end.
    t = time_base(0.2)
    a_t1 = np.full(t.size, 50.0)
    a_head = np.zeros(t.size)
    r = nic(t, a_head, a_t1, t_end_s=0.1)
    # t = 0.1 s: 10 + 2500 * 0.01 = 35 m^2/s^2
    assert r.value == pytest.approx(35.0, rel=1e-9)
    assert r.t_s == pytest.approx(0.1)
    assert r.details["v_rel_m_s"] == pytest.approx(5.0, rel=1e-9)
    assert r.unit == "m^2/s^2"
    assert r.cfc == {"head_accel_x_m_s2": 60, "t1_accel_x_m_s2": 60}
    # whole record (no head-restraint contact): t = 0.2 s: 10 + 2500 * 0.04 = 110
    r = nic(t, a_head, a_t1)
    assert r.value == pytest.approx(110.0, rel=1e-9)
    assert r.t_s == pytest.approx(0.2)
    assert r.details["t_end_s"] == pytest.approx(0.2)


def test_nic_sign_is_t1_minus_head():
    # head 50 m/s^2, T1 0: a_rel = -50, NIC(t) = -10 + 2500 t^2; max at 0.1 s: -10 + 25 = 15
    t = time_base(0.2)
    r = nic(t, np.full(t.size, 50.0), np.zeros(t.size), t_end_s=0.1)
    assert r.value == pytest.approx(15.0, rel=1e-9)


def test_nic_linear_ramp():
    # a_rel = k t with k = 1000 m/s^3: v_rel = k t^2 / 2, NIC = 0.2 k t + k^2 t^4 / 4
    # at t = 0.1 s: 0.2 * 1000 * 0.1 + 1e6 * 1e-4 / 4 = 20 + 25 = 45 m^2/s^2
    # (the trapezoidal integral of a straight line is exact; CFC 60 keeps a straight line)
    t = time_base(0.1)
    r = nic(t, np.zeros(t.size), 1000.0 * t)
    assert r.value == pytest.approx(45.0, rel=1e-7)
    assert r.t_s == pytest.approx(0.1)
    assert r.details["a_rel_m_s2"] == pytest.approx(100.0, rel=1e-7)


def test_nic_applies_cfc60():
    # a 1 kHz ripple of 100 m/s^2 on the head acceleration is removed by CFC 60 (-70 dB);
    # without filtering, 0.2 * 100 = 20 m^2/s^2 could be added to the constant case (35)
    t = time_base(0.2)
    ripple = 100.0 * np.sin(2 * np.pi * 1000.0 * t)
    a_t1 = np.full(t.size, 50.0)
    assert nic(t, ripple, a_t1, t_end_s=0.1).value == pytest.approx(35.0, abs=0.05)
    assert nic(t, ripple, a_t1, t_end_s=0.1, cfc=None).value > 45.0


def test_nic_bad_inputs():
    t = time_base(0.01)
    z = np.zeros(t.size)
    with pytest.raises(InputError, match="'t1_accel_x_m_s2': has 10 samples but the time "
                                         "base has 101"):
        nic(t, z, z[:10])
    with pytest.raises(InputError, match=r"t_end_s = 0\.5 s is outside the record"):
        nic(t, z, z, t_end_s=0.5)
    t_bad = t.copy()
    t_bad[50] += 0.5e-4
    with pytest.raises(InputError, match="uniform time base"):
        nic(t_bad, z, z)
    z_nan = z.copy()
    z_nan[3] = np.nan
    with pytest.raises(InputError, match="'head_accel_x_m_s2': sample 3 is nan"):
        nic(t, z_nan, z)
    with pytest.raises(InputError, match="too short"):
        nic(t[:2], z[:2], z[:2])
    # 500 Hz < 600 Hz, the minimum for CFC 60
    t_slow = np.arange(20) * 2e-3
    with pytest.raises(InputError, match=r"channel 'head_accel_x_m_s2'.*too low for CFC 60"):
        nic(t_slow, np.zeros(20), np.zeros(20))


# ---------------------------------------------------------------------------------------
# Nkm
# ---------------------------------------------------------------------------------------
def test_nkm_mode_selection_on_signed_loads():
    # four 10 ms segments, one per mode (bmh signs: My > 0 = flexion, Fx > 0 = anterior);
    # intercepts 845 N (both shear directions), 88.1 N m flexion, 47.5 N m extension
    # seg 1: Fx = +169 N, My = +44.05 N m -> fa: 169/845 + 44.05/88.1 = 0.2 + 0.5 = 0.7
    # seg 2: Fx = -84.5,  My = +17.62    -> fp: 0.1 + 0.2 = 0.3
    # seg 3: Fx = +422.5, My = -23.75    -> ea: 0.5 + 0.5 = 1.0
    # seg 4: Fx = -253.5, My = -9.5      -> ep: 0.3 + 0.2 = 0.5
    t = time_base(0.04 - DT_S)  # 400 samples
    seg = np.repeat(np.arange(4), 100)
    fx = np.array([169.0, -84.5, 422.5, -253.5])[seg]
    my = np.array([44.05, 17.62, -23.75, -9.5])[seg]
    r = nkm(t, fx, my, cfc_force=None, cfc_moment=None)
    assert r.value == pytest.approx(1.0, rel=1e-12)
    assert r.details["mode"] == "extension_anterior"
    assert 0.02 <= r.t_s < 0.03
    modes = r.details["modes"]
    assert modes["flexion_anterior"]["value"] == pytest.approx(0.7, rel=1e-12)
    assert modes["flexion_posterior"]["value"] == pytest.approx(0.3, rel=1e-12)
    assert modes["extension_anterior"]["value"] == pytest.approx(1.0, rel=1e-12)
    assert modes["extension_posterior"]["value"] == pytest.approx(0.5, rel=1e-12)
    assert r.details["intercepts"]["moment_extension_nm"] == 47.5
    assert "UNVERIFIED" in r.status
    # a mode that never occurs is reported as None
    r = nkm(t, np.abs(fx), np.abs(my), cfc_force=None, cfc_moment=None)
    assert r.details["modes"]["extension_posterior"] == {"value": None, "t_s": None}


def test_nkm_filtered_slow_loads():
    # Fx = 422.5 sin(2 pi 2 t) N, My = -23.75 sin(2 pi 2 t) N m; 2 Hz passes CFC 1000/600
    # t = 0.125 s: Fx = +422.5, My = -23.75 (extension-anterior): 0.5 + 0.5 = 1.0
    # t = 0.375 s: Fx = -422.5, My = +23.75 (flexion-posterior): 0.5 + 23.75/88.1 = 0.7696
    t = time_base(0.5)
    s = np.sin(2 * np.pi * 2.0 * t)
    r = nkm(t, 422.5 * s, -23.75 * s)
    assert r.value == pytest.approx(1.0, rel=1e-6)
    assert r.t_s == pytest.approx(0.125)
    assert r.details["modes"]["flexion_posterior"]["value"] == pytest.approx(
        0.5 + 23.75 / 88.1, rel=1e-6)
    assert r.details["modes"]["flexion_posterior"]["t_s"] == pytest.approx(0.375)
    assert r.cfc == {"upper_neck_fx_n": 1000, "upper_neck_my_nm": 600}


def test_nkm_custom_intercepts_and_bad_intercept():
    t = time_base(0.01)
    fx = np.full(t.size, 100.0)
    my = np.full(t.size, -10.0)
    # 100/200 + 10/20 = 1.0
    r = nkm(t, fx, my, intercepts=NkmIntercepts(200.0, 400.0, 40.0, 20.0), cfc_force=None,
            cfc_moment=None)
    assert r.value == pytest.approx(1.0)
    with pytest.raises(InputError, match=r"moment_extension_nm = 0\.0"):
        nkm(t, fx, my, intercepts=NkmIntercepts(845.0, 845.0, 88.1, 0.0))


# ---------------------------------------------------------------------------------------
# NDC, peaks, rebound, T-HRC, LNL
# ---------------------------------------------------------------------------------------
def test_ndc_reports_channel_peaks_without_limits():
    # x = 0.02 sin(2 pi 5 t): max 0.02 m at 0.05 s, min -0.02 m at 0.15 s
    # z = -0.01 sin(2 pi 5 t): max 0.01 m at 0.15 s; angle 0.3 sin(...): max 0.3 rad at 0.05
    t = time_base(0.2)
    s = np.sin(2 * np.pi * 5.0 * t)
    r = ndc(t, 0.02 * s, -0.01 * s, 0.3 * s)
    assert r.value is None
    ch = r.details["channels"]
    assert ch["oc_rel_t1_x_m"]["max"] == pytest.approx(0.02, rel=1e-6)
    assert ch["oc_rel_t1_x_m"]["t_max_s"] == pytest.approx(0.05)
    assert ch["oc_rel_t1_x_m"]["min"] == pytest.approx(-0.02, rel=1e-6)
    assert ch["oc_rel_t1_x_m"]["t_min_s"] == pytest.approx(0.15)
    assert ch["oc_rel_t1_z_m"]["max"] == pytest.approx(0.01, rel=1e-6)
    assert ch["oc_rel_t1_z_m"]["t_max_s"] == pytest.approx(0.15)
    assert ch["head_rel_t1_rot_rad"]["max"] == pytest.approx(0.3, rel=1e-6)
    assert ch["head_rel_t1_rot_rad"]["unit"] == "rad"
    assert "MISSING" in r.status


def test_channel_peak_keeps_sign_of_largest_magnitude():
    # 10 + 30 sin(2 pi 5 t): max 40 at 0.05 s, min -20 at 0.15 s -> value +40
    # -10 + 30 sin(2 pi 5 t): max 20 at 0.05 s, min -40 at 0.15 s -> value -40
    t = time_base(0.2)
    s = np.sin(2 * np.pi * 5.0 * t)
    r = channel_peak(t, 10 + 30 * s, name="upper_neck_fx_n", unit="N", cfc=1000)
    assert r.value == pytest.approx(40.0, rel=1e-6)
    assert r.t_s == pytest.approx(0.05)
    assert r.details["min"] == pytest.approx(-20.0, rel=1e-6)
    r = channel_peak(t, -10 + 30 * s, name="upper_neck_fx_n", unit="N", cfc=1000)
    assert r.value == pytest.approx(-40.0, rel=1e-6)
    assert r.t_s == pytest.approx(0.15)


def test_channel_peak_sample_rate_too_low_names_channel():
    t = np.arange(100) * 2e-4  # 5 kHz < 10 kHz for CFC 1000
    with pytest.raises(InputError, match=r"channel 'upper_neck_fx_n'.*too low for CFC 1000"):
        channel_peak(t, np.zeros(100), name="upper_neck_fx_n", unit="N", cfc=1000)


def test_head_rebound_velocity():
    # x = -0.1 sin(2 pi 2.5 t) m: rearmost (-0.1 m) at t = 0.1 s; v = -0.1 * 5 pi cos(5 pi t)
    # after 0.1 s the largest forward velocity is at t = 0.2 s: 0.1 * 5 pi = 1.570796 m/s
    t = time_base(0.4)
    x = -0.1 * np.sin(2 * np.pi * 2.5 * t)
    r = head_rebound_velocity(t, x)
    assert r.value == pytest.approx(0.5 * math.pi, rel=1e-5)
    assert r.t_s == pytest.approx(0.2)
    assert r.details["t_max_rearward_s"] == pytest.approx(0.1)
    assert r.details["max_rearward_excursion_m"] == pytest.approx(-0.1, rel=1e-9)
    assert r.unit == "m/s"


def test_head_rebound_velocity_none_without_rebound():
    t = time_base(0.1)
    r = head_rebound_velocity(t, -0.5 * t)
    assert r.value is None
    assert "no rebound" in r.details["reason"]


def test_t_hrc():
    r = t_hrc()
    assert r.value is None
    assert "no head restraint" in r.details["reason"]
    t = time_base(0.1)
    f = np.where((t >= 0.05 - 1e-12) & (t <= 0.08 + 1e-12), 200.0, 0.0)
    r = t_hrc(t, f)
    assert r.value == pytest.approx(0.05)
    assert r.details["t_end_s"] == pytest.approx(0.08)
    assert t_hrc(t, np.zeros(t.size)).value is None


# ---------------------------------------------------------------------------------------
# summary on a responses dataset
# ---------------------------------------------------------------------------------------
CHANNELS = list(RESPONSE_CHANNELS)  # the schema of docs/conventions.md


def make_responses(t_end_s: float = 0.2, dt_s: float = DT_S) -> xr.Dataset:
    """Responses dataset (docs/conventions.md schema) with hand-chosen channels."""
    t = time_base(t_end_s, dt_s)
    s = np.sin(2 * np.pi * 5.0 * t)
    ch = {name: 0.01 * (k + 1) * s for k, name in enumerate(CHANNELS)}
    ch["t1_accel_x_m_s2"] = np.full(t.size, 50.0)
    ch["head_accel_x_m_s2"] = np.zeros(t.size)
    ch["upper_neck_fx_n"] = 10 + 30 * s
    ch["upper_neck_my_nm"] = -23.75 * s
    ch["head_rel_t1_rot_deg"] = 10.0 * s
    data = {k: ("time_s", v, {"units": "?", "long_name": k}) for k, v in ch.items()}
    x_head = -0.1 * np.sin(2 * np.pi * 2.5 * t)
    data["node_x_m"] = (("time_s", "node"), np.column_stack([x_head, np.zeros(t.size)]),
                        {"units": "m"})
    data["node_z_m"] = (("time_s", "node"), np.zeros((t.size, 2)), {"units": "m"})
    return xr.Dataset(data, coords={"time_s": ("time_s", t, {"units": "s"}),
                                    "node": ("node", np.array(["head_cg", "t1sp"],
                                                              dtype=object))},
                      attrs={"model_name": "test", "environment_name": "test",
                             "dt_s": dt_s})


def test_criteria_summary_values_and_json():
    crit = criteria_summary(make_responses(t_end_s=0.4))
    required = {"NIC", "Nkm", "NDC", "upper_neck_fx", "upper_neck_fz", "upper_neck_my",
                "lower_neck_fx", "lower_neck_fz", "lower_neck_my", "t1_accel_x",
                "head_rebound_velocity"}
    assert required <= set(crit)
    for key in required | {"T_HRC", "LNL"}:
        assert {"value", "unit", "t_s", "cfc", "source", "status"} <= set(crit[key]), key
    text = json.dumps(crit, allow_nan=False)  # plain floats / None only
    assert json.loads(text) == crit
    # NIC: constant a_rel = 50 over the whole 0.4 s record: 10 + (50 * 0.4)^2 = 410
    assert crit["NIC"]["value"] == pytest.approx(410.0, rel=1e-9)
    assert crit["NIC"]["t_end_basis"].startswith("end of record")
    # T1 x-acceleration: constant 50 m/s^2
    assert crit["t1_accel_x"]["value"] == pytest.approx(50.0, rel=1e-9)
    assert crit["t1_accel_x"]["cfc"] == {"t1_accel_x_m_s2": 60}
    # upper neck Fx = 10 + 30 sin: +40 N at 0.05 s
    assert crit["upper_neck_fx"]["value"] == pytest.approx(40.0, rel=1e-6)
    assert crit["upper_neck_fx"]["unit"] == "N"
    assert crit["upper_neck_my"]["cfc"] == {"upper_neck_my_nm": 600}
    # Nkm at t = 0.05 s: Fx = 40 (anterior), My = -23.75 (extension):
    # 40/845 + 23.75/47.5 = 0.047337 + 0.5 = 0.547337
    assert crit["Nkm"]["value"] == pytest.approx(40 / 845 + 0.5, rel=1e-6)
    assert crit["Nkm"]["mode"] == "extension_anterior"
    # NDC angle in rad: 10 deg = 0.174533 rad
    assert crit["NDC"]["channels"]["head_rel_t1_rot_rad"]["max"] == pytest.approx(
        math.radians(10.0), rel=1e-6)
    # rebound: 0.1 * 5 pi = 1.5708 m/s at 0.2 s (see test_head_rebound_velocity)
    assert crit["head_rebound_velocity"]["value"] == pytest.approx(0.5 * math.pi, rel=1e-5)
    assert crit["T_HRC"]["value"] is None
    assert crit["LNL"]["value"] is None


def test_criteria_summary_uses_head_restraint_contact_end():
    ds = make_responses()
    t = ds["time_s"].values
    force = np.where((t > 0.03) & (t <= 0.1 + 1e-12), 100.0, 0.0)
    ds["head_restraint_force_n"] = ("time_s", force, {"units": "N"})
    crit = criteria_summary(ds)
    assert crit["T_HRC"]["t_end_s"] == pytest.approx(0.1)
    # NIC window ends at T-HRC(end) = 0.1 s: 10 + (50 * 0.1)^2 = 35
    assert crit["NIC"]["value"] == pytest.approx(35.0, rel=1e-9)
    assert crit["NIC"]["t_end_basis"] == "T-HRC(end)"


def test_criteria_summary_missing_channel_and_node():
    ds = make_responses().drop_vars("upper_neck_my_nm")
    with pytest.raises(InputError, match="channel 'upper_neck_my_nm' is missing"):
        criteria_summary(ds)
    ds = make_responses().assign_coords(node=np.array(["head", "t1sp"], dtype=object))
    with pytest.raises(InputError, match=r"node 'head_cg' \(the head CG landmark\) is missing"):
        criteria_summary(ds)
    # the node is found by its landmark role: a head CG point named otherwise is read
    renamed = make_responses().assign_coords(node=np.array(["cog_head", "t1sp"], dtype=object))
    renamed.attrs["landmark_roles"] = '{"head_cg": "cog_head", "t1": "t1sp"}'
    assert criteria_summary(renamed)["head_rebound_velocity"] == criteria_summary(make_responses())["head_rebound_velocity"]


def test_criteria_summary_sample_rate_too_low():
    with pytest.raises(InputError, match=r"upper_neck_fx_n.*too low for CFC 1000"):
        criteria_summary(make_responses(dt_s=2e-4))


def test_criteria_summary_not_strict_reports_instead_of_raising():
    # 5 kHz output: CFC 60 (NIC, T1) still works, the CFC 1000/600 neck channels do not
    crit = criteria_summary(make_responses(dt_s=2e-4), strict=False)
    assert crit["NIC"]["value"] == pytest.approx(110.0, rel=1e-9)  # 10 + (50 * 0.2)^2
    for key in ("Nkm", "upper_neck_fx", "lower_neck_my"):
        assert crit[key]["value"] is None
        assert crit[key]["status"] == "not evaluated"
        assert "too low for CFC" in crit[key]["reason"]
    json.dumps(crit, allow_nan=False)


def test_json_safe_copy_of_results():
    from pathlib import Path

    from bmh.fsutil import json_safe

    got = json_safe({1: np.float64(np.nan), "a": (np.int64(3), np.bool_(True)),
                     "b": np.array([1.5, np.inf]), "p": Path("x/y")})
    assert got == {"1": None, "a": [3, True], "b": [1.5, None], "p": "x/y"}
    assert type(got["a"][0]) is int and type(got["a"][1]) is bool


def test_a_registered_criterion_is_evaluated_and_reported(jari_result_for_registry):
    """A criterion is one registered function: criteria_summary evaluates it in the
    registry's order, `only` selects it, and a key registered twice is refused."""
    from bmh.criteria import CRITERIA, criteria_summary, register_criterion

    ds = jari_result_for_registry.responses
    key = "test_head_extension_peak"

    @register_criterion(key, "deg", "largest head rotation relative to T1", ("head_rel_t1_rot_deg",))
    def _peak(ctx):
        y = ctx.channel("head_rel_t1_rot_deg")
        i = int(np.argmax(y))
        return {"value": float(y[i]), "unit": "deg", "t_s": float(ctx.t[i]), "cfc": {}, "source": "test",
                "status": "ok"}

    try:
        out = criteria_summary(ds)
        assert list(out)[-1] == key  # registered last, reported last
        y = ds["head_rel_t1_rot_deg"].values
        assert out[key]["value"] == pytest.approx(float(y.max()))
        assert out[key]["t_s"] == pytest.approx(float(ds["time_s"].values[int(np.argmax(y))]))
        assert set(criteria_summary(ds, only=[key])) == {key, "T_HRC", "LNL"}
        with pytest.raises(ValueError, match="registered already"):
            register_criterion(key, "deg", "again")(_peak)
    finally:
        del CRITERIA[key]
    assert key not in criteria_summary(ds)


@pytest.fixture(scope="module")
def jari_result_for_registry():
    from bmh.run import simulate

    return simulate("bmh50m", "jari", criteria=False)
