"""End-stop engagements as events and the criteria their impacts may set (issue 20 item 3),
on hand-made records whose answers are counted by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bmh.model import load_model
from bmh.responses import criteria_near_limb_end_stops, end_stop_engagements, limb_joints


def _record():
    t = np.round(np.arange(0.0, 0.1001, 0.001), 6)
    d = np.zeros((t.size, 2))
    # joint a (upper limit 10 deg): beyond from 20 to 30 ms peaking at 12 deg at 25 ms, again
    # at 32-33 ms (2 ms later: the same engagement), and at 60-65 ms (a second one)
    d[:, 0] = 5.0
    d[(t >= 0.020) & (t <= 0.030), 0] = 11.0
    d[t == 0.025, 0] = 12.0
    d[(t >= 0.032) & (t <= 0.033), 0] = 10.5
    d[(t >= 0.060) & (t <= 0.065), 0] = 10.2
    # joint b (lower limit -5 deg): flexion beyond it from 40 to 45 ms, 1 deg at most
    d[(t >= 0.040) & (t <= 0.045), 1] = -6.0
    d[t == 0.040, 1] = -5.5
    return t, d, np.array([-20.0, -5.0]), np.array([10.0, 30.0])


def test_engagements_by_hand():
    t, d, lo, hi = _record()
    ev = end_stop_engagements(t, d, lo, hi, ["a", "b"], {"b"}, [(100.0, 1000.0), None])
    assert [(e["joint"], e["side"]) for e in ev] == [("a", "extension"), ("b", "flexion"), ("a", "extension")]
    a1, b, a2 = ev
    assert a1["start_s"] == pytest.approx(0.020) and a1["end_s"] == pytest.approx(0.033)  # merged
    assert a1["peak_excursion_deg"] == pytest.approx(2.0) and a1["t_peak_s"] == pytest.approx(0.025)
    x = math.radians(2.0)
    assert a1["peak_end_stop_moment_nm"] == pytest.approx(100.0 * x + 1000.0 * x * x)
    assert a2["start_s"] == pytest.approx(0.060) and a2["peak_excursion_deg"] == pytest.approx(0.2)
    assert b["limb"] and not a1["limb"] and b["peak_end_stop_moment_nm"] is None
    assert b["peak_excursion_deg"] == pytest.approx(1.0) and b["t_peak_s"] == pytest.approx(0.041)
    # a joint exactly at its limit is not beyond it
    d2 = np.full((t.size, 2), 10.0)
    assert end_stop_engagements(t, d2, lo, np.array([10.0, 10.0]), ["a", "b"], set()) == []


def test_criteria_near_a_limb_stop_by_hand():
    ev = [{"joint": "elbow", "side": "flexion", "limb": True, "start_s": 0.100, "t_peak_s": 0.110},
          {"joint": "c7_t1", "side": "extension", "limb": False, "start_s": 0.200, "t_peak_s": 0.205}]
    peaks = {"in_before": 0.0955, "too_early": 0.0945, "in_after": 0.1145, "too_late": 0.1155,
             "near_spine_only": 0.201, "no_peak": None}
    flags = criteria_near_limb_end_stops(peaks, ev)
    assert [f["criterion"] for f in flags] == ["in_before", "in_after"]
    assert flags[0]["joint"] == "elbow" and flags[0]["dt_ms"] == pytest.approx(-4.5)
    assert flags[1]["dt_ms"] == pytest.approx(14.5)


def test_limbs_are_found_from_the_tree():
    assert limb_joints(load_model("bmh50m")) == {"shoulder", "elbow", "hip", "knee"}
