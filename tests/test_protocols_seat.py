"""The Euro NCAP protocol ranks seats as an engineer expects (generic_seat environment).

With the shipped estimates the 20 mm seat scores points at Rear-Mid (NIC below its capping
limit); the other variants and every Rear-High run reach capping limits, so their pulse
points are 0. "Scores at least as well" is therefore checked on the points *and* on what the
points are made of before capping: the band score of NIC/Fx/Fz (``neck_score_pct``), NIC
itself and the head-restraint contact time -- each of which can fail.
"""

from __future__ import annotations

from importlib import resources

import pytest

from bmh.protocols import run_protocol


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    root = tmp_path_factory.mktemp("seats")
    text = resources.files("bmh.data").joinpath("environments/generic_seat.toml").read_text()
    lines = text.splitlines(keepends=True)
    i = lines.index("[head_restraint]\n")
    j = next(k for k in range(i + 1, len(lines)) if lines[k].startswith("["))
    no_hr = root / "generic_seat_no_head_restraint.toml"
    no_hr.write_text("".join(lines[:i] + lines[j:]))  # the same seat, head restraint removed
    cases = {"backset_20": ("generic_seat", {"head_restraint.backset": 20.0}),
             "backset_100": ("generic_seat", {"head_restraint.backset": 100.0}),
             "no_head_restraint": (str(no_hr), {})}
    return {name: run_protocol("euroncap-whiplash", environment=env, overrides=ov,
                               out_dir=root / name, report=False).score
            for name, (env, ov) in cases.items()}


def test_backset_20_scores_at_least_as_well_as_100_on_both_pulses(variants):
    near, far = variants["backset_20"], variants["backset_100"]
    assert near["geometry"]["backset_mm"] == pytest.approx(20.0, abs=0.5)
    assert far["geometry"]["backset_mm"] == pytest.approx(100.0, abs=0.5)
    for key in ("mid", "high"):
        a, b = near["pulses"][key], far["pulses"][key]
        assert a["points"] >= b["points"]
        assert a["neck_score_pct"] >= b["neck_score_pct"]
        assert a["criteria"]["NIC"]["value"] <= b["criteria"]["NIC"]["value"]
        # the head reaches a closer head restraint earlier
        assert a["criteria"]["t_hrc_start"]["value"] < b["criteria"]["t_hrc_start"]["value"]
        assert len(a["capped_by"]) <= len(b["capped_by"])
    assert near["total"]["points"] >= far["total"]["points"]
    # the medium pulse separates them before capping: Fx(+) and Fz fall into better bands
    assert near["pulses"]["mid"]["neck_score_pct"] > far["pulses"]["mid"]["neck_score_pct"]


def test_removing_the_head_restraint_scores_lower(variants):
    with_hr, without = variants["backset_100"], variants["no_head_restraint"]
    assert without["geometry"]["assessed"] is False
    for key in ("mid", "high"):
        a, b = with_hr["pulses"][key], without["pulses"][key]
        assert b["head_restraint_contact"]["message"] == "no head-restraint contact"
        assert b["criteria"]["t_hrc_start"]["value"] is None
        assert b["points"] <= a["points"]
        assert b["neck_score_pct"] <= a["neck_score_pct"]
        # higher without the head restraint; no margin: at a 100 mm backset the head reaches the
        # pad (T-HRC 94 ms at Rear-Mid on the 1950 N m recliner of issue 21) after the NIC peak
        # (~90 ms), so the pad cannot lower that peak -- the 1.2x margin held on the 900 N m
        # back (NIC 26.1 vs 34.9), not by a property of the seat
        assert b["criteria"]["NIC"]["value"] > a["criteria"]["NIC"]["value"]
    # on the band scores before capping the seat loses against the same seat with a close
    # head restraint (at 100 mm every scoring criterion of the human model may already be red)
    assert without["pulses"]["mid"]["neck_score_pct"] < variants["backset_20"]["pulses"]["mid"]["neck_score_pct"]
    assert without["total"]["points"] <= with_hr["total"]["points"]


def test_the_generic_seat_has_a_contact_window_and_a_seat_back_rotation(variants):
    p = variants["backset_20"]["pulses"]["high"]
    hrc = p["head_restraint_contact"]
    assert hrc["start_s"] is not None and hrc["end_s"] > hrc["start_s"]
    assert "summary" in hrc["source"]
    assert p["criteria"]["NIC"]["t_s"] <= hrc["end_s"] + 1e-9  # NIC up to T-HRC(end)
    assert "up to T-HRC(end)" in p["criteria"]["NIC"]["definition"]
    sb = p["criteria"]["seatback_rotation"]
    assert sb["value"] is not None and sb["value"] > 0 and sb["unit"] == "deg"


def test_rear_mid_nic_of_a_close_head_restraint_is_not_an_arm_end_stop_impact(variants):
    """Until 2026-12-15 the arms reached a stiff shoulder end stop at ~140 ms and NIC, T1
    and the lower-neck shear peaked 2-3 ms later (NIC 27.2 at a 20 mm backset, capped).
    With the soft-tissue shoulder stop the 20 mm seat's Rear-Mid NIC stays below the
    capping limit, and no arm joint reaches its end stop before the NIC peak."""
    p = variants["backset_20"]["pulses"]["mid"]
    nic = p["criteria"]["NIC"]
    assert nic["value"] < p["criteria"]["NIC"]["capping_limit"]
    assert "NIC" not in p["capped_by"]
    arm_stops = [e for e in p["end_stops_reached"] if e["joint"] in ("shoulder", "elbow")]
    assert all(e["t_s"] > nic["t_s"] for e in arm_stops), (arm_stops, nic["t_s"])
