"""Protocol criteria on hand-made signals: HIC15 by hand, the T-HRC window of NIC and Nkm,
signed peaks as the protocol names them."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from bmh.protocols import measures as M
from bmh.units import G0

DT = 1e-4


def test_hic15_of_a_rectangle_by_hand():
    # 50 g for 10 ms: the best window is the rectangle itself (any window of <= 15 ms
    # reaching beyond it lowers the mean faster than its length grows the product):
    # HIC = 0.010 * 50^2.5 = 0.01 * 17677.67 = 176.78; a 15 ms window around it gives only
    # 0.015 * (50 * 10 / 15)^2.5 = 96.2
    t = np.arange(0, 0.1 + DT / 2, DT)
    a = np.where((t >= 0.020 - 1e-9) & (t <= 0.030 + 1e-9), 50 * G0, 0.0)
    h, t1, t2 = M.hic(t, a)
    assert h == pytest.approx(0.010 * 50 ** 2.5, rel=2e-3)
    assert t1 == pytest.approx(0.020, abs=1.5 * DT) and t2 == pytest.approx(0.030, abs=1.5 * DT)


def test_hic15_window_is_capped_at_15_ms():
    # 40 g for 30 ms: HIC15 takes a 15 ms window inside the plateau, 0.015 * 40^2.5 = 151.8
    # (an unlimited HIC would take the 30 ms: 303.6)
    t = np.arange(0, 0.1 + DT / 2, DT)
    a = np.where((t >= 0.02) & (t <= 0.05), 40 * G0, 0.0)
    h, t1, t2 = M.hic(t, a)
    assert h == pytest.approx(0.015 * 40 ** 2.5, rel=1e-6)
    assert t2 - t1 == pytest.approx(0.015, abs=1e-9)
    h36, *_ = M.hic(t, a, window_s=0.036)
    assert h36 == pytest.approx(0.030 * 40 ** 2.5, rel=5e-3)


def _dataset(n=3001, **channels):
    t = np.arange(n) * DT
    base = {name: np.zeros(n) for name in (
        "head_accel_x_m_s2", "head_accel_z_m_s2", "t1_accel_x_m_s2", "upper_neck_fx_n",
        "upper_neck_fz_n", "upper_neck_my_nm", "lower_neck_fx_n", "lower_neck_my_nm",
        "head_rel_t1_rot_deg")}
    base.update(channels)
    ds = xr.Dataset({k: ("time_s", np.asarray(v, dtype=float)) for k, v in base.items()},
                    coords={"time_s": t})
    ds["node_x_m"] = (("time_s", "node"), np.zeros((n, 1)))
    ds = ds.assign_coords(node=["head_cg"])
    return ds


def test_nic_and_nkm_stop_at_the_end_of_head_restraint_contact():
    n = 3001
    t = np.arange(n) * DT
    # a smooth bump of T1 acceleration late in the record (after contact ends at 100 ms)
    bump = 200.0 * np.exp(-((t - 0.2) / 0.01) ** 2)
    fx = 400.0 * np.exp(-((t - 0.2) / 0.01) ** 2)
    early = 50.0 * np.exp(-((t - 0.05) / 0.01) ** 2)
    ds = _dataset(t1_accel_x_m_s2=bump + early, upper_neck_fx_n=fx + 0.25 * early)
    summary = {"events": {"head_restraint_contact_start_s": 0.04,
                          "head_restraint_contact_end_s": 0.1}}
    m, win = M.euroncap_measures(ds, summary)
    assert win["end_s"] == 0.1
    assert m["NIC"].t_s <= 0.1 + 1e-9
    assert m["Nkm"].t_s <= 0.1 + 1e-9
    # Nkm at the early bump: 12.5 N / 845 N (no moment)
    assert m["Nkm"].value == pytest.approx(12.5 / 845.0, rel=0.02)
    # without the window the late bump dominates
    m_all, win_all = M.euroncap_measures(ds, None)
    assert win_all["start_s"] is None and not win_all["has_restraint"]
    assert m_all["Nkm"].value == pytest.approx(400.0 / 845.0, rel=0.02)
    assert m_all["NIC"].value > m["NIC"].value
    assert m["t_hrc_start"].value == 0.04
    assert m_all["t_hrc_start"].value is None  # null, not zero
    assert "no head-restraint contact" in m_all["t_hrc_start"].note


def test_window_from_the_contact_force_channel():
    n = 3001
    t = np.arange(n) * DT
    force = np.where((t >= 0.06) & (t <= 0.12), 300.0, 0.0)
    ds = _dataset(n)
    ds["head_restraint_force_n"] = ("time_s", force)
    _, win = M.euroncap_measures(ds, {})
    assert win["start_s"] == pytest.approx(0.06, abs=1.5 * DT)
    assert win["end_s"] == pytest.approx(0.12, abs=1.5 * DT)
    ds["head_restraint_force_n"] = ("time_s", np.zeros(n))  # a restraint never touched
    m, win = M.euroncap_measures(ds, {})
    assert win["has_restraint"] and win["start_s"] is None
    assert m["t_hrc_start"].value is None


def test_signed_peaks_named_as_the_protocol_names_them():
    n = 3001
    t = np.arange(n) * DT
    g = np.exp(-((t - 0.1) / 0.01) ** 2)
    h = np.exp(-((t - 0.2) / 0.01) ** 2)
    ds = _dataset(upper_neck_fx_n=150 * g - 60 * h, upper_neck_fz_n=500 * g - 900 * h,
                  upper_neck_my_nm=10 * g - 25 * h, lower_neck_fx_n=-300 * g,
                  lower_neck_my_nm=20 * g - 5 * h, t1_accel_x_m_s2=8 * G0 * g,
                  head_rel_t1_rot_deg=20 * g)
    m, _ = M.euroncap_measures(ds, {})
    rel = {"rel": 0.01}
    assert m["upper_neck_fx_pos"].value == pytest.approx(150, **rel)
    assert m["upper_neck_fx_neg"].value == pytest.approx(60, **rel)
    assert m["upper_neck_fz"].value == pytest.approx(500, **rel)  # tension only
    assert m["upper_neck_my_flex"].value == pytest.approx(10, **rel)
    assert m["upper_neck_my_ext"].value == pytest.approx(25, **rel)
    assert m["lower_neck_fx_abs"].value == pytest.approx(300, **rel)
    assert m["lower_neck_my_flex"].value == pytest.approx(20, **rel)
    assert m["lower_neck_my_ext"].value == pytest.approx(5, **rel)
    assert m["t1_accel_x"].value == pytest.approx(8 * G0, **rel)
    assert m["seatback_rotation"].value is None  # rigid seat: not assessed
    f, _ = M.fmvss202a_measures(ds, {})
    assert f["head_torso_rotation"].value == pytest.approx(np.radians(20), rel=0.01)
