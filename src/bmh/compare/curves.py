"""The key curves a seat comparison overlays (:data:`CURVES`) and how each is computed from a
responses dataset (:func:`curve`); the report draws them, the test rating rates them."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["CURVES", "curve"]

#: the overlaid curves: (title, unit, channel or "NIC", CFC or None, Euro NCAP limit row
#: whose capping limit is drawn, or None)
CURVES: tuple[tuple[str, str, str, int | None, str | None], ...] = (
    ("head rotation rel. T1 (+ rearward)", "deg", "head_rel_t1_rot_deg", 180, None),
    ("NIC(t), whole record", "m²/s²", "NIC", 60, "NIC"),
    ("T1 x-acceleration", "g", "t1_accel_x_m_s2", 60, "t1_accel_x"),
    ("upper neck Fx (+ head pushed forward)", "N", "upper_neck_fx_n", 1000, "upper_neck_fx_pos"),
    ("upper neck Fz (+ tension)", "N", "upper_neck_fz_n", 1000, "upper_neck_fz"),
    ("upper neck My (+ flexion)", "N·m", "upper_neck_my_nm", 600, None),
    ("lower neck Fx (C7-T1)", "N", "lower_neck_fx_n", 1000, "lower_neck_fx_abs"),
    ("lower neck My (+ flexion)", "N·m", "lower_neck_my_nm", 600, None),
    ("seat-back rotation (+ rearward)", "deg", "seatback_rot_deg", None, None),
)


def curve(ds: Any, channel: str, cfc: int | None) -> np.ndarray:
    """One curve of :data:`CURVES` from a responses dataset: ``"NIC"`` is NIC(t) = 0.2 m
    a_rel + v_rel^2 (a_rel = a_T1,x - a_head,x at ``cfc``, v_rel its integral from t = 0:
    the definition of :func:`bmh.criteria.nic`, over the whole record); T1 acceleration in
    g; angles in deg as the channels hold them; a channel the dataset lacks is zeros (a
    rigid seat back does not turn)."""
    from bmh.signal import cfc_filter, sample_interval_s
    from bmh.units import G0

    t = np.asarray(ds["time_s"].values, dtype=float)
    fs = 1.0 / sample_interval_s(t)

    def ch(name: str, c: int | None) -> np.ndarray:
        x = np.asarray(ds[name].values, dtype=float)
        return x if c is None else cfc_filter(x, fs, c)

    if channel == "NIC":
        a_rel = ch("t1_accel_x_m_s2", cfc) - ch("head_accel_x_m_s2", cfc)
        v = np.concatenate([[0.0], np.cumsum(0.5 * (a_rel[1:] + a_rel[:-1]) * np.diff(t))])
        return 0.2 * a_rel + v ** 2
    if channel not in ds.variables:
        return np.zeros_like(t)
    x = ch(channel, cfc)
    return x / G0 if channel == "t1_accel_x_m_s2" else x
