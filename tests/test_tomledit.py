"""bmh.tomledit (tomlkit): calibrated values written into the data files, layout kept."""

from __future__ import annotations

import difflib
import json
import tomllib
from importlib import resources

import pytest

from bmh.calibration.calibrate import set_values_in_toml
from bmh.tomledit import literal, set_entries

TEXT = '''# header comment
[joints.t3]
parent = "ts2"  # trailing comment
stiffness = { value = 565.0, unit = "N*m/rad", source = "SEED: Table 5 \\"quoted\\" \\\\ slash" }

# a comment between tables
[joints.t5]
stiffness = { value = 1.0e3, unit = "N*m/rad", source = "estimate: x" }
'''


def test_only_the_edited_fields_change():
    out, missing = set_values_in_toml(TEXT, {"joints.t3.stiffness": 600.0, "joints.t9.stiffness": 1.0}, "lbl")
    assert missing == ["joints.t9.stiffness"]
    d = tomllib.loads(out)
    assert d["joints"]["t3"]["stiffness"] == {
        "value": 600, "unit": "N*m/rad",
        "source": 'calibrated: lbl (first estimate: SEED: Table 5 "quoted" \\ slash)'}
    assert d["joints"]["t5"]["stiffness"]["value"] == 1000.0
    changed = [ln for ln in difflib.ndiff(TEXT.splitlines(), out.splitlines()) if ln[:1] in "+-"]
    assert len(changed) == 2 and all("stiffness = {" in ln for ln in changed), changed


def test_number_text_is_six_significant_digits():
    out, _ = set_values_in_toml(TEXT, {"joints.t5.stiffness": 1343341.234}, "x")
    assert 'stiffness = { value = 1.34334e+06, unit = "N*m/rad"' in out


def test_literal_keeps_the_written_form():
    out, missing = set_entries(TEXT, {"joints.t5.stiffness": {"value": literal("[1.0, -2.5]")}})
    assert not missing
    assert 'stiffness = { value = [1.0, -2.5], unit = "N*m/rad", source = "estimate: x" }' in out


def test_shipped_model_is_the_first_estimate_with_the_recorded_values():
    """Writing the recorded calibration into the first-estimate files gives the shipped
    files (value and source fields: descriptions in [meta] are edited by hand)."""
    data = resources.files("bmh.data")
    rec = json.loads(data.joinpath("models/bmh50m_calibration.json").read_text())
    values = {p: e["value"] for e in rec["parameters"] for p in e["paths"]}
    for first, shipped in (("models/bmh50m_physio_first_estimate.toml", "models/bmh50m.toml"),
                           ("environments/jari_rigid_seat_first_estimate.toml", "environments/jari_rigid_seat.toml")):
        out, missing = set_values_in_toml(data.joinpath(first).read_text(), values,
                                          "himmetoglu2009_physio by bmh calibrate")
        values = {k: values[k] for k in missing}
        a, b = tomllib.loads(out), tomllib.loads(data.joinpath(shipped).read_text())
        a.pop("meta"), b.pop("meta")
        if "seating" in b and "seating" not in a:
            # the seat's set-up angles (docs/model.md, "Seating"), written at install from the
            # calibrated planes (tools/install_calibration.py): they are those angles exactly
            seating, planes = b.pop("seating"), b["seat"]["planes"]
            assert seating["back_angle"]["value"] == planes["seat_back"]["normal_angle"]["value"]
            assert seating["cushion_angle"]["value"] == pytest.approx(planes["seat_pan"]["normal_angle"]["value"] - 90.0,
                                                                      abs=1e-9)
        assert a == b, first
    assert not values
