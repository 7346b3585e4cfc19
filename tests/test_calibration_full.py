"""The shipped model against the paper, and the full calibration that produced it."""

from __future__ import annotations

import tomllib
from importlib import resources

import pytest

from bmh.calibration import load_targets, score
from bmh.calibration.calibrate import calibrate
from bmh.model import load_case
from bmh.run import simulate
from bmh.study import make_executor

PAPER = [
    "torso_max_rotation_deg.TS1", "torso_max_rotation_deg.TS2", "torso_max_rotation_deg.TS3",
    "torso_max_rotation_deg.TS4", "torso_max_rotation_deg.TS5",
    "events.max_head_retraction_s", "events.pelvis_seatback_separation_s",
]


def test_shipped_default_reproduces_table_4_and_events():
    """Table 4 BMH column +-2.5 deg, retraction 89 +- 8 ms, pelvis separation 175 +- 25 ms."""
    res = simulate("bmh50m", "jari", criteria=False)
    _, rows = score(res.summary, load_targets("himmetoglu2009_bmh"))
    by = {r["quantity"]: r for r in rows}
    failed = {q: (by[q]["model"], by[q]["target"]) for q in PAPER if not by[q]["pass"]}
    assert not failed, failed


def test_shipped_default_survives_35_kmh():
    res = simulate("bmh50m", "jari", pulse_scale=35.0 / 9.3, criteria=False)
    assert res.summary["pulse"]["delta_v_kmh"] == pytest.approx(35.0, abs=0.05)


def test_every_calibrated_parameter_is_inside_its_bounds():
    m, e = load_case("bmh50m", "jari")
    cal = [p for p in m.parameters + e.parameters if p.source_class == "calibrated"]
    assert len(cal) >= 20
    for p in cal:
        assert p.bounds is not None, p.path
        assert p.bounds[0] <= p.value <= p.bounds[1], p.path


@pytest.mark.slow
def test_full_calibration_reproduces_the_shipped_model(tmp_path):
    """`bmh calibrate himmetoglu2009_bmh` from the first estimates gives the shipped values."""
    with make_executor("process", 2) as ex:
        res = calibrate("himmetoglu2009_bmh", tmp_path / "cal", executor=ex)
    by = {r["quantity"]: r for r in res.rows}
    assert all(by[q]["pass"] for q in PAPER), {q: by[q]["model"] for q in PAPER}
    shipped_m = tomllib.loads(resources.files("bmh.data").joinpath("models/bmh50m.toml").read_text())
    shipped_e = tomllib.loads(resources.files("bmh.data").joinpath("environments/jari_rigid_seat.toml").read_text())
    for path, value in res.best_overrides.items():
        node = shipped_m if path.split(".")[0] in shipped_m else shipped_e
        for k in path.split("."):
            node = node[k]
        assert node["value"] == pytest.approx(value, rel=1e-5), path
        assert node["source"].startswith("calibrated: himmetoglu2009_bmh")
