"""Target files are checked like model files: summary paths against the summary schema
(bmh.summary_schema), units against the unit table (bmh.units); malformed fixtures in
tests/data/bad_targets/, each with its expected message on its first line."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from bmh import summary_schema
from bmh.calibration import load_targets
from bmh.calibration.targets import BUILTIN_TARGETS, score
from bmh.errors import InputError
from bmh.run import simulate
from bmh.units import UNITS

ROOT = Path(__file__).resolve().parents[1]
BAD = sorted((Path(__file__).parent / "data" / "bad_targets").glob("*.toml"))


def _expected(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: "), path.name
    return first[len("# expect: "):]


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_malformed_targets_raise_named_error(path):
    with pytest.raises(InputError) as info:
        load_targets(path)
    msg = str(info.value)
    assert re.search(_expected(path), msg), msg
    assert str(path) in msg  # the message names the file
    assert len(msg.splitlines()) == 1


def test_each_bad_targets_fixture_fails_for_its_own_reason():
    # the expected messages are distinct and each matches only its own file's error: no
    # fixture is rejected by a check meant for another (e.g. the quantity check firing on
    # a fixture written to test the unit check)
    msgs = {}
    for p in BAD:
        with pytest.raises(InputError) as info:
            load_targets(p)
        msgs[p.stem] = str(info.value)
    for p in BAD:
        hits = [q for q, m in msgs.items() if re.search(_expected(p), m)]
        assert hits == [p.stem], (p.stem, hits)


def test_shipped_targets_load_and_use_schema_units():
    for name in BUILTIN_TARGETS:
        for t in load_targets(name).targets:
            entry = summary_schema.find(t.quantity)
            assert entry is not None and entry.unit == t.unit, t.name


def test_typo_can_no_longer_score_a_constant_penalty(tmp_path):
    # the reproduction: a typo used to load and score MISSING_PENALTY forever
    text = (ROOT / "src/bmh/data/targets/representative_volunteer.toml").read_text()
    bad = tmp_path / "vol.toml"
    bad.write_text(text.replace('quantity = "torso_max_rotation_deg.TS3"', 'quantity = "torso_max_rotation_deg.TS_3"', 1))
    with pytest.raises(InputError, match=r"vol\.toml: targets\[2\] \('TS3\* largest rotation'\)\.quantity: "
                                         r"'torso_max_rotation_deg\.TS_3' is not a number of summary\.json; "
                                         r"nearest valid path: 'torso_max_rotation_deg\.TS3'"):
        load_targets(bad)


def test_joint_family_paths_accept_any_joint_name():
    assert summary_schema.find("end_stops.excursion_deg.t11_t12").unit == "deg"
    assert summary_schema.find("end_stops.excursion_deg.t11.t12") is None
    assert summary_schema.find("peaks.t1_x_m.max.extra") is None
    assert summary_schema.find("peaks.t1_x_m") is None


def test_every_schema_unit_is_in_the_unit_table():
    known = {u for spellings in UNITS.values() for u in spellings}
    for p in summary_schema.summary_paths():
        assert p.unit in known, p.path


def _numeric_leaves(node, prefix=""):
    """Dotted paths of every number in a summary object (criteria entries: their value)."""
    out = {}
    for k, v in node.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_numeric_leaves(v, path + "."))
        elif v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)):
            out[path] = v
    return out


@pytest.fixture(scope="module")
def shipped_summary():
    return simulate("bmh50m", "jari").summary


def test_schema_describes_exactly_the_numbers_of_a_real_summary(shipped_summary):
    s = shipped_summary
    joints = list(s["end_stops"]["excursion_deg"])
    concrete = {}
    for p in summary_schema.summary_paths():
        for j in (joints if summary_schema.JOINT in p.path else [None]):
            concrete[p.path.replace(summary_schema.JOINT, j) if j else p.path] = p
    # criteria entries are objects: the schema names the entry (its value), and the entry
    # states its own unit
    crit = {f"criteria.{k}": v for k, v in s["criteria"].items() if v.get("unit") is not None}
    rest = {k: v for k, v in s.items() if k not in ("criteria", "run")}
    numbers = {**_numeric_leaves(rest), **{k: v["value"] for k, v in crit.items()}}
    undocumented = sorted(set(numbers) - set(concrete))
    absent = sorted(set(concrete) - set(numbers) - {k for k, p in concrete.items() if p.optional})
    assert not undocumented, f"numbers of summary.json missing in bmh.summary_schema: {undocumented}"
    assert not absent, f"bmh.summary_schema paths not in summary.json: {absent}"
    # units: the peaks and the criteria carry theirs in the summary -- the schema agrees
    for ch, pk in s["peaks"].items():
        assert concrete[f"peaks.{ch}.max"].unit == pk["unit"] == concrete[f"peaks.{ch}.min"].unit, ch
    for k, v in crit.items():
        assert concrete[k].unit == v["unit"], k
    # the name-encoded units agree with the schema (x_kmh -> km/h, x_g -> g, x_s -> s, ...)
    suffix = {"_kmh": "km/h", "_g": "g", "_s": "s", "_m": "m", "_deg": "deg", "_kg": "kg"}
    for path, entry in concrete.items():
        for end, unit in suffix.items():
            if path.split(".")[-1].endswith(end):
                assert entry.unit == unit, path
                break


def test_schema_paths_are_what_score_reads(shipped_summary):
    # every schema path of the real summary is found by the scorer (no path it cannot read)
    ts = load_targets("representative_volunteer")
    checked = 0
    for p in summary_schema.summary_paths():
        node = shipped_summary
        for k in p.path.split("."):
            node = (node or {}).get(k) if summary_schema.JOINT not in p.path and not p.optional else None
        if node is None or (isinstance(node, dict) and node.get("value") is None):
            continue  # families, optional paths, values that are null in this run (no head restraint)
        t = ts.targets[0].__class__(p.path, p.path, "value", 0.0, 1.0, None, None, p.unit, "estimate: x")
        one = ts.__class__("x", "", "m", "e", (t,))
        _, rows = score(shipped_summary, one)
        assert rows[0]["model"] is not None and np.isfinite(rows[0]["model"]), p.path
        checked += 1
    assert checked > 100


def test_docs_summary_schema_is_in_step_with_the_code():
    doc = (ROOT / "docs" / "summary_schema.md").read_text()
    assert doc == summary_schema.markdown(), "regenerate: python -m bmh.summary_schema > docs/summary_schema.md"


def test_optional_paths_appear_when_the_pulse_record_is_longer_than_the_run():
    s = simulate("bmh50m", "jari", duration_s=0.05, criteria=False, force=True).summary  # pulse cut by the run
    optional = [p for p in summary_schema.summary_paths() if p.optional and p.path.startswith("pulse.record.")]
    assert optional
    for p in optional:
        node = s
        for k in p.path.split("."):
            node = node[k]
        assert isinstance(node, float), p.path


def test_stemper_paths_appear_in_the_head_neck_scenario():
    """The other optional family: the Stemper ratings, in the summary of the head-neck case
    as a targets scenario (``neck_of_case``) gives it."""
    from bmh.calibration.calibrate import scenario_summary
    from bmh.calibration.targets import Scenario, Target, TargetSet

    paths = [p for p in summary_schema.summary_paths() if p.path.startswith("stemper.")]
    assert len(paths) == 4 * 7
    t = Target("x", paths[0].path, "value", 0.5, 1.0, None, None, "1", "estimate: x", scenario="hn")
    ts = TargetSet("x", "", "bmh50m", "jari", (t,),
                   scenarios={"hn": Scenario("hn", "head-neck", model="head_neck", environment="head_neck",
                                             neck_of_case=True)})
    s = scenario_summary(ts, "hn", "bmh50m", "jari", {})
    for p in paths:
        node = s
        for k in p.path.split("."):
            node = node[k]
        assert isinstance(node, float) and np.isfinite(node), p.path
    assert 0.0 <= s["stemper"]["head_t1_angle"]["iso18571"] <= 1.0
