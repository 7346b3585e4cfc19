"""The built-in seat-back strength classes (docs/seats.md): the sourced strengths, the
derived elastic slopes, and the Euro NCAP Rear-Mid pulse on every class.

Expectations are hand-made from the source's numbers (Viano: frame rotation per occupant
load, maximum load, strength) and from the recliner law (bmh.laws.recliner_moment): a back
that stays below its yield moment returns to its initial angle, a back that yields keeps a
permanent set of (e_peak - M_y/k)(1 - k2/k).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import tomllib
from importlib import resources

import pytest

from bmh.compare import compare
from bmh.model.load import BUILTIN_ENVIRONMENTS, SEAT_CLASSES

#: Viano, four seat types: (frame rotation per occupant load [deg/kN], maximum occupant load
#: [kN], seat-back strength [N m]), weakest first
VIANO = {
    "seat_yielding_1970s": (3.4, 3.0, 660.0),
    "seat_stiff_benchmark": (1.8, 7.7, 1700.0),
    "seat_high_retention_1997": (1.4, 10.0, 2200.0),
    "seat_all_belts_to_seat": (1.0, 20.0, 4400.0),
}
RECLINER = ("stiffness", "yield_moment", "post_yield_stiffness", "damping")


def _raw(name: str) -> dict:
    return tomllib.loads(resources.files("bmh.data").joinpath(BUILTIN_ENVIRONMENTS[name]).read_text())


def test_the_classes_are_built_in_weakest_first():
    assert tuple(VIANO) == SEAT_CLASSES
    assert all(name in BUILTIN_ENVIRONMENTS for name in SEAT_CLASSES)


@pytest.mark.parametrize("name", SEAT_CLASSES)
def test_class_carries_the_sourced_strength_and_the_derived_slope(name):
    deg_per_kn, load_kn, strength = VIANO[name]
    sb = _raw(name)["seat"]["bodies"]["seat_back"]
    assert sb["law"] == "recliner"
    assert sb["yield_moment"]["value"] == strength and sb["yield_moment"]["unit"] == "N*m"
    assert sb["yield_moment"]["source"].startswith("SRC:")
    # moment per kN of occupant load (the strength at the maximum load) over the rotation per kN
    assert sb["stiffness"]["unit"] == "N*m/deg"
    assert sb["stiffness"]["value"] == pytest.approx(strength / load_kn / deg_per_kn, abs=0.05)
    assert sb["stiffness"]["source"].startswith("DERIVED:") and "estimate:" in sb["stiffness"]["source"]
    for key in ("post_yield_stiffness", "damping"):
        assert sb[key]["source"].startswith("estimate:"), key
    assert sb["post_yield_stiffness"]["value"] == pytest.approx(0.15 * sb["stiffness"]["value"], abs=0.05)
    # 15 % of critical damping, 0.15 * 2 sqrt(k I), I = 2 kg m^2, k in N m/rad
    k = sb["stiffness"]["value"] * 180.0 / math.pi
    assert sb["damping"]["value"] == pytest.approx(0.3 * math.sqrt(2.0 * k), abs=0.05)


@pytest.mark.parametrize("name", SEAT_CLASSES)
def test_class_is_the_generic_seat_but_for_its_recliner(name):
    """Geometry, foams, head restraint, contacts, posture, pulse: the generic seat's."""
    a, b = copy.deepcopy(_raw("generic_seat")), copy.deepcopy(_raw(name))
    for doc in (a, b):
        del doc["meta"]
        for key in RECLINER:
            del doc["seat"]["bodies"]["seat_back"][key]
    assert a == b
    assert _raw(name)["meta"]["name"] == name


@pytest.fixture(scope="module")
def rear_mid(tmp_path_factory):
    """The four classes on the Euro NCAP Rear-Mid pulse, side by side."""
    out = tmp_path_factory.mktemp("classes") / "mid"
    return compare(list(SEAT_CLASSES), pulse="euroncap-mid", out=out)


def test_every_class_runs_rear_mid_and_is_scored(rear_mid):
    doc = rear_mid.doc
    assert doc["labels"] == list(SEAT_CLASSES) and doc["pulse"]["euroncap_pulse"] == "mid"
    for s in doc["seats"]:
        p = s["pulses"]["pulse"]
        assert 0.0 <= p["points"] <= p["max_points"] == 1.5
        assert p["head_restraint_contact_start_s"] is not None
        summary = json.loads((rear_mid.out_dir / "seats" / s["label"] / "summary.json").read_text())
        assert p["seatback_rotation_max_deg"] == pytest.approx(summary["seat"]["seatback_rot_max_deg"], rel=1e-6)  # summary.json: 7 digits
        # the occupant stays in the seat: the pelvis never leaves the pan during the pulse
        assert summary["seat_contact"]["pelvis_on_pan"]["longest_loss_during_pulse_s"] == 0.0


def test_a_stronger_back_turns_less(rear_mid):
    rot = [s["pulses"]["pulse"]["seatback_rotation_max_deg"] for s in rear_mid.doc["seats"]]
    assert all(a > b for a, b in itertools.pairwise(rot)), rot
    assert rot[-1] > 0.0  # even the all-belts-to-seat back is elastic, not rigid


def test_a_yielded_back_keeps_its_set_an_elastic_one_returns(rear_mid):
    """Below M_y/k the recliner is elastic (the back comes back); well beyond it, the back
    keeps the permanent set of the recliner law. Classes within 20 % of their elastic limit
    are not judged (the static preload on the back shifts the limit by a little)."""
    judged = 0
    for name in SEAT_CLASSES:
        sb = _raw(name)["seat"]["bodies"]["seat_back"]
        k, my, k2 = sb["stiffness"]["value"], sb["yield_moment"]["value"], sb["post_yield_stiffness"]["value"]
        ds = rear_mid[name].responses["pulse"]
        rot = ds["seatback_rot_deg"].values
        peak, final = float(rot.max()), float(rot[-1])
        limit = my / k  # deg
        if peak > 1.2 * limit:
            assert final == pytest.approx((peak - limit) * (1.0 - k2 / k), abs=1.5), name
            judged += 1
        elif peak < 0.9 * limit:
            assert abs(final) < 1.0, name
            judged += 1
    assert judged >= 3
    # the 1970s yielding seat yields at Rear-Mid, the all-belts-to-seat back does not
    y, a = rear_mid["seat_yielding_1970s"], rear_mid["seat_all_belts_to_seat"]
    assert float(y.responses["pulse"]["seatback_rot_deg"].values[-1]) > 5.0
    assert abs(float(a.responses["pulse"]["seatback_rot_deg"].values[-1])) < 1.0


def test_a_yielding_back_carries_the_head_restraint_away(rear_mid):
    """The head reaches the restraint later, and NIC is higher, on the weakest back than on
    the strongest (the yielding back turns the restraint rearward before contact)."""
    c = rear_mid.doc["criteria"]["pulse"]
    t = c["t_hrc_start"]["values"]
    nic = c["NIC"]["values"]
    assert t["seat_yielding_1970s"] > t["seat_all_belts_to_seat"] + 10.0  # ms
    assert nic["seat_yielding_1970s"] > nic["seat_all_belts_to_seat"]
