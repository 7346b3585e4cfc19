"""Model loader: the shipped model, overrides, and a folder of malformed files.

Each file in tests/data/bad_models/ starts with ``# expect: REGEX``: the error message
that loading it must raise (a ModelDefinitionError naming the key, value and expectation).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from bmh.errors import ModelDefinitionError
from bmh.model import load_case, load_environment, load_model

DATA = Path(__file__).parent / "data"
BAD = sorted((DATA / "bad_models").glob("*.toml"))


def test_shipped_model_masses_are_table_1(jari_specs):
    model, _ = jari_specs
    # Table 1: head 4.6, neck 1.63, TS1..TS5 2.6+2.3+10.2+8.365+13.08, limbs per side x 2
    limbs = 2.0 + 1.22 + 0.47 + 7.4 + 3.11 + 1.5
    expected = 4.6 + 1.63 + 2.6 + 2.3 + 10.2 + 8.365 + 13.08 + 2 * limbs
    assert expected == pytest.approx(74.175)
    assert model.total_mass == pytest.approx(74.175, abs=1e-9)
    m = {b.name: b.mass for b in model.bodies}
    assert m["head"] == 4.6 and m["ts3"] == 10.2 and m["thigh"] == pytest.approx(14.8)
    assert sum(m[f"c{i}"] for i in range(1, 8)) == pytest.approx(1.63, abs=1e-9)


def test_shipped_model_seed_values(jari_specs):
    model, _ = jari_specs
    deg = 3.141592653589793 / 180
    # Table 5 stiffnesses and Table 3 ROMs (flexion negative)
    for name, k, flex, ext in [("t3", 565, 4.3, 4.3), ("t5", 430, 4, 4), ("t11_t12", 100, 14, 24), ("l3_l4", 225, 10, 16)]:
        j = model.joint(name)
        assert j.stiffness == k
        assert j.rom == pytest.approx((-flex * deg, ext * deg))
    for name in ("oc_c1", "c1_c2", "c7_t1"):
        assert model.joint(name).rom == pytest.approx((-6 * deg, 12.5 * deg))
    assert len([j for j in model.joints if j.neck]) == 8
    br = {s.name: s.breadth for s in model.surfaces}
    assert (br["s1"], br["s3"], br["s5"]) == pytest.approx((0.350, 0.325, 0.350))


def test_every_parameter_has_a_source_class(jari_specs):
    model, env = jari_specs
    classes = {p.source_class for p in model.parameters + env.parameters}
    assert classes <= {"seed", "src", "derived", "estimate", "calibrated"}
    assert {"seed", "estimate"} <= classes


def test_parts_are_combined_with_parallel_axis():
    m = load_model(DATA / "models" / "tiny.toml")
    head = m.bodies[m.body_index("head")]
    # skull 4 kg at x=0, jaw 1 kg at x=0.1 m (same height): CG at x = 0.1/5 = 0.02 m;
    # I = 0.02 + 4*0.02^2 + 0.01 + 1*0.08^2 = 0.0380 kg m^2
    assert head.mass == pytest.approx(5.0)
    assert head.cg == pytest.approx((0.02, 0.7))
    assert head.inertia == pytest.approx(0.02 + 4 * 0.02**2 + 0.01 + 0.08**2)


def test_neck_defaults_fill_neck_joints():
    m = load_model(DATA / "models" / "tiny.toml")
    assert m.joint("neck").stiffness == 50.0


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_malformed_model_raises_named_error(path):
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: ")
    pattern = first[len("# expect: "):]
    with pytest.raises(ModelDefinitionError) as info:
        load_model(path)
    assert re.search(pattern, str(info.value)), str(info.value)


def test_each_bad_model_fails_for_its_own_reason():
    # every fixture's expected message matches its own error and no other fixture's: each
    # file exercises a different check (a fixture rejected by an earlier, unrelated check
    # -- e.g. a TOML typo -- would match the wrong pattern or several)
    msgs = {}
    for p in BAD:
        with pytest.raises(ModelDefinitionError) as info:
            load_model(p)
        msgs[p.stem] = str(info.value)
    for p in BAD:
        pattern = p.read_text().splitlines()[0][len("# expect: "):]
        hits = [q for q, m in msgs.items() if re.search(pattern, m)]
        assert hits == [p.stem], (p.stem, hits)


def test_override_is_validated_and_applied():
    m, _ = load_case(overrides={"joints.t3.stiffness": 600.0})
    assert m.joint("t3").stiffness == 600.0
    p = [q for q in m.parameters if q.path == "joints.t3.stiffness"][0]
    assert p.source_class == "user"
    with pytest.raises(ModelDefinitionError, match=r"joints\.t3\.stiffness\.value: -1\.0 N\*m/rad, expected > 0"):
        load_case(overrides={"joints.t3.stiffness": -1.0})
    with pytest.raises(ModelDefinitionError, match=r"joints\.t3\.stifness: no such parameter"):
        load_case(overrides={"joints.t3.stifness": 1.0})


def test_environment_override_and_errors():
    _, env = load_case(overrides={"seat.planes.seat_back.normal_angle": 20.0})
    assert env.plane("seat_back").normal_angle == pytest.approx(20 * 3.141592653589793 / 180)
    with pytest.raises(ModelDefinitionError, match=r"simulation\.integrator: 'leapfrog'"):
        load_case(overrides={"simulation.integrator": "leapfrog"})
    with pytest.raises(ModelDefinitionError, match=r"simulation\.output_interval: 0\.15 ms, expected a whole multiple"):
        load_case(overrides={"simulation.output_interval": 0.15})


def test_unknown_builtin_name():
    with pytest.raises(ModelDefinitionError, match="neither a built-in name"):
        load_environment("jari2")
