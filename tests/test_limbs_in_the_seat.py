"""Issue 20 item 2 and issue 21 item 3 in the shipped cases: the JARI calibration case barely
moves with the progressive limb laws, the generic seat's recliner class, its cushion front
and the hands resting on the thighs."""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from bmh.case import Case, CaseSpec
from bmh.core import assemble
from bmh.errors import ModelDefinitionError
from bmh.run import simulate


def test_jari_table4_quantities_move_less_than_the_tolerance():
    """The case the shipped calibration is fitted to: with the progressive limb laws
    (bmh50m_soft_limbs) its Table 4 quantities (largest TS1-TS5 rotations, head retraction
    time, pelvis separation) move by less than 0.05 deg / 0.5 ms against bmh50m (issue 20
    brief; measured 0.012 deg and 0 ms)."""
    new = simulate("bmh50m_soft_limbs", "jari").summary
    old = simulate("bmh50m", "jari").summary
    for seg in ("TS1", "TS2", "TS3", "TS4", "TS5"):
        assert abs(new["torso_max_rotation_deg"][seg] - old["torso_max_rotation_deg"][seg]) < 0.05, seg
    for ev in ("max_head_retraction_s", "pelvis_seatback_separation_s"):
        assert abs(new["events"][ev] - old["events"][ev]) < 0.5e-3, ev
    # the comparison is not void: JARI's limbs stay inside their ranges (no stop engaged) and
    # the runs do differ (the hip's flexion term acts, weakly, over its whole range)
    assert new["end_stops"]["n_limb_engagements"] == old["end_stops"]["n_limb_engagements"] == 0
    assert new["torso_max_rotation_deg"]["TS1"] != old["torso_max_rotation_deg"]["TS1"]


def _env(name: str) -> dict:
    return tomllib.loads(resources.files("bmh.data").joinpath(f"environments/{name}.toml").read_text())


def test_current_production_recliner_lies_between_the_stiff_benchmark_and_high_retention():
    """A current production seat (issue 21): strength between Viano's 1990s stiff benchmark and
    1997 high-retention classes, elastic slope from the mean of their rotations per load on
    their 220 mm lever: 220 N m/kN / 1.6 deg/kN = 137.5 N m/deg."""
    back = {n: _env(n)["seat"]["bodies"]["seat_back"] for n in
            ("seat_current_production", "seat_stiff_benchmark", "seat_high_retention_1997")}
    g = back["seat_current_production"]
    assert back["seat_stiff_benchmark"]["yield_moment"]["value"] < g["yield_moment"]["value"] \
        < back["seat_high_retention_1997"]["yield_moment"]["value"]
    assert g["yield_moment"]["value"] == pytest.approx(0.5 * (1700.0 + 2200.0))
    assert g["stiffness"]["value"] == pytest.approx(220.0 / 1.6, abs=0.05)
    assert g["stiffness"]["unit"] == "N*m/deg"
    # 15 % of the critical damping with I = 2 kg m^2, as the classes
    k = g["stiffness"]["value"] * 180.0 / math.pi
    assert g["damping"]["value"] == pytest.approx(0.15 * 2.0 * math.sqrt(k * 2.0), abs=0.05)


#: a cushion front for the generic seat (role cushion_front: the face the calves meet) and the
#: hands on the thighs. Not in the shipped seat: the family's shorter thighs put their calves
#: into the face at the seated start, and the seating turns the thighs into the resting palms
#: at steep cushions (docs/model.md, "Hands, calves and feet"); the capability is tested on
#: this variant.
CUSHION_FRONT = """[seat.surfaces.cushion_front]
role = "cushion_front"
body = "sled"
point = { value = [401.6, 51.2], unit = "mm", source = "user: the generic cushion's front edge" }
normal_angle = { value = 0.0, unit = "deg", source = "user: vertical, facing forward" }
extent = { value = [-180.0, 0.0], unit = "mm", source = "user: 180 mm down from the edge" }
foam = "cushion_foam"
"""


def _front_variant(tmp_path_factory, seat: str) -> Path:
    text = resources.files("bmh.data").joinpath(f"environments/{seat}.toml").read_text()
    text = text.replace("[seat.planes.floor]", CUSHION_FRONT + "[seat.planes.floor]", 1)
    text = text.replace('["foot", "floor"],', '["foot", "floor"], ["calf", "cushion_front"], ["hand", "occupant.thigh_top"],', 1)
    assert text.count("cushion_front") == 3
    p = tmp_path_factory.mktemp("front") / f"{seat}_front.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def with_front(tmp_path_factory) -> Path:
    return _front_variant(tmp_path_factory, "generic_seat")


@pytest.fixture(scope="module")
def current_with_front(tmp_path_factory) -> Path:
    return _front_variant(tmp_path_factory, "seat_current_production")


@pytest.fixture(scope="module")
def generic():
    return Case(CaseSpec("bmh50m", "generic_seat"))


def _planes(cm) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {n: (cm.contacts.pl_pt[i], cm.contacts.pl_n[i]) for i, n in enumerate(cm.plane_names)}


def test_the_cushion_front_turns_with_the_cushion(with_front):
    """At another cushion angle the cushion front keeps its place on the cushion: the same
    distance from the cushion's point and the same angle to the cushion's normal."""
    case = Case(CaseSpec("bmh50m", str(with_front)))
    base = _planes(case.base)
    turned, _, _ = case.core_model({"seat.surfaces.cushion.normal_angle": 110.0})  # cushion 20 deg front-up
    moved = _planes(turned)
    for pl in (base, moved):
        assert set(pl) >= {"cushion", "cushion_front"}
    d_base = np.linalg.norm(base["cushion_front"][0] - base["cushion"][0])
    d_moved = np.linalg.norm(moved["cushion_front"][0] - moved["cushion"][0])
    assert d_moved == pytest.approx(d_base, rel=1e-12)
    assert float(np.dot(moved["cushion_front"][1], moved["cushion"][1])) == pytest.approx(
        float(np.dot(base["cushion_front"][1], base["cushion"][1])), abs=1e-12)
    # and it did turn: by 13 deg (110 - 97), as the cushion
    c = float(np.dot(moved["cushion_front"][1], base["cushion_front"][1]))
    assert math.degrees(math.acos(min(1.0, c))) == pytest.approx(13.0, abs=1e-9)


def _setup_loads(cm) -> dict[str, float]:
    w = assemble.generalized_forces(cm, cm.q0, np.zeros(cm.ndof), mem=assemble._copy_mem(cm.mem0))
    out: dict[str, float] = {}
    for k, (s, _p) in enumerate(cm.pair_names):
        out[s] = out.get(s, 0.0) + float(w["cn"][k])
    return out


def test_hands_rest_on_the_thighs_calves_clear_of_the_cushion_front(generic, with_front):
    """At the set-up adjustment the palms lie on the thigh plane (no load: the posture put them
    there) and the calves stand 40-60 mm in front of the cushion front (no load); the shipped
    generic seat and the JARI seat pair neither."""
    front = Case(CaseSpec("bmh50m", str(with_front))).base
    assert {("hand", "occupant.thigh_top"), ("calf", "cushion_front")} <= set(front.pair_names)
    loads = _setup_loads(front)
    assert loads["hand"] == pytest.approx(0.0, abs=1e-9) and loads["calf"] == pytest.approx(0.0, abs=1e-9)
    for cm in (generic.base, Case(CaseSpec("bmh50m", "jari")).base):
        assert not {s for s, _ in cm.pair_names} & {"hand", "calf"}


def test_an_occupant_plane_the_model_lacks_is_refused(tmp_path):
    text = resources.files("bmh.data").joinpath("environments/generic_seat.toml").read_text()
    text = text.replace('["foot", "floor"],', '["foot", "floor"], ["hand", "occupant.no_such_plane"],', 1)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ModelDefinitionError, match=r"occupant\.no_such_plane.*thigh_top"):
        simulate("bmh50m", p)


def test_rear_high_the_calves_meet_the_cushion_front_not_the_knee_stop(current_with_front):
    """Euro NCAP Rear-High, 20 mm backset, on the current production seat (1950 N m): the lower
    legs swing back until the knee reaches its flexion stop (~2 kN m); with a cushion front the
    calves are caught by it: the calf pair carries load and the knee never reaches its stop.
    (On the generic seat's 900 N m back the knee still reaches its extension stop at 187 ms with
    the cushion front: the legs swing forward in that seat's rebound.)"""
    pulse = str(resources.files("bmh.data").joinpath("pulses/euroncap_high.csv"))
    ov = {"head_restraint.backset": 20.0}
    bare = simulate("bmh50m", "seat_current_production", pulse=pulse, overrides=ov).summary
    r = simulate("bmh50m", str(current_with_front), pulse=pulse, overrides=ov)
    calf = [k for k, (s, p) in enumerate(r.raw.cm.pair_names) if s == "calf"]
    assert r.raw.cn[:, calf].sum(axis=1).max() > 100.0
    assert [e for e in r.summary["end_stops"]["engagements"] if e["joint"] == "knee"] == []
    assert [e for e in bare["end_stops"]["engagements"] if e["joint"] == "knee"] != []
