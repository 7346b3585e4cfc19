"""Seating at any adjustment (bmh.core.seating, issue 21 item 1).

Every grid point must seat, and its static geometry is checked by invariants that do not
come from the code's output: the balance residual is ~0 against the body weight; the torso
line turns with the seat back (torso angle - back angle - pelvis turn is the same for every
point of the grid, since the recline turns the torso line by exactly the back's change);
the head keeps its orientation relative to the pelvis; the H-point is the root origin; the
reported head-restraint height and backset are the ones asked for; the pelvis touches the
pan and the back, the feet the floor.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from bmh.case import Case, CaseSpec
from bmh.core import assemble, seating
from bmh.errors import SimulationError
from bmh.units import G0

BACK = "seat.surfaces.seat_back_face.normal_angle"
CUSHION = "seat.surfaces.cushion.normal_angle"

# a sampled grid: every back x cushion pair of the full grid but the known-gap corner
# (back 10 x cushion 20, below), each with a backset and a head-restraint height taken in
# turn, so every value of every axis appears
_BACKS, _CUSHIONS, _BACKSETS, _HEIGHTS = [10, 15, 20, 25, 30, 35], [0, 5, 10, 15, 20], [0, 45, 100, 150], [-100, -60, 0, 20]
SAMPLED = [(b, c, _BACKSETS[k % 4], _HEIGHTS[(k // 4 + k) % 4])
           for k, (b, c) in enumerate(itertools.product(_BACKS, _CUSHIONS)) if (b, c) != (10, 20)]
FULL = list(itertools.product(_BACKS, _CUSHIONS, _BACKSETS, _HEIGHTS))


def _overrides(back, cushion, backset, height):
    ov = {BACK: float(back), CUSHION: 90.0 + cushion, "head_restraint.backset": float(backset),
          "head_restraint.height": float(height)}
    if backset == 0:  # touching the back of the head: a face parallel to its tangent there
        ov["head_restraint.normal_angle"] = 0.0
    return ov


def _seat(case, point):
    cm, _, _ = case.core_model(_overrides(*point))
    return assemble.equilibrate(cm)


def _check(cm, point, offset, head_rel):
    back, cushion, backset, height = point
    s = cm.seat
    weight = cm.mass[:cm.nocc].sum() * G0
    assert s["residual_force_n"] < 1e-6 * weight
    assert s["residual_moment_nm"] < 1e-6 * weight * 1.0  # body weight x 1 m
    # the pelvis is placed turned by its share of the back's change (the "mixed" rule:
    # half of it about the H-point) and then settles by theta in the balance
    rule_share = {"mixed": 0.5, "spine": 0.0, "pelvis": 1.0}[s["seating_rule"]]
    assert s["pelvis_turn_deg"] == pytest.approx(rule_share * (back - 25.0), abs=1e-9)
    settle = np.degrees(cm.q0[2]) - s["pelvis_turn_deg"]
    # the torso line turns with the back: the same offset at every adjustment
    assert s["torso_angle_deg"] - back - settle == pytest.approx(offset, abs=1e-6)
    assert abs(s["torso_angle_deg"] - back - offset) < 12.0
    # the head keeps its orientation relative to the horizontal, up to the pelvis' settling
    assert s["head_angle_deg"] - settle == pytest.approx(head_rel, abs=1e-6)
    # the H-point is the hip joint centre: the root's placement (x, h) and turn theta
    # applied to its reference position (rigid motion of the root body)
    hip = np.asarray(next(j for j in cm.model.joints if j.name == "hip").centre)
    o0 = cm.origin_ref[0]
    c, sn = np.cos(cm.q0[2]), np.sin(cm.q0[2])
    d = hip - o0
    hp = o0 + cm.q0[:2] + np.array([c * d[0] - sn * d[1], sn * d[0] + c * d[1]])
    assert s["h_point_xz_mm"] == pytest.approx([hp[0] * 1e3, -hp[1] * 1e3], abs=1e-6)
    assert s["back_angle_deg"] == pytest.approx(back, abs=1e-9)
    assert s["cushion_angle_deg"] == pytest.approx(cushion, abs=1e-9)
    assert s["backset_mm"] == pytest.approx(backset, abs=1e-6)
    assert s["height_mm"] == pytest.approx(height, abs=1e-6)
    # height: head-restraint top above the head top (z down)
    assert s["head_top_xz_mm"][1] - s["head_restraint_top_xz_mm"][1] == pytest.approx(height, abs=1e-6)
    w = assemble.generalized_forces(cm, cm.q0, np.zeros(cm.ndof), mem=assemble._copy_mem(cm.mem0))
    roles = np.array([cm.plane_roles[p] for p in cm.contacts.plane])
    pelvis = cm.contacts.body == 0
    assert w["cn"][pelvis & (roles == "seat_pan")].sum() > 100.0  # sitting on the cushion
    assert w["cn"][roles == "head_restraint"].sum() == 0.0  # the head restraint clear of the head


def _contact_problems(cm) -> list[str]:
    """The seat contacts that carry no load (> 1 N) at the seated equilibrium, measured
    from the contact forces and compared with what the summary reports."""
    w = assemble.generalized_forces(cm, cm.q0, np.zeros(cm.ndof), mem=assemble._copy_mem(cm.mem0))
    roles = np.array([cm.plane_roles[p] for p in cm.contacts.plane])
    pelvis = cm.contacts.body == 0
    measured = {"pelvis_on_pan": w["cn"][pelvis & (roles == "seat_pan")].sum() > 1.0,
                "pelvis_on_back": w["cn"][pelvis & (roles == "seat_back")].sum() > 1.0,  # in the bight
                "thighs_on_pan": w["cn"][~pelvis & (roles == "seat_pan")].sum() > 1.0,
                "feet_on_floor": w["cn"][roles == "floor"].sum() > 1.0}
    assert cm.seat["contacts"] == {k: bool(v) for k, v in measured.items()}
    return [k for k, v in measured.items() if not v]


@pytest.fixture(scope="module")
def generic():
    return Case(CaseSpec("bmh50m", "generic_seat"))


def _reference(case):
    """Offsets at the set-up adjustment (the shipped seat: the posture as written)."""
    cm = case.base
    th = np.degrees(cm.q0[2])
    return cm.seat["torso_angle_deg"] - cm.seat["back_angle_deg"] - th, cm.seat["head_angle_deg"] - th


def test_sampled_grid_seats_bmh50m(generic):
    offset, head_rel = _reference(generic)
    for point in SAMPLED:
        cm = _seat(generic, point)
        assert cm.seat["seated"]
        _check(cm, point, offset, head_rel)
        assert _contact_problems(cm) == [], point


@pytest.mark.xfail(strict=True, reason="issue 21: a back at 10 deg over a cushion at 20 deg seats the pelvis clear of the back")
def test_upright_back_steep_cushion_pelvis_in_the_bight(generic):
    for point in [(10, 20, 50, -40)]:
        cm = _seat(generic, point)
        assert _contact_problems(cm) == []


def test_set_up_adjustment_keeps_the_posture(generic):
    """At the [seating] angles the occupant is not re-seated: the posture as written, the
    joints' reference angles untouched (the shipped cases stay as calibrated)."""
    cm = generic.base
    assert cm.seat["seated"] is False and cm.seat["seating_rule"] == "posture"
    assert cm.seat["recline_deg"] == 0.0 and cm.seat["thigh_turn_deg"] == 0.0
    st = seating.seating_for(assemble.copy_model(cm))
    assert not st.active and st.dq == {}
    # a back turned by 10 deg: the torso line turns by exactly 10 deg at the posture
    moved = _seat(generic, (35, 7, 50, -40))
    assert moved.seat["recline_deg"] == pytest.approx(10.0, abs=1e-9)


def test_no_seating_table_keeps_the_posture():
    """Without [seating] the posture is kept at any adjustment (the rule is explicit)."""
    from bmh.model import load_case

    m, e = load_case("bmh50m", "generic_seat")
    e2 = type(e)(**{f: getattr(e, f) for f in e.__dataclass_fields__ if f != "seating"})
    cm = assemble.build(m, e2)
    st = seating.seating_for(cm)
    assert not st.active


def test_knee_keeps_heel_height():
    """Hand check of the two-link rule: a thigh turned by 5 deg about the hip, then the
    knee turn found, leaves the heel at its height."""
    knee, heel = np.array([0.4, 0.05]), np.array([0.7, -0.3])
    turn = np.radians(5.0)
    kt = seating.knee_for_heel_height(knee, heel, turn)

    def rot(v, a):
        return np.array([np.cos(a) * v[0] - np.sin(a) * v[1], np.sin(a) * v[0] + np.cos(a) * v[1]])

    k1 = rot(knee, turn)
    h1 = k1 + rot(heel - knee, turn + kt)
    assert h1[1] == pytest.approx(heel[1], abs=1e-12)
    with pytest.raises(ValueError):
        seating.knee_for_heel_height(knee, np.array([0.4, -2.0]), turn)


def test_unseatable_geometry_names_the_seat(generic):
    """A seat that cannot hold the occupant: the error names the geometry."""
    cm, _, _ = generic.core_model({"seat.surfaces.cushion.point": [-45.0, 600.0], "seat.planes.floor.point": [660.0, 1200.0]})
    with pytest.raises(SimulationError, match=r"generic_seat seat: seat back 25 deg from vertical, cushion 7 deg"):
        assemble.equilibrate(cm)


def _full_grid(model):
    case = Case(CaseSpec(model, "generic_seat"))
    offset, head_rel = _reference(case)
    out = []
    for point in FULL:
        cm = _seat(case, point)  # every point has a balance
        _check(cm, point, offset, head_rel)
        out.append((point, _contact_problems(cm)))
    return out


#: measured contact gaps of the full grid (points whose seated balance leaves a contact
#: unloaded): the grid test of these occupants is a strict xfail until they are closed
CONTACT_GAPS = {
    "bmh50m": "16 of 480 points: back 10 x cushion 20, pelvis clear of the back",
    "bmh05f": "64 of 480 points: back 10 x cushion 20 and back 10, 15 x cushion 15 (pelvis clear of the back; "
              "thighs too at cushion 15), back 25 x cushion 15 (thighs carried by the feet)",
    "bmh50f": "48 of 480 points: back 10 x cushion 20 and back 10 x cushion 15 (pelvis clear of the back; "
              "thighs too at cushion 15), back 25 x cushion 15 (thighs carried by the feet)",
    "bmh95m": "16 of 480 points: back 10 x cushion 20, pelvis clear of the back",
}


@pytest.mark.slow
@pytest.mark.parametrize("model", ["bmh50m", "bmh05f", "bmh50f", "bmh95m"])
def test_full_grid_seats_the_family(model):
    """Every point of the full grid balances with the static geometry of _check."""
    _full_grid(model)


@pytest.mark.slow
@pytest.mark.parametrize("model", [pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=CONTACT_GAPS[m]))
                                   if m in CONTACT_GAPS else m for m in ["bmh50m", "bmh05f", "bmh50f", "bmh95m"]])
def test_full_grid_contacts_of_the_family(model):
    """... and has the pelvis on the cushion and the back, the thighs on the cushion and
    the feet on the floor."""
    gaps = [(p, c) for p, c in _full_grid(model) if c]
    assert not gaps, f"{len(gaps)} of {len(FULL)} points: {gaps[:20]}"
